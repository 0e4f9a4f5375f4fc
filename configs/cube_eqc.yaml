# yaml-language-server: $schema=run.schema.json
# Figure 1 (Kovalsky et al. 2014; setups: docs/paper-setups.md): extremal quasiconformal map
# of a cube whose 8 corners are moved at random (0.2 N standard normal per coordinate, N = 15).
# Default grid 6 x 6 x 6 vertices over the paper's extent 1..15 (750 tets, < 1 min); the paper's
# 16.5k-tet cube: singval run configs/cube_eqc.yaml --set mesh.counts=[15,15,15]
# (hours with an interior-point solver on 2 cores).
app: quasiconformal
name: cube_eqc
mesh:
  generate: cube
  counts: [6, 6, 6]
  extent: [[1, 1, 1], [15, 15, 15]]
handles:
  - name: corners
    corners: true
    transform:
      jitter: {sigma: 3.0, seed: 0}   # 0.2 * N
k0: 50
k_tol: 0.01
max_outer: 30
energy_budget: 10
early_reset: true
init: rest
# Clarabel explicitly: at 750 tets (1,500 singular-value cones) singval's size-based default is SCS,
# which stalled for minutes on the first eqc solve here; Clarabel takes ~1.3 s per solve.
solver: {name: CLARABEL, tolerance: default}
loop: {max_iters: 30, tol: null}
certify: {rtol: 1.0e-4}
