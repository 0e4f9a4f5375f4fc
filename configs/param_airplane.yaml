# yaml-language-server: $schema=run.schema.json
# Volumetric parameterisation onto a cube (§6.1, Table 1) of pymeshlab's airplane sample, as benchmarks/table1.py
# runs it ("airplane": edge_length_fac 0.05, k = 20; 13.8k tets). See param_sphere.yaml for what is computed and
# certified. Long: ~10 min on 2 cores (Clarabel phase-I on an 11k-tet repair region, then SINGVAL_ADMM).
# (pymeshlab's cow is genus 0, but fTetWild closes a near-contact into a tunnel: genus 1, refused.)
app: parameterization
name: param_airplane
surface: airplane
edge_length_fac: 0.05
k: 20
init: asap
solver: {name: SINGVAL_ADMM, tolerance: default}
loop: {max_iters: 20, init_max_iters: 20, phase1_max_iters: 30, phase1_solver: CLARABEL}
certify: {rtol: 1.0e-4}
