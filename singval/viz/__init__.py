"""Off-screen rendering of meshes to PNG (pyvista). Not needed by the numerics.

The rendering names load on first use (PEP 562), so :mod:`singval.viz.colors` (used by ``singval view``)
does not import the renderer and the mesh package.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from singval.viz.colors import bound_annotation, color_range, field_color_range

if TYPE_CHECKING:
    from singval.viz.render import RenderError, render_mesh, render_surfaces, rendering_available

__all__ = ["bound_annotation", "color_range", "field_color_range", "RenderError", "render_mesh", "render_surfaces",
           "rendering_available"]

_RENDER = ("RenderError", "render_mesh", "render_surfaces", "rendering_available")


def __getattr__(name: str) -> Any:
    if name not in _RENDER:
        raise AttributeError(f"module 'singval.viz' has no attribute {name!r}")
    value = getattr(importlib.import_module("singval.viz.render"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
