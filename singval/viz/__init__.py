"""Off-screen rendering of meshes to PNG (pyvista). Not needed by the numerics."""

from singval.viz.colors import bound_annotation, color_range
from singval.viz.render import (
    RenderError,
    render_mesh,
    render_surfaces,
    rendering_available,
)

__all__ = ["bound_annotation", "color_range", "RenderError", "render_mesh", "render_surfaces", "rendering_available"]
