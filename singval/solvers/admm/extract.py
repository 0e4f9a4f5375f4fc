"""Read a singval problem's structure from its tags (:mod:`singval.structure`), or say what does not fit."""

from __future__ import annotations

from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from cvxpy.atoms.affine.add_expr import AddExpression
from cvxpy.atoms.affine.binary_operators import MulExpression, multiply
from cvxpy.constraints import Inequality

from singval.errors import SolverError
from singval.structure import FixedEntries, QuadraticInX, SingularValueBound, structure_of

__all__ = ["StructuredProblem", "extract"]

SUPPORTED = ("bi", "bsi", "bcd", "eqc")


@dataclass
class StructuredProblem:
    """``min Σ α_i q_i(x) [+ τ]`` s.t. fixed entries, one singular-value bound family, energy budgets.

    Attributes
    ----------
    x : cvxpy.Variable
    terms : list of (float, QuadraticInX)
    fixed : list of FixedEntries
    bound : SingularValueBound or None
    tau_in_objective : float
        Coefficient of eqc's ``τ`` in the objective.
    budgets : list of (QuadraticInX, float)
        ``q(x) <= bound`` constraints (eqc's Dirichlet budget).
    """

    x: cp.Variable
    terms: list[tuple[float, QuadraticInX]] = field(default_factory=list)
    fixed: list[FixedEntries] = field(default_factory=list)
    bound: SingularValueBound | None = None
    tau_in_objective: float = 0.0
    budgets: list[tuple[QuadraticInX, float]] = field(default_factory=list)


def _describe(expr: object) -> str:
    text = str(expr)
    return text if len(text) <= 120 else text[:117] + "..."


def _unsupported(what: str, expr: object) -> SolverError:
    return SolverError(
        f"SINGVAL_ADMM does not support {what}: {_describe(expr)}. It takes quadratic energies from "
        "singval.energies (arap, aaap, dirichlet, positional), handles from singval.constraints.positions, "
        "one of bi/bsi/bcd/eqc, and Dirichlet budgets; use SCS or CLARABEL for other problems.",
        solver="SINGVAL_ADMM",
    )


def _scalar_constant(expr: object) -> float | None:
    if isinstance(expr, (int, float, np.floating)):
        return float(expr)
    if isinstance(expr, cp.Expression) and expr.is_constant() and expr.size == 1 and not expr.parameters():
        return float(np.asarray(expr.value).ravel()[0])
    return None


def _objective_terms(expr: cp.Expression, coeff: float, out: StructuredProblem, tau: cp.Variable | None) -> None:
    info = structure_of(expr)
    if isinstance(info, QuadraticInX):
        out.terms.append((coeff, info))
        return
    if tau is not None and expr is tau:
        out.tau_in_objective += coeff
        return
    if isinstance(expr, AddExpression):
        for arg in expr.args:
            _objective_terms(arg, coeff, out, tau)
        return
    if isinstance(expr, (MulExpression, multiply)) and len(expr.args) == 2:
        a, b = expr.args
        for c, e in ((a, b), (b, a)):
            val = _scalar_constant(c)
            if val is not None:
                _objective_terms(e, coeff * val, out, tau)
                return
    val = _scalar_constant(expr)
    if val is not None:
        return  # constants do not change the minimiser
    raise _unsupported("the objective term", expr)


def extract(problem: cp.Problem) -> StructuredProblem:
    """The structure of ``problem``.

    Raises
    ------
    SolverError
        Naming the first term or constraint outside the supported structure.
    """
    if not isinstance(problem.objective, cp.Minimize):
        raise _unsupported("maximisation", problem.objective)
    bound, fixed, budgets = _constraints(problem)
    xs = {id(q.x): q.x for q in [f for f in fixed]} if fixed else {}
    out = StructuredProblem(x=None, fixed=fixed, bound=bound, budgets=budgets)  # type: ignore[arg-type]
    _objective_terms(problem.objective.args[0], 1.0, out, bound.tau if bound is not None else None)
    xs.update({id(q.x): q.x for _, q in out.terms})
    xs.update({id(q.x): q.x for q, _ in budgets})
    if bound is not None:
        xs[id(bound.fmap.x)] = bound.fmap.x
    if len(xs) != 1:
        raise SolverError(f"SINGVAL_ADMM needs exactly one simplicial map's unknowns; found {len(xs)}.",
                          solver="SINGVAL_ADMM")
    out.x = next(iter(xs.values()))
    if bound is None:
        raise SolverError("SINGVAL_ADMM solves problems with a bi/bsi/bcd/eqc constraint; this one has none "
                          "(an unconstrained quadratic is one sparse solve: use CLARABEL).", solver="SINGVAL_ADMM")
    if bound.kind == "eqc" and out.tau_in_objective <= 0:
        raise _unsupported("eqc without minimising tau", problem.objective)
    if bound.kind != "eqc" and not out.terms:
        raise _unsupported("an objective without a quadratic energy", problem.objective)
    return out


def _constraints(
    problem: cp.Problem,
) -> tuple[SingularValueBound | None, list[FixedEntries], list[tuple[QuadraticInX, float]]]:
    """The constraints sorted: the one singular-value bound (if any), the fixed entries, the energy budgets."""
    bound = None
    fixed: list[FixedEntries] = []
    budgets: list[tuple[QuadraticInX, float]] = []
    seen: set[int] = set()
    for con in problem.constraints:
        info = structure_of(con)
        if isinstance(info, SingularValueBound):
            if id(info) in seen:
                continue
            seen.add(id(info))
            if info.kind not in SUPPORTED:
                raise _unsupported(f"the constraint kind {info.kind!r}", con)
            if bound is not None:
                raise _unsupported("a second singular-value constraint family", con)
            bound = info
        elif isinstance(info, FixedEntries):
            fixed.append(info)
        elif isinstance(con, Inequality) and isinstance(quad := structure_of(con.args[0]), QuadraticInX) \
                and (cap := _scalar_constant(con.args[1])) is not None:
            budgets.append((quad, cap))
        else:
            raise _unsupported("the constraint", con)
    return bound, fixed, budgets
