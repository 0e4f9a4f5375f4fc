"""Running configs: one config → one output folder (:func:`run_config`), with the app runners in
:mod:`singval.runs.apps`. This layer glues config, mesh, apps, metrics and plots; it holds no maths.
"""

from singval.runs.runner import (
    BOUND_VIOLATED,
    CERTIFIED,
    EXIT_CODES,
    INFEASIBLE,
    INVALID,
    SOLVER_ERROR,
    RunOutcome,
    default_out_dir,
    prepare_inputs,
    run_config,
)

__all__ = ["BOUND_VIOLATED", "CERTIFIED", "EXIT_CODES", "INFEASIBLE", "INVALID", "SOLVER_ERROR", "RunOutcome",
           "default_out_dir", "prepare_inputs", "run_config"]
