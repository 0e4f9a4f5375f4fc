"""CVXPY canonicalisers, so a plain ``problem.solve()`` accepts singval atoms (one convex solve).

cvxpy 1.9 decides whether to convert PSD cones to the solver's triangular form
from a fixed list of atom types, ``cvxpy.atoms.PSD_ATOMS``; a custom atom whose
canonicaliser emits a PSD constraint is not on it and the solver then receives
mis-sized cones (docs/cvxpy-psd-canonicaliser.md). Registering our atoms in that
list (in place: CVXPY holds the same list object) fixes it.

A plain ``problem.solve()`` keeps anchors as Parameters (DPP); for the
iteration and for large stacks use :func:`singval.solve`, which rewrites the
problem with constant anchors instead.
"""

from __future__ import annotations

import cvxpy as cp
import cvxpy.atoms
from cvxpy.reductions.dcp2cone.canonicalizers import CANON_METHODS

from singval.atoms.lmi import sigma_max_lmi, sigma_min_lmi
from singval.atoms.sigma_max import SigmaMax
from singval.atoms.sigma_min import SigmaMin

__all__ = ["register_canonicalizers"]


def _sigma_max_canon(expr: SigmaMax, args: list[cp.Expression],
                     solver_context: object = None) -> tuple[cp.Variable, list[cp.Constraint]]:
    t = cp.Variable(expr.shape)
    return t, [sigma_max_lmi(args[0], t)]


def _sigma_min_canon(expr: SigmaMin, args: list[cp.Expression],
                     solver_context: object = None) -> tuple[cp.Variable, list[cp.Constraint]]:
    s = cp.Variable(expr.shape)
    return s, [sigma_min_lmi(args[0], s, expr.anchor)]


def register_canonicalizers() -> None:
    """Register singval's atoms with CVXPY's DCP-to-cone reduction (idempotent)."""
    CANON_METHODS[SigmaMax] = _sigma_max_canon
    CANON_METHODS[SigmaMin] = _sigma_min_canon
    for atom in (SigmaMax, SigmaMin):
        if atom not in cvxpy.atoms.PSD_ATOMS:
            cvxpy.atoms.PSD_ATOMS.append(atom)
