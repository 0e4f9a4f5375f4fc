"""Points of the loop: variable snapshots, re-anchoring, and the bound checks that accept or reject a point."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from singval.atoms.sigma_max import SigmaMax
from singval.atoms.sigma_min import SigmaMin
from singval.iterate.result import AtomCertificate
from singval.lowering.rewrite import Rewriter
from singval.memo import singular_values
from singval.rotations import project_to_rotations

__all__ = ["Point", "INACCURATE_VIOLATION_RTOL", "n_cones", "n_elements", "anchored_values", "reanchor", "step_size",
           "snapshot", "restore", "go_back", "certify_atoms", "breaks_bounds", "fallback_point"]

#: variable id -> a copy of its value (``None`` for a variable without one)
Point = dict[int, np.ndarray | None]

#: relative bound violation above which an ``optimal_inaccurate`` iterate is not accepted
INACCURATE_VIOLATION_RTOL = 1e-4


def n_cones(rewriter: Rewriter) -> int:
    """Number of singular-value matrices (d×d blocks) of the rewriter's atoms."""
    return int(sum(np.prod(a.args[0].shape[:-2], dtype=int) for a in rewriter.atoms))


def n_elements(rewriter: Rewriter) -> int:
    """Matrices in the largest singular-value atom (the mesh's elements for a map's atoms); 0 without atoms."""
    return max((int(np.prod(a.args[0].shape[:-2], dtype=int)) for a in rewriter.atoms), default=0)


def anchored_values(rewriter: Rewriter) -> dict[int, np.ndarray]:
    """Current value of every anchored expression, by ``id`` of the expression, shape (..., d, d) each."""
    values: dict[int, np.ndarray] = {}
    for anchor in rewriter.anchors:
        expr = anchor.expr
        if expr is not None and id(expr) not in values:  # the Rewriter checked every anchor has one
            val = expr.value
            if val is not None:
                values[id(expr)] = np.asarray(val, dtype=float)
    return values


def reanchor(rewriter: Rewriter, values: dict[int, np.ndarray]) -> None:
    """Set every anchor to the polar rotation of its expression's value in ``values``."""
    rotations: dict[int, np.ndarray] = {}
    for anchor in rewriter.anchors:
        key = id(anchor.expr)
        if key not in values:
            continue
        if key not in rotations:
            rotations[key] = project_to_rotations(values[key])
        anchor.value = rotations[key]


def step_size(prev: dict[int, np.ndarray] | None, cur: dict[int, np.ndarray]) -> float | None:
    """``max_j ||A_j^(n) - A_j^(n-1)||_F`` over the anchored expressions (Algorithm 2's test); None at the start."""
    if not prev:
        return None
    steps = [np.sqrt(((cur[k] - prev[k]) ** 2).sum(axis=(-2, -1))).max() for k in cur if k in prev]
    return float(max(steps)) if steps else None


def snapshot(problem: cp.Problem) -> Point:
    """A copy of every variable's value."""
    return {id(v): (None if v.value is None else np.array(v.value, copy=True)) for v in problem.variables()}


def restore(problem: cp.Problem, snap: Point) -> None:
    """Put back the values of ``snap`` (variables without a value there keep theirs)."""
    for v in problem.variables():
        val = snap.get(id(v))
        if val is not None:
            v.value = val


def go_back(problem: cp.Problem, rewriter: Rewriter, point: Point) -> None:
    """Restore ``point`` and re-anchor at it."""
    restore(problem, point)
    reanchor(rewriter, anchored_values(rewriter))


def _singular_values(atoms: list[SigmaMax | SigmaMin]) -> dict[int, np.ndarray] | None:
    """Each atom's singular values by numpy SVD (``id(atom)`` -> shape (..., d)); None if a value is unset."""
    out: dict[int, np.ndarray] = {}
    for atom in atoms:
        val = atom.args[0].value
        if val is None:
            return None
        if id(atom) not in out:
            out[id(atom)] = singular_values(val)  # remembered by content: the atoms' own values share it
    return out


def certify_atoms(problem: cp.Problem, rewriter: Rewriter) -> AtomCertificate | None:
    """σ range of every atom's argument by numpy SVD, flips of the ``sigma_min`` ones, worst constraint violation."""
    svals = _singular_values(list(rewriter.atoms))
    if svals is None:
        return None
    smax, smin, flips = [], [], 0
    for atom in rewriter.atoms:  # svals holds every atom, each with a value (else it is None)
        sv = svals[id(atom)]
        smax.append(sv[..., 0].max())
        smin.append(sv[..., -1].min())
        if isinstance(atom, SigmaMin):
            flips += int(np.sum(np.linalg.det(np.asarray(atom.args[0].value, dtype=float)) < 0))
    violations = []
    for con in problem.constraints:
        try:
            v = con.violation()
        except (ValueError, TypeError):
            continue
        if v is not None:
            violations.append(float(np.max(v)) if np.size(v) else 0.0)
    return AtomCertificate(
        sigma_max=float(max(smax)) if smax else float("nan"),
        sigma_min=float(min(smin)) if smin else float("nan"),
        flips=flips,
        max_violation=max(violations) if violations else 0.0,
    )


def _atoms_in(expr: object) -> list[SigmaMax | SigmaMin]:
    """The singular-value atoms in the expression tree of ``expr`` (a constraint or an expression)."""
    found: list[SigmaMax | SigmaMin] = []
    stack = list(getattr(expr, "args", []))
    while stack:
        node = stack.pop()
        if isinstance(node, (SigmaMax, SigmaMin)):
            found.append(node)
        stack.extend(getattr(node, "args", []))
    return found


def _element_scale(atoms: list[SigmaMax | SigmaMin], shape: tuple[int, ...], fallback: float,
                   svals: dict[int, np.ndarray]) -> np.ndarray | float:
    """Per-entry scale of a constraint's violation: the σmax of the element each entry bounds, shape ``shape``.

    ``atoms``: the constraint's singular-value atoms (:func:`_atoms_in`). A constraint on a stack of matrices
    (``σmax(A_j) <= k σmin(A_j)``, shape (m,)) is judged per element, so a crushed element (σ ~ 1e-3 of the
    median) counts as much as a large one; a constraint whose entries do not match its atoms' stacks (a sum, a
    scalar) keeps ``fallback`` (``max(1, σmax)`` over all atoms).
    """
    scales = []
    for atom in atoms:
        val = atom.args[0].value
        if val is None:
            continue
        known = svals.get(id(atom))
        s = (known if known is not None else singular_values(val))[..., 0]
        if s.shape == shape:
            scales.append(s)
    if not scales:
        return fallback
    scale: np.ndarray = np.maximum(np.max(scales, axis=0), np.finfo(float).tiny)
    return scale


def breaks_bounds(problem: cp.Problem, rewriter: Rewriter, rtol: float = INACCURATE_VIOLATION_RTOL,
                  bounds_only: bool = False) -> float | None:
    """The worst relative bound violation of the current point (re-anchored atoms), if it exceeds ``rtol``.

    Each entry of a constraint that holds a singular-value atom is measured against the σmax of the element
    it bounds (:func:`_element_scale`), as the certificate ``σmax/σmin <= k (1 + rtol)`` does; other
    constraints against ``max(1, σmax)`` over all atoms, or not at all with ``bounds_only``. Returns
    ``violation / scale`` of the worst entry.
    """
    svals = _singular_values(list(rewriter.atoms))  # one SVD per atom, shared by the scales
    if svals is None:
        return None
    sigma_max = max((float(sv[..., 0].max()) for sv in svals.values()), default=float("nan"))
    fallback = max(1.0, sigma_max) if np.isfinite(sigma_max) else 1.0
    worst = 0.0
    for con in problem.constraints:
        atoms = _atoms_in(con)
        if bounds_only and not atoms:
            continue
        try:
            v = con.violation()
        except (ValueError, TypeError):
            continue
        if v is None or not np.size(v):
            continue
        v = np.asarray(v, dtype=float)
        scale = _element_scale(atoms, v.shape, fallback, svals) if atoms else fallback
        worst = max(worst, float(np.max(v / scale)))
    return worst if worst > rtol else None


def fallback_point(problem: cp.Problem, rewriter: Rewriter, good: Point | None, start: Point | None) -> Point | None:
    """The last accepted iterate, or the starting point if it meets the bounds (checked re-anchored)."""
    if good is not None:
        return good
    if start is None or any(v is None for v in start.values()):
        return None
    current = snapshot(problem)
    go_back(problem, rewriter, start)
    ok = breaks_bounds(problem, rewriter) is None
    go_back(problem, rewriter, current)
    return start if ok else None
