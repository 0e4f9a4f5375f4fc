"""The table of runs of a results database (``results.sqlite`` of ``singval batch``), read for the viewer."""

from __future__ import annotations

import contextlib
import json
import math
import sqlite3
from pathlib import Path
from typing import Any

from singval.view.errors import ViewError

__all__ = ["HEADERS", "is_database", "load_table"]

#: Columns of the runs table: (key, title), in display order.
HEADERS = (
    ("config", "config"), ("solver", "solver"), ("sweep", "sweep"), ("status", "status"),
    ("objective", "objective"), ("max_distortion", "max distortion"), ("time", "time (s)"),
)


def is_database(path: str | Path) -> bool:
    """Whether ``path`` is a file starting with SQLite's header (a results database)."""
    p = Path(path)
    if not p.is_file():
        return False
    try:
        with p.open("rb") as f:
            return f.read(16) == b"SQLite format 3\x00"
    except OSError:
        return False


def finite_number(v: Any) -> float | None:
    """``v`` as a finite float, else None (also for text that is not a number)."""
    try:
        x = float(v)
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def _sweep_text(sweep: Any) -> str:
    if isinstance(sweep, dict):
        return ", ".join(f"{k}={v}" for k, v in sweep.items())
    return "" if sweep in (None, "", "{}") else str(sweep)


def _folder(row: dict, db: Path) -> str | None:
    out = row.get("output_path")
    if not out:
        return None
    p = Path(out)
    if not p.is_absolute():
        p = db.parent / p
    return str(p) if (p / "result.json").exists() else None


def load_table(path: str | Path) -> list[dict]:
    """One dict per run row: the :data:`HEADERS` keys plus ``run_key``, ``app`` and ``folder`` (the run
    folder when it still holds a ``result.json``, else None).

    Raises
    ------
    ViewError
        The file is not a results database (or cannot be read).
    """
    db = Path(path)
    try:  # read-only, with sqlite3 itself: the viewer stays below singval.runs (no import cycle through singval)
        con = sqlite3.connect(f"file:{db.resolve().as_posix()}?mode=ro", uri=True, timeout=10.0)
        try:
            con.row_factory = sqlite3.Row
            rows = [dict(r) for r in con.execute("SELECT * FROM runs ORDER BY finished, run_key")]
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise ViewError(f"{db}: cannot read the runs table ({exc}); is it a results.sqlite written by "
                        "`singval batch`?") from None
    for r in rows:
        if isinstance(r.get("sweep"), str):
            with contextlib.suppress(ValueError):
                r["sweep"] = json.loads(r["sweep"])
    table = []
    for r in rows:
        cfg = r.get("config_file") or ""
        table.append({
            "run_key": r.get("run_key"),
            "app": r.get("app"),
            "config": r.get("name") or (Path(cfg).stem if cfg else "?"),
            "solver": r.get("solver") or r.get("solver_requested") or "",
            "sweep": _sweep_text(r.get("sweep")),
            "status": r.get("status"),
            "objective": finite_number(r.get("objective")),
            "max_distortion": finite_number(r.get("max_distortion")),
            "time": finite_number(r.get("total_time")),
            "folder": _folder(r, db),
        })
    return table
