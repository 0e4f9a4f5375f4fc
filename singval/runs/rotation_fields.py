"""The ``result.json`` fields that every rotation run writes (``rotation_geodesic``, ``karcher_mean``,
``rotation_explore``): the solves' history and solver, the σ range of the solver's raw matrices with the
checks against the config's tolerances, the certificate entry, the status with its notes, and the
conventions of the written numbers. :mod:`singval.runs.rotation_outputs` adds each app's facts and picture.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from singval.config.models import RotationAppConfig
from singval.names import LoopStatus, RunStatus
from singval.runs.outputs import history_totals

__all__ = ["CONVENTIONS", "certificate_fields", "check", "draw_picture", "ends_text", "flat_results", "history_rows",
           "raw_sigma", "result_fields", "sigma_checks", "solver_facts", "status_and_notes"]

log = logging.getLogger("singval.runs.rotation_outputs")  # the writers' logger: run.log reads the same lines

CONVENTIONS = {
    "quaternion": "[x, y, z, w], scalar last (scipy), w >= 0",
    "rotvec": "axis * angle, radians",
    "matrix": "rows; acts on column vectors (x' = R x)",
    "angles": "degrees unless the key says otherwise",
}


def flat_results(obj: Any, label: str) -> list[tuple[str, Any]]:
    """``(stage, singval Result)`` pairs from a Result, a GeodesicSolution or a dict of them."""
    from singval.apps.rotations import GeodesicSolution

    if obj is None:
        return []
    if isinstance(obj, dict):
        return [pair for k, v in obj.items() for pair in flat_results(v, f"{label}{k}" if label else k)]
    if isinstance(obj, GeodesicSolution):
        many = len(obj.results) > 1
        return [(f"{label}[{i}]" if many else label, r) for i, r in enumerate(obj.results)]
    return [(label, obj)]


def history_rows(pairs: Sequence[tuple[str, Any]]) -> list[dict]:
    rows = []
    for stage, res in pairs:
        for rec in res.iterations:
            rows.append({"stage": stage, **rec.to_dict()})
    return rows


def raw_sigma(results: Iterable[Any]) -> dict:
    """σ range and flips of the solver's raw matrices over the given Results (NaN when none)."""
    smin, smax, flips, n = np.inf, -np.inf, 0, 0
    for r in results:
        c = getattr(r, "certificate", None)
        if c is None:
            continue
        smin, smax = min(smin, c.sigma_min), max(smax, c.sigma_max)
        flips += int(c.flips)
        n += 1
    if not n:
        return {"sigma_min": float("nan"), "sigma_max": float("nan"), "flips": 0, "solves_certified": 0}
    return {"sigma_min": float(smin), "sigma_max": float(smax), "flips": flips, "solves_certified": n}


def solver_facts(pairs: Sequence[tuple[str, Any]], cfg: RotationAppConfig) -> dict:
    for _, r in pairs:
        return {"name": r.solver, "version": r.solver_version}
    name = (cfg.solver.name or "CLARABEL").upper()
    version = None
    from singval.errors import SingvalError
    from singval.solvers.registry import solver_version

    try:
        version = solver_version(name)
    except SingvalError as exc:
        log.debug("no version for %s: %s", name, exc)
    return {"name": name, "version": version, "note": "no convex solve was needed"}


def check(value: float | None, limit: float, *, at_least: bool = False, what: str = "") -> dict:
    if value is None or not np.isfinite(value):
        return {"value": None, "limit": limit, "ok": True, "what": what + " (nothing to check)"}
    ok = bool(value >= limit) if at_least else bool(value <= limit)
    return {"value": float(value), "limit": float(limit), "ok": ok, "what": what}


def sigma_checks(raw: dict, cfg: RotationAppConfig, *, with_sigma_tol: bool) -> dict:
    c = cfg.certify
    checks = {"raw_sigma_min": check(raw["sigma_min"], 1.0 - c.rtol, at_least=True,
                                     what="σmin of the solver's raw matrices >= 1 - rtol (the constraint)"),
              "raw_flips": check(float(raw["flips"]), 0.0, what="raw matrices with det < 0")}
    if with_sigma_tol:
        dev = max(raw["sigma_max"] - 1.0, 1.0 - raw["sigma_min"]) if np.isfinite(raw["sigma_min"]) else None
        checks["raw_sigma_deviation"] = check(dev, c.sigma_tol,
                                              what="max |σ - 1| of the raw matrices (the solution is a rotation)")
    return checks


def certificate_fields(checks: dict, raw: dict, cfg: RotationAppConfig) -> dict:
    """The ``certificate`` entry: the checks plus the keys the runner's one-line message reads."""
    smin, smax = raw["sigma_min"], raw["sigma_max"]
    return {
        "ok": all(ch["ok"] for ch in checks.values()),
        "checks": checks,
        "rtol": cfg.certify.rtol,
        "min_sigma_min": smin,
        "max_sigma_max": smax,
        # an upper bound of every raw matrix's σmax/σmin (1 for rotations)
        "max_distortion": smax / smin if np.isfinite(smin) and smin > 0 else float("nan"),
        "flips": int(raw["flips"]),
        "worst_violation": float(max(0.0, 1.0 - smin)) if np.isfinite(smin) else 0.0,
        "raw_sigma_source": "numpy SVD of the solver's matrices recorded by singval.solve (AtomCertificate)",
    }


def status_and_notes(checks: dict, results: Sequence[tuple[str, Any]]) -> tuple[str, list[str]]:
    notes = []
    for name, ch in checks.items():
        if not ch["ok"]:
            rel = ">=" if name == "raw_sigma_min" else "<="
            notes.append(f"{name} = {ch['value']:.6g} fails {rel} {ch['limit']:g} ({ch['what']})")
    for stage, r in results:
        if r.status != LoopStatus.CONVERGED:
            notes.append(f"{stage}: the re-anchoring loop ended with status {r.status!r} after {r.n_iterations} "
                         f"solves{' (' + r.message + ')' if r.message else ''}")
    for n in notes:
        log.warning(n)
    return (RunStatus.CERTIFIED if all(ch["ok"] for ch in checks.values()) else RunStatus.BOUND_VIOLATED), notes


def draw_picture(fn, *args, **kwargs) -> str | None:
    """Draw ``picture.png``; returns None or why not (a run does not fail for a picture)."""
    try:
        fn(*args, **kwargs)
    except (RuntimeError, ValueError, OSError, MemoryError) as exc:
        log.warning("picture.png not written: %s: %s", type(exc).__name__, exc)
        return f"{type(exc).__name__}: {exc}"
    return None


def result_fields(status: str, *, solver: dict, iterations: int, certificate: dict, facts: dict, data: dict,
            rows: list[dict], app_time: float, notes: list[str], headline: str, picture: str | None) -> dict:
    log.info("%s", headline)
    files = ["result.json", "run.log"] + (["picture.png"] if picture is None else [])
    return {
        "status": status,
        "headline": headline,
        "solver": solver,
        "iterations": int(iterations),
        "certificate": certificate,
        "facts": facts,
        **data,
        "conventions": CONVENTIONS,
        "history": rows,
        "totals": {**history_totals(rows), "app_time": float(app_time)},
        "notes": notes,
        "picture": "ok" if picture is None else picture,
        "files": files,
    }


def ends_text(pairs: Sequence[tuple[str, Any]]) -> str:
    return ", ".join(sorted({r.status for _, r in pairs})) or "no solve"
