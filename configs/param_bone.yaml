# yaml-language-server: $schema=run.schema.json
# Volumetric parameterisation onto a cube (§6.1, Table 1) of pymeshlab's bone sample, as benchmarks/table1.py
# runs it ("bone": edge_length_fac 0.05, 40 area-balancing steps, k = 60; k = 20 and 40 did not get through phase-I). See param_sphere.yaml for what is
# computed and certified. Long: minutes on 2 cores (see benchmarks/table1.py).
app: parameterization
name: param_bone
surface: bone
edge_length_fac: 0.05
k: 60                            # the bone's thin ends need a large k to be mapped onto a cube
balance_steps: 40
init: asap
solver: {name: SINGVAL_ADMM, tolerance: default}
loop: {max_iters: 20, init_max_iters: 20, phase1_max_iters: 30, phase1_solver: CLARABEL}
certify: {rtol: 1.0e-4}
