"""The results CSVs of the benchmarks: written in one way (:func:`write_rows`), read back with numbers parsed again
(:func:`read_rows`, for ``--append`` / ``--rows-from``)."""

from __future__ import annotations

import csv
from collections.abc import Iterable, Mapping
from pathlib import Path


def _number(text: str) -> int | float | str:
    if text.lstrip("-").isdigit():
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def read_rows(path: Path, *, missing_ok: bool = False, drop_empty: bool = False) -> list[dict]:
    """The rows of a benchmark CSV as dicts, with ints and floats parsed back (other text unchanged).

    Parameters
    ----------
    path : Path
    missing_ok : bool
        A missing file gives no rows instead of ``FileNotFoundError``.
    drop_empty : bool
        Leave empty cells out of the row (so ``row.get(key)`` is None) instead of keeping ``""``.
    """
    if missing_ok and not path.exists():
        return []
    with open(path, newline="") as fh:
        return [{k: _number(v) for k, v in r.items() if not (drop_empty and v == "")} for r in csv.DictReader(fh)]


def write_rows(path: Path, rows: Iterable[Mapping], fields: list[str] | None = None) -> None:
    """Write ``rows`` to the CSV ``path`` (replaced) with a header line.

    Parameters
    ----------
    path : Path
    rows : iterable of mappings
    fields : list of str, optional
        The columns, in order; keys of a row not among them are left out, missing ones are empty. Default: every
        key of every row, sorted.
    """
    rows = list(rows)
    cols = sorted({k for r in rows for k in r}) if fields is None else fields
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols, extrasaction="ignore")
        w.writeheader()
        w.writerows(rows)


def write_results(out: Path, rows: Iterable[Mapping], markdown: str, fields: list[str] | None = None) -> None:
    """A benchmark's results: the rows into ``out.csv`` (:func:`write_rows`) and the report into ``out.md``.

    Parameters
    ----------
    out : Path
        The results' path without its suffix (e.g. ``benchmarks/results/bench_core``).
    rows : iterable of mappings
    markdown : str
        The report (a newline is added when it has none).
    fields : list of str, optional
        The CSV's columns (default: every key, sorted).
    """
    write_rows(out.with_suffix(".csv"), rows, fields)
    out.with_suffix(".md").write_text(markdown if markdown.endswith("\n") else markdown + "\n")


def md_row(*cells: object) -> str:
    """One row of a Markdown table: ``| a | b | ... |`` (cells formatted by the caller, or by ``str``)."""
    return "| " + " | ".join(str(c) for c in cells) + " |"


def error_lines(rows: Iterable[Mapping], label: str) -> list[str]:
    """The rows that hold an ``error`` as a Markdown list after a blank line: ``- <label>: <error>``.

    ``label`` is a :meth:`str.format` pattern over the row's keys, e.g. ``"{model} / {variant}"``.
    """
    return [""] + [f"- {label.format(**r)}: {r['error']}" for r in rows if r.get("error")]
