# yaml-language-server: $schema=run.schema.json
# The Figure 11 exploration grid (Kovalsky et al. 2014, §6.3): cell (r, c) of a rows x cols grid is the
# weighted Karcher mean (eq. 22) of four corner rotations with bilinear weights
#   w = [(1-u)(1-v), u(1-v), (1-u)v, uv],  u = c/(cols-1), v = r/(rows-1),
# next to Alexa's (2002) log-exp average exp(Σ w_i log R_i). On the border only two weights are non-zero,
# so our border cells lie exactly on the geodesic between the two corners; Alexa's generally do not
# (except along borders that start at the identity, whose log is zero).
#
# corners: exactly 4 rotations, in the order top-left, top-right, bottom-left, bottom-right.
# Rotation forms (exactly one each; see configs/rotation_geodesic.yaml for the full list):
#   identity | {axis_angle: [ax, ay, az, DEGREES]} | {rotvec: [..], degrees: true|false} |
#   {quat: [x, y, z, w]} (SCALAR LAST, scipy) | {matrix: [[..], [..], [..]]} (det +1 within 1e-6) |
#   {euler: {seq: xyz, angles: [..], degrees: true}} | {mrp: [..]}
#
# Status: certified when our borders are within certify.angle_tol_deg of the corner-to-corner geodesics
# and every cell's raw matrices keep σmin >= 1 - certify.rtol and max |σ - 1| <= certify.sigma_tol.
app: rotation_explore
name: rotation_explore
corners:
  - {euler: {seq: xyz, angles: [0, 0, -40], degrees: true}}    # top-left
  - {euler: {seq: xyz, angles: [0, 20, 60], degrees: true}}    # top-right
  - {euler: {seq: xyz, angles: [75, 0, 0], degrees: true}}     # bottom-left
  - {euler: {seq: xyz, angles: [60, 30, 80], degrees: true}}   # bottom-right
shape: [5, 5]                    # rows, cols (each >= 2); 21 cells are solved, ~2-4 s in all
n_links: 4                       # segments per chain
warm_start: true                 # start each cell from its neighbour's chains (same means, fewer solves)
solver: {name: null, tolerance: default, options: {}}   # null: Clarabel
loop: {max_iters: 100, tol: null, step_tol: null}       # null: the app's defaults
certify: {rtol: 1.0e-4, angle_tol_deg: 1.0e-3, sigma_tol: 1.0e-3, orthogonality_tol: 1.0e-6}
