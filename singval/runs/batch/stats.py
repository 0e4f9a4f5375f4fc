"""Benchmark statistics over result rows (plain Python + numpy): shifted geometric means, relative
objective gaps, Dolan–Moré performance profiles, success rates.

Conventions (as in qpbenchmark): a run is *solved* when its status is ``certified``; times are the
run's ``total_time`` (seconds); a problem is one ``problem_key`` (the resolved config without the
solver section), and a "solver" is a solver + tolerance preset pair when several presets appear.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "SOLVED",
    "latest_rows",
    "objective_gaps",
    "performance_profile",
    "relative_difference",
    "shifted_geometric_mean",
    "solver_label",
    "table_by_problem",
]

SOLVED = "certified"


def shifted_geometric_mean(values: Iterable[float], shift: float = 10.0) -> float:
    """``exp(mean(log(t + shift))) - shift`` (NaN for no values).

    >>> round(shifted_geometric_mean([1.0, 100.0], shift=10.0), 6)
    24.785054
    """
    v = np.asarray([float(x) for x in values], dtype=float)
    if v.size == 0:
        return float("nan")
    if np.any(v + shift <= 0):
        raise ValueError("values + shift must be positive")
    return float(np.exp(np.mean(np.log(v + shift))) - shift)


def relative_difference(value: float | None, best: float | None) -> float | None:
    """``(value - best) / max(|best|, 1e-12)``; None when either is missing."""
    if value is None or best is None or not (math.isfinite(value) and math.isfinite(best)):
        return None
    return (float(value) - float(best)) / max(abs(float(best)), 1e-12)


def solver_label(row: Mapping[str, Any], with_preset: bool) -> str:
    """``SCS`` or ``SCS/high``."""
    s = row.get("solver") or row.get("solver_requested") or "?"
    return f"{s}/{row.get('preset')}" if with_preset else str(s)


def latest_rows(rows: Sequence[Mapping[str, Any]]) -> list[dict]:
    """One row per (problem, requested solver, preset): the most recently finished (older singval versions'
    rows of the same run are dropped)."""
    best: dict[tuple, dict] = {}
    for r in rows:
        k = (r.get("problem_key"), r.get("solver_requested"), r.get("preset"))
        if k not in best or str(r.get("finished") or "") >= str(best[k].get("finished") or ""):
            best[k] = dict(r)
    return list(best.values())


def table_by_problem(rows: Sequence[Mapping[str, Any]], with_preset: bool) -> dict[str, dict[str, dict]]:
    """problem_key -> solver label -> row."""
    out: dict[str, dict[str, dict]] = defaultdict(dict)
    for r in rows:
        out[str(r.get("problem_key"))][solver_label(r, with_preset)] = dict(r)
    return dict(out)


def _finite(x: Any) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(float(x))


def objective_gaps(by_problem: Mapping[str, Mapping[str, Mapping[str, Any]]]) -> dict[str, dict[str, float | None]]:
    """problem -> solver -> relative objective gap to the best *solved* objective of that problem
    (None when the run is not solved or nobody solved the problem). Objectives are minimised."""
    out: dict[str, dict[str, float | None]] = {}
    for p, runs in by_problem.items():
        solved = [float(r["objective"]) for r in runs.values()
                  if r.get("status") == SOLVED and _finite(r.get("objective"))]
        best = min(solved) if solved else None
        out[p] = {s: (relative_difference(r.get("objective"), best) if r.get("status") == SOLVED else None)
                  for s, r in runs.items()}
    return out


def performance_profile(by_problem: Mapping[str, Mapping[str, Mapping[str, Any]]], solvers: Sequence[str],
                        key: str = "total_time") -> tuple[dict[str, np.ndarray], float]:
    """Dolan–Moré performance ratios ``r[p, s] = t[p, s] / min_s t[p, s]`` (inf when ``s`` did not solve
    ``p`` or did not run it).

    Returns
    -------
    ratios : dict solver -> ndarray, shape (n_problems,)
    tau_max : float
        Largest finite ratio (at least 1).
    """
    probs = sorted(by_problem)
    ratios = {s: np.full(len(probs), np.inf) for s in solvers}
    tau_max = 1.0
    for i, p in enumerate(probs):
        t = {s: float(r[key]) for s, r in by_problem[p].items()
             if r.get("status") == SOLVED and _finite(r.get(key)) and s in ratios}
        if not t:
            continue
        best = max(min(t.values()), 1e-9)
        for s, v in t.items():
            ratios[s][i] = max(v, 1e-9) / best
            tau_max = max(tau_max, ratios[s][i])
    return ratios, tau_max
