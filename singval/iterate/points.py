"""Points of the loop: variable snapshots, re-anchoring, and the bound checks that accept or reject a point."""

from __future__ import annotations

import cvxpy as cp
import numpy as np

from singval.atoms.sigma_min import SigmaMin
from singval.iterate.result import AtomCertificate
from singval.lowering.rewrite import Rewriter
from singval.rotations import project_to_rotations

__all__ = ["Point", "INACCURATE_VIOLATION_RTOL", "n_cones", "anchored_values", "reanchor", "step_size", "snapshot",
           "restore", "go_back", "certify_atoms", "breaks_bounds", "fallback_point"]

#: variable id -> a copy of its value (``None`` for a variable without one)
Point = dict[int, np.ndarray | None]

#: relative bound violation above which an ``optimal_inaccurate`` iterate is not accepted
INACCURATE_VIOLATION_RTOL = 1e-4


def n_cones(rewriter: Rewriter) -> int:
    """Number of singular-value matrices (d×d blocks) of the rewriter's atoms."""
    return int(sum(np.prod(a.args[0].shape[:-2], dtype=int) for a in rewriter.atoms))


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


def certify_atoms(problem: cp.Problem, rewriter: Rewriter) -> AtomCertificate | None:
    """σ range of every atom's argument by numpy SVD, flips of the ``sigma_min`` ones, worst constraint violation."""
    smax, smin, flips = [], [], 0
    for atom in rewriter.atoms:
        val = atom.args[0].value
        if val is None:
            return None
        sv = np.linalg.svd(np.asarray(val, dtype=float), compute_uv=False)
        smax.append(sv[..., 0].max())
        smin.append(sv[..., -1].min())
        if isinstance(atom, SigmaMin):
            flips += int(np.sum(np.linalg.det(np.asarray(val, dtype=float)) < 0))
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


def breaks_bounds(problem: cp.Problem, rewriter: Rewriter, rtol: float = INACCURATE_VIOLATION_RTOL) -> float | None:
    """The constraint violation of the current point (re-anchored atoms) if it exceeds ``rtol · max(1, σmax)``."""
    cert = certify_atoms(problem, rewriter)
    if cert is None:
        return None
    scale = max(1.0, cert.sigma_max) if np.isfinite(cert.sigma_max) else 1.0
    return cert.max_violation if cert.max_violation > rtol * scale else None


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
