"""Off-screen matplotlib figures (no pyplot state) and atomic PNG saving, shared by every plot module."""

from __future__ import annotations

import os
from pathlib import Path

from singval.atomic import atomic_target

__all__ = ["new_figure", "save_png"]


def new_figure(w: float = 8.0, h: float = 4.8):
    """A matplotlib ``Figure`` of ``w`` × ``h`` inches on an Agg canvas (works without a display)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(w, h), dpi=110)
    FigureCanvasAgg(fig)
    return fig


def save_png(fig, path: str | os.PathLike) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary file + rename), so a crash never leaves half a PNG."""
    path = Path(path)
    with atomic_target(path, suffix=".tmp.png") as tmp:
        fig.savefig(tmp, format="png")
    return path
