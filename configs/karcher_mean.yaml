# yaml-language-server: $schema=run.schema.json
# Weighted Karcher mean of rotations without log/exp (Kovalsky et al. 2014, §6.3, eq. 22): k chains of
# n_links segments, R^j -> R, share their free end R; Σ_j w_j n Σ_i ||R^j_{i+1} - R^j_i||²_F is minimised
# with σmin >= 1 on every inner matrix and on R. n_links = 1 gives the chordal mean (scipy's
# Rotation.mean); the Riemannian (Karcher) mean is approached as O(1/n_links²).
#
# Rotation forms (exactly one per rotation; see configs/rotation_geodesic.yaml for the full list):
#   identity | {axis_angle: [ax, ay, az, DEGREES]} | {rotvec: [..], degrees: true|false} |
#   {quat: [x, y, z, w]} (SCALAR LAST, scipy) | {matrix: [[..], [..], [..]]} (det +1 within 1e-6) |
#   {euler: {seq: xyz, angles: [..], degrees: true}} | {mrp: [..]}
#
# result.json reports the mean (matrix, quaternion [x, y, z, w], rotation vector in radians) and its angle
# to an independent Riemannian mean (gradient descent with scipy's log/exp), to the exact minimiser of
# the discrete problem, and to the chordal mean. The library warns when no ball of diameter π holding
# the inputs is found (the mean may then not be unique).
# Status: certified when the solver's raw matrices keep σmin >= 1 - certify.rtol and are rotations
# within certify.sigma_tol (max |σ - 1|), and the saved mean is a rotation; else bound_violated (exit 3).
app: karcher_mean
name: karcher_mean
rotations:
  - identity
  - {axis_angle: [1, 0, 0, 60]}
  - {euler: {seq: ZYX, angles: [40, 25, 0], degrees: true}}
  - {quat: [0.0, 0.0, 0.5, 0.8660254]}                 # [x, y, z, w]: 60° about z
  - {rotvec: [0.5, 0.5, -0.4], degrees: false}
weights: [1, 2, 1, 1, 0.5]       # >= 0, not all zero; normalised to sum 1 (omit for uniform)
n_links: 5                       # segments per chain (1: the chordal mean; null: the exact Karcher mean, to tol_deg)
solver: {name: null, tolerance: default, options: {}}   # null: Clarabel
loop: {max_iters: 100, tol: null, step_tol: null}       # null: the app's defaults
certify: {rtol: 1.0e-4, angle_tol_deg: 1.0e-3, sigma_tol: 1.0e-3, orthogonality_tol: 1.0e-6}
