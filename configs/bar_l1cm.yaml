# yaml-language-server: $schema=run.schema.json
# Figure 2 bar (Kovalsky et al. 2014; setups: docs/paper-setups.md). Default grid 15 x 3 x 3
# vertices over the paper's extent x = 1..30, y = 1..5, z = 1..5 (336 tets, < 1 min); the paper's
# exact grid: singval run CONFIG --set mesh.counts=[30,5,5].
# Unconstrained L1CM (L1 conformal) energy from AAAP.
app: deformation
name: bar_l1cm
mesh:
  generate: bar
  counts: [15, 3, 3]            # paper: --set mesh.counts=[30,5,5] (750 vertices, 2,784 tets)
  extent: [[1, 1, 1], [30, 5, 5]]
handles:
  - name: fixed                 # x <= 2 stays in place (at the default grid spacing 29/14 only the x = 1 layer)
    box: {min: [null, null, null], max: [2, null, null]}
  - name: moved                 # x = 30: p -> M^T (p - c) + c + [-15, 0, -2.5], M = Rx(70) Ry(45)
    box: {min: [30, null, null], max: [null, null, null]}
    transform:
      rotate: [[x, -70], [y, -45]]   # M^T = Ry(-45) Rx(-70): x by -70 deg first, then y by -45 deg
      center: [15, 3, 3]
      translate: [-15, 0, -2.5]
energy: l1cm
constraints: []
init: aaap
solver: {name: null, tolerance: default}
loop: {max_iters: 50, tol: null, phase1: auto}
certify: {rtol: 1.0e-4}
