# yaml-language-server: $schema=run.schema.json
# Non-rigid ICP (§6.2, Figures 5–9) of pymeshlab's bone sample to a bent copy of itself, as benchmarks/icp.py
# runs its "bone-bend" pair (seed 0; k_max 1.5, Δ = 0.05, 5 extra iterations, 2 solves each, ≤ 3000 tets).
# See icp_sphere_random.yaml for what is computed and certified. ~25 s on 2 cores.
app: nonrigid_icp
name: icp_bone_bend
source: bone
source_faces: 4000
deformation: {kind: bend, seed: 0}
method: bsi
k_max: 1.5
delta: 0.05
extra_iterations: 5
inner_iterations: 2
lambda_s: 1.0e-3
enclosing: {method: voxel, max_tets: 3000}
solver: {name: SINGVAL_ADMM}
certify: {rtol: 1.0e-4}
