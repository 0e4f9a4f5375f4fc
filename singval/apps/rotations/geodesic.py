"""Discrete geodesics between rotations (paper eq. 21): SLERP without log or exp."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from singval.apps.rotations._base import (
    Array,
    _as_rotations,
    _chain_problem,
    _main,
    _maybe_rotation,
    _sigma_error,
    _solve,
    _solver_and_options,
    discrete_energy,
)
from singval.display import facts_html, facts_repr
from singval.errors import ShapeError, SingvalError
from singval.iterate import Result
from singval.options.rotations import GEODESIC
from singval.rotations import project_to_rotations


@dataclass
class GeodesicSolution:
    """Discrete geodesic(s) and how they were computed.

    Attributes
    ----------
    path : ndarray, shape (n+1, 3, 3) or (B, n+1, 3, 3)
        ``R_0 = Ga, …, R_n = Gb``; the inner matrices projected to SO(3).
    energy : ndarray, shape () or (B,)
        Discrete energy ``f = n Σ ||R_{i+1} − R_i||²`` (eq. 20) of each returned path.
    orthogonality_error : float
        ``max |σ − 1|`` over the solver's inner matrices before projection (how close to
        rotations the solution of (21) is; limited by the solver tolerance).
    results : list of Result
        One :class:`singval.Result` per convex-iteration run (one for a batched solve,
        ``B`` for a loop).
    time : float
        Seconds for the whole call.
    """

    path: Array
    energy: Array
    orthogonality_error: float
    results: list[Result] = field(default_factory=list)
    time: float = 0.0

    @property
    def iterations(self) -> int:
        """Main-phase re-anchoring solves, summed over :attr:`results`."""
        return _main(self.results)

    @property
    def max_iterations(self) -> int:
        """Most main-phase solves of any one run."""
        return max((r.n_iterations for r in self.results), default=0)

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter."""
        p = np.asarray(self.path)
        return {"paths": 1 if p.ndim == 3 else p.shape[0], "segments": p.shape[-3] - 1,
                "energy": float(np.max(self.energy)), "orthogonality_error": self.orthogonality_error,
                "iterations": self.iterations, "time": f"{self.time:.3g} s"}

    def __repr__(self) -> str:
        return facts_repr("GeodesicSolution", self.facts())

    def _repr_html_(self) -> str:
        return facts_html("singval GeodesicSolution", self.facts())


@overload
def geodesic(Ga: ArrayLike | Rotation, Gb: ArrayLike | Rotation, n_segments: int = ..., *, solver: str | None = ...,
             batch: Literal["auto", "joint", "loop"] = ..., return_result: Literal[False] = ...,
             **loop_options: Any) -> Array | Rotation: ...
@overload
def geodesic(Ga: ArrayLike | Rotation, Gb: ArrayLike | Rotation, n_segments: int = ..., *, solver: str | None = ...,
             batch: Literal["auto", "joint", "loop"] = ..., return_result: Literal[True],
             **loop_options: Any) -> GeodesicSolution: ...
@overload
def geodesic(Ga: ArrayLike | Rotation, Gb: ArrayLike | Rotation, n_segments: int = ..., *, solver: str | None = ...,
             batch: Literal["auto", "joint", "loop"] = ..., return_result: bool,
             **loop_options: Any) -> Array | Rotation | GeodesicSolution: ...


def geodesic(
    Ga: ArrayLike | Rotation,
    Gb: ArrayLike | Rotation,
    n_segments: int = GEODESIC.n_segments,
    *,
    solver: str | None = None,
    batch: Literal["auto", "joint", "loop"] = GEODESIC.batch,
    return_result: bool = False,
    **loop_options: Any,
) -> Array | Rotation | GeodesicSolution:
    """Discrete geodesic(s) on SO(3) between rotations (paper eq. 21).

    Minimises ``n Σ_i ||R_{i+1} − R_i||_F²`` over the inner matrices with ``σmin(R_i) ≥ 1``,
    started from the polar rotations of the chords ``(1 − s_i) Ga + s_i Gb`` whose weights ``s_i`` space
    them evenly (:func:`even_chords`: scalar trigonometry on the trace, no matrix log or exp; 2 solves for
    8 segments where the plain linear interpolant ``s_i = t_i`` took 6) and re-anchored by
    :func:`singval.solve`. The result reproduces SLERP at
    ``t_i = i / n``. The inner matrices are returned projected to SO(3) (they are rotations
    up to the solver's tolerance; see :attr:`GeodesicSolution.orthogonality_error`).

    Parameters
    ----------
    Ga, Gb : array_like, shape (3, 3) or (B, 3, 3), or Rotation
        End rotations; a single one broadcasts against a stack.
    n_segments : int
        Number of segments ``n >= 1`` (``n − 1`` unknown matrices per path).
    solver : str, optional
        Backend for :func:`singval.solve`; Clarabel by default.
    batch : {"auto", "joint", "loop"}
        For ``B > 1``: ``"joint"`` solves all paths in one convex problem per iteration,
        ``"loop"`` one problem per path. ``"auto"`` = ``"joint"``: 2–4× faster for 4–16
        paths (``benchmarks/bench_rotations.py``), since each re-anchoring solve costs mostly
        fixed CVXPY overhead; the joint problem runs as many solves as its slowest path.
    return_result : bool
        Return a :class:`GeodesicSolution` (iterations, times, energy) instead of the path.
    **loop_options
        Passed to :func:`singval.solve` (``max_iters``, ``tol``, ``step_tol``, ``tolerance``,
        ``anchor_mode``, ...). Defaults for Clarabel (and other interior-point solvers): stop when
        no matrix moves by more than ``step_tol = 1e-6`` (Frobenius), ``tol = 1e-13``,
        ``max_iters = 100``; for SCS singval's own ``tol``. Always ``anchor_mode="constant"``:
        a DPP compile of even 7 Parameter anchors costs more than all the constant-anchor
        compiles of a run (measured in ``benchmarks/bench_rotations.py``).

    Returns
    -------
    ndarray, shape (n+1, 3, 3) or (B, n+1, 3, 3); Rotation of shape (n+1,) or (B, n+1) when an
    input was a Rotation (a 2-D Rotation needs scipy >= 1.17); or GeodesicSolution when
    ``return_result``.

    Raises
    ------
    ShapeError
        Bad shapes or ``n_segments < 1``.
    ParameterValueError
        An end point is not a rotation (the message names its index).
    """
    t0 = time.perf_counter()
    A, ra = _as_rotations(Ga, "Ga")
    B_, rb = _as_rotations(Gb, "Gb")
    if isinstance(n_segments, bool) or not isinstance(n_segments, (int, np.integer)) or n_segments < 1:
        raise ShapeError(f"n_segments must be an integer >= 1; got {n_segments!r}.")
    if A.ndim > 3 or B_.ndim > 3:
        raise ShapeError(f"Ga and Gb must be (3, 3) or (B, 3, 3); got {A.shape} and {B_.shape}.")
    single = A.ndim == 2 and B_.ndim == 2
    try:
        A3, B3 = np.broadcast_arrays(A if A.ndim == 3 else A[None], B_ if B_.ndim == 3 else B_[None])
    except ValueError:
        raise ShapeError(f"Ga and Gb stacks must have the same length (or one be a single rotation); "
                         f"got {A.shape} and {B_.shape}.") from None
    if batch not in ("auto", "joint", "loop"):
        raise SingvalError(f"batch must be 'auto', 'joint' or 'loop'; got {batch!r}.")
    name, opts = _solver_and_options(solver, loop_options)
    n = int(n_segments)
    nb = A3.shape[0]
    if nb == 0:
        raise ShapeError("Ga and Gb are empty stacks; give at least one pair of rotations.")
    paths = even_chords(A3, B3, np.arange(n + 1) / n)  # (B, n+1, 3, 3), polar rotations evenly spaced
    results: list[Result] = []
    raw = paths[:, 1:-1].copy()
    if n > 1:
        groups = [np.arange(nb)] if batch in ("auto", "joint") else [np.array([b]) for b in range(nb)]
        for grp in groups:
            nodes = []
            for g, b in enumerate(grp):
                base = g * (n - 1)
                nodes.append([A3[b]] + [base + i for i in range(n - 1)] + [B3[b]])
            init = project_to_rotations(paths[grp, 1:-1].reshape(-1, 3, 3))
            prob, X = _chain_problem(nodes, len(grp) * (n - 1), np.full(len(grp), np.sqrt(n)), init)
            results.append(_solve(prob, name, opts, f"geodesic {grp.tolist() if len(grp) > 1 else int(grp[0])}"))
            raw[grp] = np.asarray(X.value).reshape(len(grp), n - 1, 3, 3)
        paths[:, 1:-1] = project_to_rotations(raw)
    paths[:, 0], paths[:, -1] = A3, B3
    out = paths[0] if single else paths
    sol = GeodesicSolution(path=out, energy=discrete_energy(out), orthogonality_error=_sigma_error(raw),
                           results=results, time=time.perf_counter() - t0)
    if return_result:
        return sol
    return _maybe_rotation(out, ra or rb)


def even_chords(A: Array, B: Array, t: Array) -> Array:
    """Chords ``(1 − s) A + s B`` whose polar rotations sit at ``t`` of the way along the geodesic from A to B.

    The polar rotation of ``(1 − s) A + s B`` is ``A`` turned by ``atan2(s sin θ, 1 − s + s cos θ)`` about the axis
    of ``AᵀB`` (angle θ, from its trace); ``s = sin tθ / (sin tθ + sin (1 − t)θ)`` makes that ``tθ``. Scalar
    trigonometry only: no matrix log or exp. At θ = 0, ``s = t``.

    Parameters
    ----------
    A, B : ndarray, shape (P, 3, 3)
        End rotations of P paths.
    t : ndarray, shape (m,)
        Fractions of the way, in [0, 1].

    Returns
    -------
    ndarray, shape (P, m, 3, 3)
    """
    cos = np.clip((np.einsum("pij,pij->p", A, B) - 1.0) / 2.0, -1.0, 1.0)
    theta = np.arccos(cos)[:, None]  # (P, 1)
    t = np.asarray(t, dtype=float)[None, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        a, b = np.sin(t * theta), np.sin((1.0 - t) * theta)
        s = np.where(theta > 1e-6, a / (a + b), t)
    s = s[..., None, None]
    return (1.0 - s) * A[:, None] + s * B[:, None]


# Karcher mean
