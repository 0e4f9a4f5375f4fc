# Volumetric parameterisation onto a cube (§6.1, Table 1) of the Stanford bunny (pymeshlab sample, 56k
# triangles), as benchmarks/table1.py runs it ("bunny": edge_length_fac 0.05, k = 20; ~40.9k tets). See
# param_sphere.yaml for what is computed and certified. Very long: its harmonic start violates ~3.7k tets, and
# the Clarabel phase-I on the 16k-tet repair region took > 10 min per solve on 2 cores; fTetWild takes minutes (cached
# afterwards). table1's smaller "bunny-s" (decimated surface, coarser tets) is
#     singval run configs/param_bunny.yaml --set max_faces=8000 --set edge_length_fac=0.1 \
#         --set tetwild.epsilon=0.005 --set tetwild.coarsen=true --set k=10
app: parameterization
name: param_bunny
surface: bunny
edge_length_fac: 0.05
k: 20
init: asap
solver: {name: SINGVAL_ADMM, tolerance: default}
loop: {max_iters: 20, init_max_iters: 20, phase1_max_iters: 30, phase1_solver: CLARABEL}
certify: {rtol: 1.0e-4}
