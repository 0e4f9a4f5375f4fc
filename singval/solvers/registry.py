"""Registry of the backends singval can drive, and which of them work on this machine."""

from __future__ import annotations

from functools import cache
from typing import TYPE_CHECKING

from singval.errors import SolverError
from singval.solvers.base import Backend
from singval.solvers.cvxpy_backend import CvxpyBackend, sdp_capable_cvxpy_solvers

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["register_backend", "get_backend", "usable_solvers", "unusable_solvers", "solver_version",
           "default_solver", "default_solver_for"]

_BACKENDS: dict[str, Backend] = {}

#: Up to this many singular-value matrices Clarabel is the default; above it SINGVAL_ADMM when the
#: problem has its structure, else SCS. Measured on the bcd bar (benchmarks/bench_core.py): at 2,016
#: tets (4,032 matrices) Clarabel 3.0 s per iteration, SCS 9.5 s, SINGVAL_ADMM 1.5 s.
DEFAULT_CLARABEL_MAX_CONES = 20_000

#: From this many singular-value matrices SINGVAL_ADMM is the default when the problem has its
#: structure. Measured crossover on the bcd(2) bar bend (benchmarks/results/bench_core.md, 2,016 tets =
#: 4,032 matrices): SINGVAL_ADMM 0.44 s per re-anchoring iteration, Clarabel 4.56 s, SCS 13.6 s; on the
#: Figure 2 bar (2,784 tets) SINGVAL_ADMM certified the whole run in 16.8 s where Clarabel takes 3–4 s
#: per iteration. Below it (a few hundred tets) Clarabel's handful of interior-point steps is as fast
#: and more accurate.
DEFAULT_ADMM_MIN_CONES = 2_000


def register_backend(backend: Backend) -> None:
    """Make ``backend`` available under ``backend.name`` (replacing one of that name)."""
    _BACKENDS[backend.name.upper()] = backend
    _probe.cache_clear()


def _known() -> dict[str, Backend]:
    for name in sdp_capable_cvxpy_solvers():
        _BACKENDS.setdefault(name, CvxpyBackend(name))
    if "SINGVAL_ADMM" not in _BACKENDS:
        from singval.solvers.admm import AdmmBackend

        _BACKENDS["SINGVAL_ADMM"] = AdmmBackend()
    return _BACKENDS


@cache
def _probe(name: str) -> str | None:
    return _known()[name].probe()


def usable_solvers() -> list[str]:
    """Names of the backends whose tiny test solve succeeds here (cached per process)."""
    return [name for name in sorted(_known()) if _probe(name) is None]


def unusable_solvers() -> dict[str, str]:
    """Installed backends that fail their test solve, with the reason."""
    out = {}
    for name in sorted(_known()):
        reason = _probe(name)
        if reason is not None:
            out[name] = reason
    return out


def get_backend(name: str) -> Backend:
    """The usable backend called ``name`` (case-insensitive).

    Raises
    ------
    SolverError
        Unknown, not installed or unusable here; the message lists the usable ones.
    """
    key = str(name).upper()
    known = _known()
    usable = ", ".join(usable_solvers()) or "none"
    if key not in known:
        raise SolverError(f"Unknown or uninstalled solver {name!r}; usable here: {usable}.", solver=key)
    reason = _probe(key)
    if reason is not None:
        raise SolverError(f"Solver {key} is installed but not usable here ({reason}); usable here: {usable}.",
                          solver=key)
    return known[key]


def solver_version(name: str) -> str:
    """Version of the solver behind backend ``name``."""
    return get_backend(name).version()


def default_solver(n_cones: int, admm_ok: bool = False) -> str:
    """The default backend for a problem with ``n_cones`` singular-value matrices.

    SINGVAL_ADMM from :data:`DEFAULT_ADMM_MIN_CONES` matrices when ``admm_ok`` (the problem has its
    structure); otherwise Clarabel (interior point, accurate) up to :data:`DEFAULT_CLARABEL_MAX_CONES`
    and SCS above it; whichever is usable.
    """
    usable = usable_solvers()
    if admm_ok and n_cones >= DEFAULT_ADMM_MIN_CONES:
        order = ["SINGVAL_ADMM", "CLARABEL", "SCS"]
    elif n_cones <= DEFAULT_CLARABEL_MAX_CONES:
        order = ["CLARABEL", "SCS"]
    else:
        order = ["SCS", "CLARABEL"]
    for name in order + usable:
        if name in usable:
            return name
    raise SolverError("No usable SDP solver is installed; install scs or clarabel (pip install scs clarabel).")


def default_solver_for(problem: cp.Problem, n_cones: int) -> str:
    """:func:`default_solver` for ``problem``: SINGVAL_ADMM counts when its backend ``supports`` the problem."""
    admm = _known().get("SINGVAL_ADMM")
    return default_solver(n_cones, admm_ok=admm is not None and admm.supports(problem))
