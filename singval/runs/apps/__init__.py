"""One runner per application: config model → the app's plain-argument call.

The registry (:mod:`~singval.runs.apps.registry`) and one module per application:
:mod:`~singval.runs.apps.mesh_apps` (deformation, quasiconformal: rest mesh + handles from
:func:`singval.runs.setup.prepare_mesh_app`, files from :func:`singval.runs.outputs.write_map_outputs`),
:mod:`~singval.runs.apps.rotations`, :mod:`~singval.runs.apps.parameterization`, :mod:`~singval.runs.apps.icp`.

Adding an application: its options in :mod:`singval.options`, its model in :mod:`singval.config`, and a module
here with a function decorated ``@register("<app>", prepare=..., write=..., check=...)`` that calls the app with
``**call_kwargs(cfg, <Options>)``; import the module below.
"""

from singval.runs.apps import icp, mesh_apps, parameterization, rotations  # noqa: F401  (registers the runners)
from singval.runs.apps.icp import IcpInputs, prepare_icp
from singval.runs.apps.parameterization import ParamInputs, prepare_parameterization
from singval.runs.apps.registry import RUNNERS, AppRunner, get_runner, register
from singval.runs.apps.rotations import RotationInputs, prepare_rotation_app, rotation_from_spec

__all__ = ["RUNNERS", "AppRunner", "IcpInputs", "ParamInputs", "RotationInputs", "get_runner", "prepare_icp",
           "prepare_parameterization", "prepare_rotation_app", "register", "rotation_from_spec"]
