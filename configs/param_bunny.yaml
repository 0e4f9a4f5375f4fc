# yaml-language-server: $schema=run.schema.json
# Volumetric parameterisation onto a cube (§6.1, Table 1) of the Stanford bunny (pymeshlab sample, 56k
# triangles), as benchmarks/table1.py runs it ("bunny-s": the surface decimated to 8,000 triangles, fTetWild at
# edge_length_fac 0.1 with a tight envelope and coarsening: ~4.6k tets after the cube layout; k = 40). See
# param_sphere.yaml for what is computed and certified. About 8 min on 2 cores, mostly phase-I: the harmonic
# start has 163 flipped tets and the ears squeezed by the near-conformal sphere map, repaired through the bounds
# 400, 186, 86, 40 (docs/architecture.md decision 18). k = 20 fails at two tets at a cube corner.
# The full-resolution bunny (table1's "bunny", ~40.9k tets) is not run here (its phase-I regions take > 10 min
# per Clarabel solve):
#     singval run configs/param_bunny.yaml --set max_faces=null --set edge_length_fac=0.05 --set k=20 \
#         --set tetwild.epsilon=null --set tetwild.coarsen=null
app: parameterization
name: param_bunny
surface: bunny
max_faces: 8000
edge_length_fac: 0.1
tetwild: {epsilon: 0.005, coarsen: true}
k: 40
init: asap
solver: {name: SINGVAL_ADMM, tolerance: default}
loop: {max_iters: 20, init_max_iters: 20, phase1_max_iters: 30, phase1_solver: CLARABEL}
certify: {rtol: 1.0e-4}
