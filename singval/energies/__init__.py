"""The paper's energies (§6.1) on a :class:`~singval.maps.SimplicialMap`, as CVXPY expressions.

Quadratic energies are written as ``xᵀ H x + gᵀ x + c`` with Hessians assembled
once by scipy.sparse (``cp.quad_form``): no per-element auxiliary variables, and
the Hessian is available to structure-exploiting backends.
"""

from singval.energies.conformal import l1cm, lscm
from singval.energies.quadratic import aaap, arap, dirichlet, distance_to, positional

ENERGIES = {"arap": arap, "aaap": aaap, "dirichlet": dirichlet, "lscm": lscm, "l1cm": l1cm}

__all__ = ["arap", "aaap", "dirichlet", "positional", "distance_to", "lscm", "l1cm", "ENERGIES"]
