"""``SINGVAL_ADMM``: a first-order backend exploiting the structure of singular-value problems on meshes."""

from singval.solvers.admm.backend import NAME, AdmmBackend
from singval.solvers.admm.solver import AdmmOptions, AdmmSolver

__all__ = ["NAME", "AdmmBackend", "AdmmOptions", "AdmmSolver"]
