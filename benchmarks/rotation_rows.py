"""What every section of ``bench_rotations.py`` uses: the rows it records (``ROWS``, written to the CSV), and the
independent references (scipy only: Slerp, a Riemannian gradient-descent Karcher mean, random clusters), which
are the tests' own (``tests/rotation_refs.py``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from tests.rotation_refs import cluster, riemannian_mean, slerp  # noqa: E402

__all__ = ["ROWS", "cluster", "deg", "record", "riemannian_mean", "slerp"]

ROWS: list[dict] = []


def record(section: str, metric: str, value: float, **keys) -> None:
    ROWS.append(dict(section=section, metric=metric, value=float(value), **{k: v for k, v in keys.items()}))


def deg(x) -> float:
    return float(np.degrees(np.max(x)))
