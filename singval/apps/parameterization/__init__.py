"""Volumetric parameterisation onto a cube (paper §6.1, Figure 3, Table 1).

:func:`parameterize` is the entry point (plain arguments, returns a :class:`~singval.apps.result.MapResult`);
:func:`prepare` exposes the mesh/boundary stage, :data:`SAMPLES` the named sample meshes.
"""

from singval.apps.parameterization.app import (
           distance_to,
           feasible_start,
           parameterize,
           timing_summary,
)
from singval.apps.parameterization.cube import (
           FACE_NAMES,
           CubeBoundary,
           build_cube_boundary,
           sphere_to_cube,
)
from singval.apps.parameterization.prepare import Prepared, initial_map, prepare
from singval.apps.parameterization.sources import (
           SAMPLES,
           check_genus0,
           load_source,
           sample_path,
)
from singval.apps.parameterization.sphere import spherical_embedding

__all__ = [
           "FACE_NAMES",
           "SAMPLES",
           "CubeBoundary",
           "Prepared",
           "build_cube_boundary",
           "check_genus0",
           "distance_to",
           "feasible_start",
           "initial_map",
           "load_source",
           "parameterize",
           "prepare",
           "sample_path",
           "sphere_to_cube",
           "spherical_embedding",
           "timing_summary",
]
