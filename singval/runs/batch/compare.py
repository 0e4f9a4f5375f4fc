"""``singval compare``: one config over solvers × tolerance presets, as one rich table.

The runs are a batch like any other (own process per run, rows in a store): with a ``--db`` they
are kept and reused next time; without one a temporary store is used.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, cast

from rich.console import JustifyMethod
from rich.table import Table

from singval.runs.batch.cells import number_text
from singval.runs.batch.stats import SOLVED, relative_difference

__all__ = ["comparison_rows", "comparison_table"]


def _f(v: Any, spec: str) -> str:
    return number_text(v, spec, missing="-")


def comparison_rows(rows: Sequence[dict]) -> list[dict]:
    """Rows with ``rel_objective``: the relative objective difference to the best certified run (to the
    best finite objective when none is certified)."""
    solved = [float(r["objective"]) for r in rows if r.get("status") == SOLVED and r.get("objective") is not None]
    anyobj = [float(r["objective"]) for r in rows if r.get("objective") is not None]
    pool = solved or anyobj
    best = min(pool) if pool else None
    out = []
    for r in rows:
        r = dict(r)
        r["rel_objective"] = relative_difference(r.get("objective"), best)
        out.append(r)
    return out


def comparison_table(rows: Sequence[dict], title: str | None = None) -> Table:
    """The comparison as a rich table (one line per solver × preset)."""
    rows = comparison_rows(rows)
    t = Table(title=title, show_lines=False, header_style="bold")
    for name, just in (("solver", "left"), ("version", "left"), ("preset", "left"), ("status", "left"),
                       ("objective", "right"), ("rel. diff", "right"), ("max distortion", "right"),
                       ("bound", "right"), ("worst viol.", "right"), ("flips", "right"), ("iters", "right"),
                       ("solver its", "right"), ("compile s", "right"), ("solve s", "right"), ("total s", "right")):
        t.add_column(name, justify=cast(JustifyMethod, just), overflow="fold")
    for r in rows:
        st = str(r.get("status"))
        style = "green" if st == SOLVED else ("yellow" if st in ("bound_violated", "infeasible") else "red")
        rel = r.get("rel_objective")
        t.add_row(str(r.get("solver") or r.get("solver_requested")), str(r.get("solver_version") or "-"),
                  str(r.get("preset")), f"[{style}]{st}[/]", _f(r.get("objective"), ".8g"),
                  "best" if rel == 0 else _f(rel, ".2e"), _f(r.get("max_distortion"), ".6g"),
                  _f(r.get("distortion_bound"), ".4g"), _f(r.get("worst_violation"), ".2e"),
                  _f(r.get("flips"), ".0f"), _f(r.get("iterations"), ".0f"), _f(r.get("solver_iterations"), ".0f"),
                  _f(r.get("compile_time"), ".2f"), _f(r.get("solve_time"), ".2f"), _f(r.get("total_time"), ".2f"))
    return t
