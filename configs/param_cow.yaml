# Volumetric parameterisation onto a cube (§6.1, Table 1) of pymeshlab's cow sample, as benchmarks/table1.py
# runs it ("cow": edge_length_fac 0.05, k = 10). See param_sphere.yaml for what is computed and certified.
# Long: minutes on 2 cores (see benchmarks/table1.py).
app: parameterization
name: param_cow
surface: cow
edge_length_fac: 0.05
k: 10
init: asap
solver: {name: SINGVAL_ADMM, tolerance: default}
loop: {max_iters: 20, init_max_iters: 20, phase1_max_iters: 30, phase1_solver: CLARABEL}
certify: {rtol: 1.0e-4}
