"""The paper's applications: deformation, extremal quasiconformal maps, parameterisation, ICP, rotations."""
