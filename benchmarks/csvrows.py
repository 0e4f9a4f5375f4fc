"""Reading back the results CSVs the benchmarks write (for ``--append`` / ``--rows-from``): numbers parsed again."""

from __future__ import annotations

import csv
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
