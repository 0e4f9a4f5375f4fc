# yaml-language-server: $schema=run.schema.json
# 2D extremal quasiconformal map: the unit square (9 x 9 vertices, 128 triangles) with its 4 corners
# moved at random (sigma 0.15 per coordinate); nothing else constrained. Finer: --set mesh.counts=[33,33]
app: quasiconformal
name: square_eqc_2d
mesh:
  generate: square
  counts: [9, 9]
  extent: [[0, 0], [1, 1]]
handles:
  - name: corners
    corners: true
    transform:
      jitter: {sigma: 0.15, seed: 0}
k0: 50
k_tol: 0.01
max_outer: 30
energy_budget: 10
early_reset: true
init: rest
solver: {name: null, tolerance: default}
loop: {max_iters: 30, tol: null}
certify: {rtol: 1.0e-4}
