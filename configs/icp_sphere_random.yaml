# yaml-language-server: $schema=run.schema.json
# Non-rigid ICP with bounded isometric distortion (Kovalsky et al. 2014, §6.2, Figures 5–9): a tet mesh M
# enclosing the source is deformed so that the source fits the target (two-sided closest-point fit, eq. 16,
# plus aaap smoothness) subject to bsi(k) with k⁽ⁿ⁾ = 1 + nΔ up to k_max (method bsi); the baseline replaces
# the constraint by a decreasing arap weight (eq. 17); amberg is trimesh's nricp_amberg.
#
# The target is synthetic, with ground truth (singval.apps.nonrigid_icp.make_pair): the source resampled,
# a ball cut out, deformed by a known map Ψ, moved rigidly, plus noise. This pair is benchmarks/icp.py's
# "sphere-random" (seed 9, no rotation: a sphere's rotation is not observable), made small for a quick run
# (1,000 source triangles, <= 800 tets, Δ = 0.1; the benchmark: source_faces 4000, max_tets 3000, Δ = 0.05,
# extra_iterations 5).
# Status: certified when the volumetric map has sqrt(max σmax / min σmin) <= k_max (1 + certify.rtol) and no
# flipped tet, recomputed by numpy SVD from the final positions (for every method); otherwise bound_violated
# (exit code 3).
app: nonrigid_icp
name: icp_sphere_random
source: sphere                   # a sample (bone, bunny, cow, sphere) or a surface file
source_faces: 1000               # decimation of a sample source (0: as shipped)
deformation:                     # or 'target: <surface file>' (then no ground truth)
  kind: random                   # bend | twist | random
  seed: 9
  strength: 1.0
  noise: 0.002                   # × bounding-box diagonal
  resample: 1.25                 # target edge length / source mean edge length (0: keep the source vertices)
  missing: 0.12                  # radius of the removed ball × diagonal
  rotation_deg: 0.0
  translation: 0.1               # × diagonal
method: bsi                      # bsi | baseline | amberg
k_max: 1.5
delta: 0.1
n_iterations: null               # null: ceil((k_max - 1) / delta) + extra_iterations
extra_iterations: 2
inner_iterations: 2
lambda_f: 1.0
lambda_s: 1.0e-3
enclosing: {method: voxel, resolution: null, max_tets: 800}
rigid: pca
solver: {name: SINGVAL_ADMM, tolerance: default, options: {}}
certify: {rtol: 1.0e-4}
sequence_steps: 6
