"""How a value reads in a table cell: a number in a format, a missing or non-finite one as a dash."""

from __future__ import annotations

import math
from typing import Any

__all__ = ["number_text"]


def number_text(v: Any, spec: str = ".4g", missing: str = "–") -> str:
    """``v`` formatted by ``spec`` when it is a finite number; ``missing`` for None, NaN and inf; text as it is."""
    if v is None:
        return missing
    try:
        x = float(v)
    except (TypeError, ValueError):
        return str(v)
    return format(x, spec) if math.isfinite(x) else missing
