# yaml-language-server: $schema=run.schema.json
# Figure 2 bar (Kovalsky et al. 2014; setups: docs/paper-setups.md). Default grid 15 x 3 x 3
# vertices over the paper's extent x = 1..30, y = 1..5, z = 1..5 (336 tets, < 1 min); the paper's
# exact grid: singval run CONFIG --set mesh.counts=[30,5,5].
# Extremal quasiconformal map of the bent bar (paper eq. 15): minimise the maximal conformal distortion
# subject to the Figure 2 handles; k starts at 50 and is reset to the certified distortion each step.
app: quasiconformal
name: bar_eqc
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
init: aaap
k0: 50
k_tol: 0.01
max_outer: 30
energy_budget: 10
early_reset: true
solver: {name: null, tolerance: default}
loop: {max_iters: 30, tol: null}
certify: {rtol: 1.0e-4}
