# yaml-language-server: $schema=run.schema.json
# Discrete geodesics on SO(3) (Kovalsky et al. 2014, §6.3, eq. 21): minimise n Σ ||R_{i+1} - R_i||²_F
# over the inner matrices R_1..R_{n-1} with σmin(R_i) >= 1, R_0 = from, R_n = to. No log or exp is used;
# the minimiser is SLERP at t = i/n, which this run checks against scipy's Slerp.
#
# A rotation is written in one of scipy's Rotation.from_* forms (exactly one per rotation):
#   identity                                  the bare word
#   {axis_angle: [ax, ay, az, angle]}         any non-zero axis, angle in DEGREES (right-hand rule)
#   {rotvec: [vx, vy, vz], degrees: false}    axis * angle; 'degrees' is required (true: degrees, false: radians)
#   {quat: [x, y, z, w]}                      SCALAR LAST (scipy's convention); 'scalar_first: true' reads
#                                             [w, x, y, z]. Norm within 1e-3 of 1 (then normalised), or add
#                                             'normalize: true' to accept any non-zero quaternion.
#   {matrix: [[..], [..], [..]]}              rows; orthogonal with det +1 within 1e-6
#   {euler: {seq: xyz, angles: [a, b, c], degrees: true}}
#                                             lowercase seq = extrinsic (fixed axes), UPPERCASE = intrinsic
#   {mrp: [p1, p2, p3]}                       modified Rodrigues parameters
#
# Status: certified when every node is within certify.angle_tol_deg of scipy's Slerp (the path is the
# geodesic) and the solver's raw inner matrices keep σmin >= 1 - certify.rtol (the constraint holds);
# otherwise bound_violated (exit code 3).
app: rotation_geodesic
name: rotation_geodesic
from: identity
to: {euler: {seq: xyz, angles: [30, 120, 10], degrees: true}}   # 119.9° from the identity
n_segments: 8                    # 7 unknown rotations; each re-anchoring solve takes ~10 ms
pairs:                           # more paths, solved in the same convex problems (batch: joint)
  - from: {axis_angle: [0, 0, 1, -40]}
    to: {quat: [0, 0.7071, 0, 0.7071]}    # [x, y, z, w]: 90° about y (4 decimals: norm 0.99999, normalised)
  - from: {rotvec: [0.3, -0.2, 0.1], degrees: false}
    to: {matrix: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}     # 90° about z
batch: auto                      # auto = joint: one convex problem for all paths; loop: one per path
solver: {name: null, tolerance: default, options: {}}   # null: Clarabel
loop: {max_iters: 100, tol: null, step_tol: null}       # null: the app's defaults (Clarabel: step_tol 1e-6)
certify: {rtol: 1.0e-4, angle_tol_deg: 1.0e-3, sigma_tol: 1.0e-3, orthogonality_tol: 1.0e-6}
