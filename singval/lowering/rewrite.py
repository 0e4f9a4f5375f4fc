"""Expand singval atoms into epigraph variables and user-level batched LMIs.

DESIGN.md, Conventions: a batched PSD constraint emitted from a CVXPY
canonicaliser fails in cvxpy 1.9, while the same constraint stated at user
level works. So before CVXPY compiles, :class:`Rewriter` walks the problem
and replaces

* ``SigmaMax(A)`` by a variable ``t`` with ``[[t I, A], [Aᵀ, t I]] ⪰ 0``;
* ``SigmaMin(A, R)`` by a variable ``s`` with ``Rᵀ A - s I ⪰ 0`` (CVXPY's PSD
  constrains the symmetric part, which is exactly ``R·C_s``);

each as **one** batched constraint per atom, assembled from sparse operators
(:mod:`singval.atoms.lmi`). Anchors enter either as constants (rebuilt every
iteration: linear cost, the default for stacks) or as CVXPY Parameters (one
compile, DPP; only for a few anchor matrices, since CVXPY's DPP tensor for a
parameter times a variable grows quadratically with the stack).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.constraints.constraint import Constraint
from cvxpy.expressions.leaf import Leaf

from singval.atoms.anchor import Anchor
from singval.atoms.lmi import sigma_max_lmi, sigma_min_lmi
from singval.atoms.sigma_max import SigmaMax
from singval.atoms.sigma_min import SigmaMin
from singval.errors import ParameterValueError, ShapeError

__all__ = ["Rewriter", "AnchorMode", "problem_anchors"]

AnchorMode = Literal["constant", "parameter"]
#: ``(atom, A, level) -> constraints`` standing in for the anchored LMI ``sym(Rᵀ A) ⪰ level·I`` of a
#: ``sigma_min`` atom: a backend that assembles the anchored rows itself (``singval.solvers.direct``).
MinLmiHook = Callable[["SigmaMin", cp.Expression, cp.Expression], list[Constraint]]


def _check_finite_constant(const: cp.Constant) -> None:
    value = const.value
    data = value.data if sp.issparse(value) else np.asarray(value)
    if np.issubdtype(np.asarray(data).dtype, np.number) and not np.all(np.isfinite(data)):
        raise ParameterValueError(
            f"A constant of shape {const.shape} in the problem contains NaN or inf "
            "(e.g. a target array); give it finite values."
        )


@dataclass
class Expansion:
    """The pieces one singval atom became."""

    atom: SigmaMax | SigmaMin
    epigraph: cp.Variable
    slack: cp.Variable | None = None


@dataclass
class Rewriter:
    """Rewrites a problem with singval atoms into a plain CVXPY problem.

    Epigraph and slack variables are created once per atom and reused by every
    rewrite, so successive rewrites have identical structure (solver warm starts
    stay valid).

    Parameters
    ----------
    problem : cvxpy.Problem
        The user's problem; it is not modified.
    anchor_mode : {"constant", "parameter"}
        How anchors enter the rewritten problem.
    objective_scale : float
        Factor on the rewritten main objective (a first-order solver's convergence
        depends on it; not on phase-I's, :meth:`scale_of`); solution values are unchanged,
        objective values scale.
    """

    problem: cp.Problem
    anchor_mode: AnchorMode = "constant"
    objective_scale: float = 1.0
    atoms: list[SigmaMax | SigmaMin] = field(default_factory=list, init=False)
    anchors: list[Anchor] = field(default_factory=list, init=False)
    _expansions: dict[int, Expansion] = field(default_factory=dict, init=False)
    _cached: dict[bool, cp.Problem] = field(default_factory=dict, init=False)
    _min_lmi: MinLmiHook | None = field(default=None, init=False, repr=False)
    _margin: float = field(default=0.0, init=False, repr=False)

    def __post_init__(self) -> None:
        self._collect()

    # ------------------------------------------------------------------ scan
    def _collect(self) -> None:
        self._scan()
        self._check_anchors()
        self._check_parameters()

    def _scan(self) -> None:
        """Every atom and anchor of the problem, in order of first appearance; constants checked finite."""
        seen: set[int] = set()
        stack: list[object] = [self.problem.objective, *self.problem.constraints]
        while stack:
            node = stack.pop()
            if id(node) in seen:
                continue
            seen.add(id(node))
            if isinstance(node, (SigmaMax, SigmaMin)):
                self.atoms.append(node)
                if isinstance(node, SigmaMin):
                    stack.append(node.anchor)
            if isinstance(node, Anchor):
                self.anchors.append(node)
            elif isinstance(node, cp.Constant):
                _check_finite_constant(node)
            stack.extend(getattr(node, "args", []))

    def _check_anchors(self) -> None:
        for anchor in self.anchors:
            if anchor.expr is None:
                raise ShapeError(
                    f"Anchor {anchor.name()} is used in the problem but anchors no expression; "
                    "create it with Anchor(expr=A) or pass it to sigma_min(A, anchor=...)."
                )

    def _check_parameters(self) -> None:
        for param in self.problem.parameters():
            if isinstance(param, Anchor):
                continue
            if param.value is None:
                raise ParameterValueError(f"Parameter {param.name()} has no value; set .value before solving.")
            if not np.all(np.isfinite(param.value)):
                raise ParameterValueError(f"Parameter {param.name()} contains NaN or inf; give it finite values.")

    @property
    def n_anchor_matrices(self) -> int:
        """Number of d×d anchor rotations in the problem."""
        return int(sum(np.prod(a.shape[:-2], dtype=int) for a in self.anchors))

    def expansion(self, atom: SigmaMax | SigmaMin) -> Expansion:
        """The epigraph (and phase-I slack) variables of ``atom``."""
        exp = self._expansions.get(id(atom))
        if exp is None:
            shape = atom.shape
            epi = cp.Variable(shape, name=f"sv_{'t' if isinstance(atom, SigmaMax) else 's'}{len(self._expansions)}")
            slack = cp.Variable(shape, name=f"sv_slack{len(self._expansions)}") if isinstance(atom, SigmaMin) else None
            exp = Expansion(atom, epi, slack)
            self._expansions[id(atom)] = exp
        return exp

    @property
    def slacks(self) -> list[cp.Variable]:
        """Phase-I slack variables (one per ``sigma_min`` atom), after a rewrite."""
        return [e.slack for e in self._expansions.values() if e.slack is not None]

    def scale_of(self, phase1: bool) -> float:
        """The factor on the rewritten objective: :attr:`objective_scale`, or 1 for phase-I.

        Phase-I minimises a sum of slacks, which is already of the order of the number of cones (the
        scale makes up for energies normalised to total volume 1); scaled by it too, SCS took 13,000
        iterations for the first phase-I solve of the bsi bar (336 tets), 1,350 unscaled (decision 7).
        """
        return 1.0 if phase1 else self.objective_scale

    # --------------------------------------------------------------- rewrite
    def rewrite(self, phase1: bool = False, min_lmi: MinLmiHook | None = None, margin: float = 0.0) -> cp.Problem:
        """The plain CVXPY problem for the anchors' current values.

        Parameters
        ----------
        phase1 : bool
            Add slacks ``ξ ≥ 0`` to every ``sigma_min`` LMI (``Rᵀ A ⪰ (s - ξ) I``)
            and minimise their sum instead of the objective.
        min_lmi : callable, optional
            Constraints in place of each anchored ``sigma_min`` LMI (:data:`MinLmiHook`);
            the result is then anchor-free and never cached.
        margin : float
            Tighten every LMI by this much (``σmax(A) <= t − margin``, ``sym(Rᵀ A) ⪰ (s + margin) I``): room
            for a first-order solver's constraint violation; never cached.

        Returns
        -------
        cvxpy.Problem
            In ``"parameter"`` mode the same object is returned every time.
        """
        if min_lmi is not None or margin:
            self._min_lmi, self._margin = min_lmi, float(margin)
            try:
                return self._rewrite(phase1)
            finally:
                self._min_lmi, self._margin = None, 0.0
        if self.anchor_mode == "parameter" and phase1 in self._cached:
            return self._cached[phase1]
        return self._rewrite(phase1)

    def _rewrite(self, phase1: bool) -> cp.Problem:
        memo: dict[int, object] = {}
        extra: list[Constraint] = []
        obj = self._rw(self.problem.objective, memo, extra, phase1)
        cons = [self._rw(c, memo, extra, phase1) for c in self.problem.constraints]
        if phase1:
            slack_terms = [cp.sum(e.slack) for e in self._expansions.values() if e.slack is not None]
            extra += [e.slack >= 0 for e in self._expansions.values() if e.slack is not None]
            obj = cp.Minimize(cp.sum(cp.hstack(slack_terms)) if slack_terms else cp.Constant(0.0))
        scale = self.scale_of(phase1)
        if scale != 1.0:
            obj = type(obj)(scale * obj.args[0])
        prob = cp.Problem(obj, cons + extra)
        if self.anchor_mode == "parameter" and self._min_lmi is None and not self._margin:
            self._cached[phase1] = prob
        return prob

    def _rw(self, node: Any, memo: dict[int, Any], extra: list[Constraint], phase1: bool) -> Any:
        """``node`` with atoms expanded and anchors replaced (a CVXPY expression, constraint or objective)."""
        key = id(node)
        if key in memo:
            return memo[key]
        out: Any
        if isinstance(node, Anchor):
            out = node if self.anchor_mode == "parameter" else cp.Constant(node.value)
        elif isinstance(node, Leaf):
            out = node
        else:
            new_args = [self._rw(a, memo, extra, phase1) for a in node.args]
            if isinstance(node, SigmaMax):
                out = self._expand_max(node, new_args[0], extra)
            elif isinstance(node, SigmaMin):
                out = self._expand_min(node, new_args[0], extra, phase1)
            elif all(n is o for n, o in zip(new_args, node.args, strict=True)):
                out = node
            else:
                out = node.copy(new_args)
        memo[key] = out
        return out

    def _expand_max(self, atom: SigmaMax, A: cp.Expression, extra: list[Constraint]) -> cp.Expression:
        exp = self.expansion(atom)
        extra.append(sigma_max_lmi(A, exp.epigraph - self._margin if self._margin else exp.epigraph))
        return exp.epigraph

    def _expand_min(self, atom: SigmaMin, A: cp.Expression, extra: list[Constraint], phase1: bool) -> cp.Expression:
        exp = self.expansion(atom)
        level = exp.epigraph - exp.slack if phase1 else exp.epigraph
        if self._margin:
            level = level + self._margin
        if self._min_lmi is not None:
            extra.extend(self._min_lmi(atom, A, level))
            return exp.epigraph
        R: np.ndarray | cp.Expression
        if self.anchor_mode == "parameter":
            R = atom.anchor
        else:
            assert atom.anchor.value is not None  # an Anchor always holds rotations (its setter refuses None)
            R = np.asarray(atom.anchor.value, dtype=float)
        extra.append(sigma_min_lmi(A, level, R))
        return exp.epigraph


def problem_anchors(problem: cp.Problem) -> list[Anchor]:
    """Every :class:`Anchor` of ``problem`` (of its ``sigma_min`` atoms and its expressions), in order."""
    return list(Rewriter(problem).anchors)
