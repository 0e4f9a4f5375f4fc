# yaml-language-server: $schema=run.schema.json
# Volumetric parameterisation onto a cube (Kovalsky et al. 2014, §6.1, Figure 3, Table 1): a closed genus-0
# surface is tetrahedralised (fTetWild, cached), its boundary laid out on the faces of [-1/2, 1/2]³, and
#   f_init: the closest bcd(k) map to the starting map (phase-I by local repair, then re-anchoring), then
#   f_our:  the Dirichlet energy Σ_j |t_j| ||A_j||²_F minimised under the same bcd(k) and face constraints.
# Energies are with the rest mesh scaled to unit volume (a volume-preserving similarity has f = 3).
#
# This is benchmarks/table1.py's small ball "sphere-s" (pyvista's bundled sphere, ~2.4k tets, ~15 s);
# table1's "sphere" is  --set edge_length_fac=0.05 --set k=10.
# Status: certified when every tet has σmax/σmin <= k (1 + certify.rtol) and det > 0, recomputed by numpy
# SVD from the final positions; otherwise bound_violated (exit code 3).
app: parameterization
name: param_sphere
surface: sphere                  # a sample (airplane, bone, bunny, cow, sphere) or a surface file path
edge_length_fac: 0.1             # fTetWild target edge length / bounding-box diagonal (smaller: more tets)
max_faces: null                  # decimate the surface to at most this many triangles first
tetwild: {epsilon: null, coarsen: null}
k: 6                             # bcd bound on σmax/σmin of every tet, for f_init and f_our (> 1)
balance_steps: 0                 # area-balancing steps of the sphere image (0: near-conformal)
init: asap                       # interior of the starting map: asap | ball | harmonic
solver: {name: SINGVAL_ADMM, tolerance: default, options: {}}
loop: {max_iters: 20, init_max_iters: 20, phase1_max_iters: 30, phase1_solver: CLARABEL, tol: null}
certify: {rtol: 1.0e-4}
color_by: distortion             # figure3.png: distortion | dirichlet
