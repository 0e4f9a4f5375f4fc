"""Shared names: energies, constraints, samples, modes and statuses, as :class:`enum.StrEnum`.

Numerics-free (standard library only), so every layer may import it: the config models, the apps,
the loop and the runner all spell a name from here instead of restating the string. A member *is*
its string value (``Energy.ARAP == "arap"``, ``f"{Energy.ARAP}" == "arap"``, ``json.dumps`` writes
``"arap"``), so comparisons with plain strings, dict keys and result files keep working.

>>> from singval.names import LoopStatus, values
>>> LoopStatus.CONVERGED == "converged"
True
>>> values(LoopStatus)
('converged', 'max_iters', 'stopped', 'stalled')
"""

from __future__ import annotations

from enum import StrEnum

__all__ = [
    "Constraint",
    "Energy",
    "IcpDeformation",
    "IcpMethod",
    "IcpSource",
    "LoopStatus",
    "ParamSample",
    "Phase1Mode",
    "Preset",
    "RunStatus",
    "SolveStatus",
    "values",
]


def values(enum: type[StrEnum]) -> tuple[str, ...]:
    """The plain string values of ``enum`` in declaration order (for messages and ``Literal`` checks)."""
    return tuple(str(m.value) for m in enum)


# ------------------------------------------------------------------------------------ problem vocabulary


class Energy(StrEnum):
    """Energies of :func:`singval.apps.deformation.deform` (paper §6.1; :data:`singval.energies.ENERGIES`)."""

    ARAP = "arap"
    AAAP = "aaap"
    DIRICHLET = "dirichlet"
    LSCM = "lscm"
    L1CM = "l1cm"


class Constraint(StrEnum):
    """Singular-value constraints of the mesh apps: bounded isometric, bounded similarity-isometric,
    bounded conformal distortion (paper §6.1)."""

    BI = "bi"
    BSI = "bsi"
    BCD = "bcd"


class Phase1Mode(StrEnum):
    """When the re-anchoring loop runs its phase-I (slack repair of infeasible first anchors)."""

    AUTO = "auto"
    ALWAYS = "always"
    NEVER = "never"


class Preset(StrEnum):
    """Solver accuracy presets (:mod:`singval.solvers.presets`)."""

    LOW = "low"
    DEFAULT = "default"
    HIGH = "high"


# ------------------------------------------------------------------------------------- samples and methods


class ParamSample(StrEnum):
    """Named surfaces of :func:`singval.apps.parameterization.parameterize` (``parameterization.SAMPLES``)."""

    AIRPLANE = "airplane"
    BONE = "bone"
    BUNNY = "bunny"
    COW = "cow"
    SPHERE = "sphere"
    FROG_LIVER = "frog-liver"
    FROG_HEART = "frog-heart"
    FROG_KIDNEY = "frog-kidney"
    FROG_BRAIN = "frog-brain"
    FROG_LUNG = "frog-lung"


class IcpSource(StrEnum):
    """Named sources of the non-rigid ICP pairs (:mod:`singval.apps.nonrigid_icp.pairs`)."""

    BONE = "bone"
    BUNNY = "bunny"
    COW = "cow"
    SPHERE = "sphere"


class IcpDeformation(StrEnum):
    """Synthetic deformations of the non-rigid ICP pairs (:func:`singval.apps.nonrigid_icp.make_pair`)."""

    BEND = "bend"
    TWIST = "twist"
    RANDOM = "random"


class IcpMethod(StrEnum):
    """Methods of :func:`singval.apps.nonrigid_icp.register_surfaces`: bsi-ICP (paper §6.2), the arap
    baseline, trimesh's Amberg."""

    BSI = "bsi"
    BASELINE = "baseline"
    AMBERG = "amberg"


# ------------------------------------------------------------------------------------------------ statuses


class LoopStatus(StrEnum):
    """How the re-anchoring loop (:func:`singval.solve`) ended (``Result.status``)."""

    #: The objective decreased by less than ``tol`` (relative), or no anchor moved by more than ``step_tol``.
    CONVERGED = "converged"
    #: ``max_iters`` solves were made.
    MAX_ITERS = "max_iters"
    #: The callback returned True.
    STOPPED = "stopped"
    #: A later solve failed; the last good iterate is kept.
    STALLED = "stalled"


class SolveStatus(StrEnum):
    """Statuses of one convex solve, spelled as CVXPY spells them (``cvxpy.settings``)."""

    OPTIMAL = "optimal"
    OPTIMAL_INACCURATE = "optimal_inaccurate"
    INFEASIBLE = "infeasible"
    INFEASIBLE_INACCURATE = "infeasible_inaccurate"
    UNBOUNDED = "unbounded"
    UNBOUNDED_INACCURATE = "unbounded_inaccurate"
    INFEASIBLE_OR_UNBOUNDED = "infeasible_or_unbounded"
    SOLVER_ERROR = "solver_error"
    USER_LIMIT = "user_limit"


class RunStatus(StrEnum):
    """What an application run ended with (``MapResult.status``, ``result.json``, the CLI's exit code)."""

    #: Every bound holds by numpy SVD of the final map (exit code 0).
    CERTIFIED = "certified"
    #: The solve finished but a certified bound is broken (exit code 3).
    BOUND_VIOLATED = "bound_violated"
    #: The problem has no feasible point (exit code 1).
    INFEASIBLE = "infeasible"
    #: A solver failed (exit code 1).
    SOLVER_ERROR = "solver_error"
    #: Bad input: nothing was run or written (exit code 2).
    INVALID = "invalid"
