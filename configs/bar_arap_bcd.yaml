# yaml-language-server: $schema=run.schema.json
# Figure 2 (Kovalsky et al. 2014): the bar bent hard, ARAP energy with bounded conformal
# distortion bcd(C = 2). Setup facts: docs/paper-setups.md, "Figure 2 — bar deformation".
#
# Rest mesh: the paper's bar spans x = 1..30, y = 1..5, z = 1..5. The default grid is coarser so the
# run takes well under a minute (15 x 3 x 3 vertices, 336 tets); the paper's exact grid
# (750 vertices, 2,784 tets; Clarabel takes ~3-4 s per solve there, --solver SINGVAL_ADMM ~1 s) is
#     singval run configs/bar_arap_bcd.yaml --set mesh.counts=[30,5,5]
# Handles: x <= 2 fixed; every vertex p with x = 30 goes to p' = M^T (p - c) + c + [-15, 0, -2.5],
# c = [15, 3, 3], M = Rx(70°) Ry(45°), so M^T = Ry(-45°) Rx(-70°): rotate x by -70°, then y by -45°.
# Initialisation: from unconstrained AAAP (anchors from unconstrained ARAP are infeasible here).
app: deformation
name: bar_arap_bcd
mesh:
  generate: bar
  counts: [15, 3, 3]            # paper: --set mesh.counts=[30,5,5] (750 vertices, 2,784 tets)
  extent: [[1, 1, 1], [30, 5, 5]]
handles:
  - name: fixed                 # x <= 2 (at the default grid spacing 29/14 only the x = 1 layer)
    box: {min: [null, null, null], max: [2, null, null]}
  - name: moved
    box: {min: [30, null, null], max: [null, null, null]}
    transform:
      rotate: [[x, -70], [y, -45]]
      center: [15, 3, 3]
      translate: [-15, 0, -2.5]
energy: arap
constraints:
  - {type: bcd, k: 2}
init: aaap
solver: {name: null, tolerance: default}
loop: {max_iters: 50, tol: null, phase1: auto}
certify: {rtol: 1.0e-4}
