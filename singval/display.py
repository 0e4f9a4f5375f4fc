"""Compact text and HTML summaries of results, for ``repr`` and Jupyter's ``_repr_html_``.

Results hold large arrays (anchors, per-element certificates, positions); their reprs show
facts and summarise arrays by shape. Full data stays on the attributes. Numpy only.
"""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["brief", "facts_repr", "facts_html", "sparkline_svg"]

#: the longest text form of one fact in a repr
_MAX_FACT = 60


def brief(value: Any) -> str:
    """A short text form of one value: arrays by shape, floats to 6 significant digits.

    Parameters
    ----------
    value : object

    Returns
    -------
    str
    """
    if isinstance(value, np.ndarray):
        return f"array{value.shape}" if value.size > 4 else np.array2string(value, precision=6, separator=", ")
    if isinstance(value, bool | np.bool_):
        return str(bool(value))
    if isinstance(value, float | np.floating):
        v = float(value)
        return f"{v:.6g}" if math.isfinite(v) else str(v)
    if isinstance(value, Mapping):
        return f"{{{len(value)} items}}" if len(value) > 3 else "{" + ", ".join(
            f"{k}: {brief(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple) and not isinstance(value, str):
        return f"[{len(value)} items]" if len(value) > 3 else "[" + ", ".join(brief(v) for v in value) + "]"
    text = str(value)
    return text if len(text) <= _MAX_FACT else text[: _MAX_FACT - 1] + "…"


def _shown(facts: Mapping[str, Any]) -> list[tuple[str, str]]:
    return [(k, brief(v)) for k, v in facts.items() if v is not None and not (isinstance(v, str) and not v)]


def facts_repr(name: str, facts: Mapping[str, Any]) -> str:
    """One-line ``Name(key=value, ...)`` form of ``facts`` (``None`` and empty values left out).

    Parameters
    ----------
    name : str
        Class name.
    facts : mapping of str to object

    Returns
    -------
    str
    """
    return f"{name}(" + ", ".join(f"{k}={v}" for k, v in _shown(facts)) + ")"


def sparkline_svg(values: Sequence[float | None], width: int = 160, height: int = 32) -> str:
    """An inline SVG polyline of ``values`` (e.g. the objective per iteration); empty for < 2 finite values.

    Parameters
    ----------
    values : sequence of float, shape (n,)
    width, height : int
        Pixels.

    Returns
    -------
    str
        ``<svg>…</svg>`` or ``""``.
    """
    y = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if y.size < 2:
        return ""
    lo, hi = float(y.min()), float(y.max())
    span = hi - lo if hi > lo else 1.0
    xs = np.linspace(2, width - 2, y.size)
    ys = height - 2 - (y - lo) / span * (height - 4)
    points = " ".join(f"{a:.1f},{b:.1f}" for a, b in zip(xs, ys, strict=True))
    return (f'<svg width="{width}" height="{height}" viewBox="0 0 {width} {height}" role="img" '
            f'aria-label="objective per iteration"><polyline fill="none" stroke="#1f77b4" stroke-width="1.5" '
            f'points="{points}"/></svg>')


def facts_html(name: str, facts: Mapping[str, Any], history: Sequence[float | None] | None = None,
               history_label: str = "objective") -> str:
    """A small HTML table of ``facts`` with an optional sparkline of ``history``.

    Parameters
    ----------
    name : str
        Title (class name).
    facts : mapping of str to object
    history : sequence of float (None entries skipped), optional
        Drawn as a sparkline row (e.g. objective per main iteration).
    history_label : str

    Returns
    -------
    str
    """
    rows = "".join(f"<tr><th style='text-align:left'>{html.escape(k)}</th><td style='text-align:left'>"
                   f"{html.escape(v)}</td></tr>" for k, v in _shown(facts))
    spark = sparkline_svg(history or [])
    if spark:
        rows += f"<tr><th style='text-align:left'>{html.escape(history_label)}</th><td>{spark}</td></tr>"
    return f"<div><strong>{html.escape(name)}</strong><table>{rows}</table></div>"
