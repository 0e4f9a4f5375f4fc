"""Weighted Karcher means of rotations (paper eq. 22) from chains of discrete geodesics."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from singval.apps.rotations._base import (
    ROTATION_ATOL,
    Array,
    _as_rotations,
    _chain_problem,
    _maybe_rotation,
    _solve,
    _solver_and_options,
    discrete_energy,
)
from singval.apps.rotations.geodesic import GeodesicSolution, geodesic
from singval.apps.rotations.karcher_exact import refine_mean
from singval.display import facts_html, facts_repr
from singval.errors import ParameterValueError, ShapeError, SingvalError
from singval.options.rotations import KARCHER
from singval.rotations import geodesic_angle, project_to_rotations


@dataclass
class KarcherSolution:
    """A weighted Karcher mean (exact mode, or the paper's eq. 22 at ``n_links``) and its geodesics.

    Attributes
    ----------
    mean : ndarray, shape (3, 3)
    geodesics : ndarray, shape (k, n_links+1, 3, 3)
        Chain ``j`` runs from ``rotations[j]`` to :attr:`mean`; rows of zero-weight
        inputs (left out of the problem) are NaN.
    weights : ndarray, shape (k,)
        Normalised to sum 1.
    energy : float
        ``Σ_j w_j f(Υ^j)`` (eq. 22a) of the returned chains.
    radius : float
        Radius (radians) of the smallest ball found around one of the candidate centres
        that holds every positive-weight input (see :func:`enclosing_radius`).
    unique : bool
        ``radius < π/2``: the inputs lie in a ball of diameter below π, so the Karcher mean
        is unique [Rentmeesters and Absil 2011].
    results : dict
        ``"centroid"`` (the n = 1 solve), ``"geodesics"`` (the per-chain initialisation,
        a :class:`GeodesicSolution`) and ``"main"`` (the solve of (22)); absent stages
        were skipped.
    time : float
        Seconds for the whole call.
    n_links : int
        Links of :attr:`geodesics` (the finest level in exact mode).
    levels : list of int
        Exact mode (``n_links=None``): the link counts solved, ``1 … n_links``; empty otherwise.
    level_means : ndarray, shape (len(levels), 3, 3), or None
        Exact mode: each level's discrete mean (:attr:`mean` is their extrapolation in ``1/n²``).
    change_deg : float or None
        Exact mode: how far the extrapolated mean moved with the last level (degrees, ``< tol_deg``
        unless a RuntimeWarning said otherwise).
    """

    mean: Array
    geodesics: Array
    weights: Array
    energy: float
    radius: float
    unique: bool
    results: dict[str, Any] = field(default_factory=dict)
    time: float = 0.0
    n_links: int = 0
    levels: list[int] = field(default_factory=list)
    level_means: Array | None = None
    change_deg: float | None = None

    @property
    def iterations(self) -> int:
        """Main-phase solves of the final problem (22)."""
        main = self.results.get("main")
        return 0 if main is None else main.n_iterations

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter."""
        g = np.asarray(self.geodesics)
        angle = float(np.degrees(np.arccos(np.clip((np.trace(self.mean) - 1.0) / 2.0, -1.0, 1.0))))
        return {"inputs": len(self.weights), "links": g.shape[1] - 1 if g.ndim == 4 else None,
                "mean_angle_deg": angle, "energy": self.energy, "radius_deg": float(np.degrees(self.radius)),
                "unique": self.unique, "iterations": self.iterations, "time": f"{self.time:.3g} s",
                **({"levels": len(self.levels), "change_deg": self.change_deg} if self.levels else {})}

    def __repr__(self) -> str:
        return facts_repr("KarcherSolution", self.facts())

    def _repr_html_(self) -> str:
        return facts_html("singval KarcherSolution", self.facts())

    @property
    def total_iterations(self) -> int:
        """Convex solves over all stages (initialisation included)."""
        out = 0
        for val in self.results.values():
            out += val.iterations if isinstance(val, GeodesicSolution) else val.n_iterations
        return out


def enclosing_radius(rotations: ArrayLike, candidates: ArrayLike | None = None) -> tuple[float, Array]:
    """Smallest ``max_j dist(c, R_j)`` over candidate centres ``c``: a ball around ``c`` holding all inputs.

    The candidates are the inputs themselves, their chordal mean (the polar rotation of
    their centroid) and any given ``candidates``. A radius below ``π/2`` proves the inputs lie
    in a ball of diameter below π (so their Karcher mean is unique); a radius ``>= π/2`` only
    means no such ball was found around these candidates.

    Parameters
    ----------
    rotations : array_like, shape (k, 3, 3)
    candidates : array_like, shape (c, 3, 3), optional

    Returns
    -------
    radius : float
        Radians.
    centre : ndarray, shape (3, 3)
    """
    R = np.asarray(rotations, dtype=float).reshape(-1, 3, 3)
    cands = [R, project_to_rotations(R.mean(axis=0))[None]]
    if candidates is not None:
        cands.append(np.asarray(candidates, dtype=float).reshape(-1, 3, 3))
    C = np.concatenate(cands)
    radii = geodesic_angle(C[:, None], R[None]).max(axis=1)
    best = int(np.argmin(radii))
    return float(radii[best]), C[best]


def _check_weights(weights: ArrayLike | None, k: int) -> Array:
    if weights is None:
        return np.full(k, 1.0 / k)
    w = np.asarray(weights, dtype=float)
    if w.shape != (k,):
        raise ShapeError(f"weights must have shape ({k},), one per rotation; got {w.shape}.")
    if not np.all(np.isfinite(w)):
        raise ParameterValueError(f"weights[{int(np.flatnonzero(~np.isfinite(w))[0])}] is NaN or inf.")
    if np.any(w < 0):
        raise ParameterValueError(f"weights[{int(np.flatnonzero(w < 0)[0])}] = {w[w < 0][0]:g} is negative; "
                                  "Karcher weights must be >= 0.")
    if w.sum() <= 0:
        raise ParameterValueError("weights sum to 0; give at least one positive weight.")
    return w / w.sum()


def _uniqueness_warning(radius: float, stacklevel: int) -> None:
    warnings.warn(
        f"karcher_mean: no ball of diameter < π holding all positive-weight rotations was found (best radius "
        f"{np.degrees(radius):.1f}° >= 90° around the inputs, their chordal mean and the result): the Karcher "
        "mean may not be unique and the result depends on the initialisation.",
        RuntimeWarning, stacklevel=stacklevel,
    )


def _checked_inputs(rotations: Any, n_links: Any, tol_deg: Any, atol: float) -> tuple[Any, bool]:
    """The inputs as a (k, 3, 3) stack (and whether they came as a Rotation), ``n_links`` and ``tol_deg`` checked."""
    R, as_rot = _as_rotations(rotations, "rotations", atol=atol)
    if R.ndim == 2:
        R = R[None]
    if R.ndim != 3:
        raise ShapeError(f"rotations must be a stack (k, 3, 3); got shape {R.shape}.")
    if R.shape[0] < 1:
        raise ShapeError("rotations is empty; give at least one rotation.")
    if n_links is not None and (isinstance(n_links, bool) or not isinstance(n_links, (int, np.integer))
                                or n_links < 1):
        raise ShapeError(f"n_links must be an integer >= 1, or None for the exact mean; got {n_links!r}.")
    if not (isinstance(tol_deg, (int, float)) and np.isfinite(tol_deg) and tol_deg > 0):
        raise ParameterValueError(f"tol_deg must be a positive number of degrees; got {tol_deg!r}.")
    return R, as_rot


def _start(init: Any, Ra: Any, wa: Any, active: Any, k: int, n: int, atol: float, name: Any, opts: Any,
           results: dict[str, Any]) -> tuple[Any, Any]:
    """The starting mean and chains (``None`` unless given) of the positive-weight inputs ``Ra``: the paper's
    centroid step (its solve kept in ``results``), a given rotation, or given chains."""
    if isinstance(init, str):
        if init != "paper":
            raise SingvalError(f"init must be 'paper' or an array; got {init!r}.")
        # Step 1: (22) with n = 1 from the Euclidean centroid.
        centroid = (wa[:, None, None] * Ra).sum(axis=0)
        nodes = [[Ra[j], 0] for j in range(len(Ra))]
        prob, X = _chain_problem(nodes, 1, np.sqrt(wa), centroid[None])
        results["centroid"] = _solve(prob, name, opts, "karcher_mean centroid step")
        return project_to_rotations(np.asarray(X.value)[0]), None
    I0 = np.asarray(init, dtype=float)
    if I0.shape == (3, 3):
        mean0, _ = _as_rotations(I0, "init", atol=max(atol, 1e-4))
        return mean0, None
    if I0.shape == (k, n + 1, 3, 3):
        start = I0[active]
        if not np.all(np.isfinite(start)):
            raise ParameterValueError("init chains of positive-weight inputs contain NaN or inf.")
        start = project_to_rotations(start)
        start[:, 0] = Ra
        mean0 = project_to_rotations(start[:, -1].mean(axis=0))
        start[:, -1] = mean0
        return mean0, start
    raise ShapeError(f"init must be 'paper', a rotation (3, 3) or chains ({k}, {n + 1}, 3, 3); "
                     f"got shape {I0.shape}.")


@overload
def karcher_mean(rotations: ArrayLike | Rotation, weights: ArrayLike | None = ..., *, n_links: int | None = ...,
                 solver: str | None = ..., init: Literal["paper"] | ArrayLike = ...,
                 return_result: Literal[False] = ..., atol: float = ..., tol_deg: float = ...,
                 **loop_options: Any) -> Array | Rotation: ...
@overload
def karcher_mean(rotations: ArrayLike | Rotation, weights: ArrayLike | None = ..., *, n_links: int | None = ...,
                 solver: str | None = ..., init: Literal["paper"] | ArrayLike = ..., return_result: Literal[True],
                 atol: float = ..., tol_deg: float = ..., **loop_options: Any) -> KarcherSolution: ...
@overload
def karcher_mean(rotations: ArrayLike | Rotation, weights: ArrayLike | None = ..., *, n_links: int | None = ...,
                 solver: str | None = ..., init: Literal["paper"] | ArrayLike = ..., return_result: bool,
                 atol: float = ..., tol_deg: float = ...,
                 **loop_options: Any) -> Array | Rotation | KarcherSolution: ...


def karcher_mean(
    rotations: ArrayLike | Rotation,
    weights: ArrayLike | None = None,
    *,
    n_links: int | None = KARCHER.n_links,
    solver: str | None = None,
    init: Literal["paper"] | ArrayLike = "paper",
    return_result: bool = False,
    atol: float = ROTATION_ATOL,
    tol_deg: float = KARCHER.tol_deg,
    **loop_options: Any,
) -> Array | Rotation | KarcherSolution:
    """Weighted Karcher mean of rotations without log/exp maps (paper eq. 22, refined to a tolerance).

    By default (``n_links=None``) the discrete means at 1, 2, 3, … links are extrapolated in ``1/n²``
    (:mod:`singval.apps.rotations.karcher_exact`) until the result moves by less than ``tol_deg``: the
    Riemannian Karcher mean to about that accuracy (solver accuracy permitting). ``n_links=5`` is the
    paper's method as published (0.2° off the Riemannian mean on a 90° spread).

    ``k`` discrete geodesics ``Υ^j = [R^j, R^j_1, …, R^j_{n−1}, R]`` share their free end ``R``;
    ``Σ_j w_j f(Υ^j)`` with ``f = n Σ ||R_{i+1} − R_i||²`` is minimised under
    ``σmin(R^j_i) ≥ 1`` and ``σmin(R) ≥ 1`` (``k (n − 1) + 1`` anchored matrices). Initialisation
    as in the paper: first (22) with ``n = 1`` from the Euclidean centroid (this is the chordal
    mean, ``scipy``'s ``Rotation.mean``), then each chain ``R^j → R`` by :func:`geodesic`.
    The discrete mean minimises ``Σ_j w_j sin²(d_j / 2n)`` (``d_j`` the geodesic distances),
    which tends to the Riemannian Karcher mean as ``O(1/n²)``.

    Warns (``RuntimeWarning``) when no ball of diameter below π holding all positive-weight
    inputs is found (:func:`enclosing_radius`): the mean may then not be unique.

    Parameters
    ----------
    rotations : array_like, shape (k, 3, 3), or Rotation of length k
    weights : array_like, shape (k,), optional
        Non-negative, normalised to sum 1; uniform by default. Zero-weight inputs are left
        out of the problem.
    n_links : int or None
        Segments ``n >= 1`` per geodesic; ``None``: refine and extrapolate to ``tol_deg`` (exact mode).
    solver : str, optional
        Clarabel by default.
    init : "paper" or array_like, shape (3, 3) or (k, n_links+1, 3, 3)
        ``"paper"``: the two-step start above. A rotation: start the chains from it (skips the
        centroid step). Chains (e.g. a neighbouring solution's :attr:`KarcherSolution.geodesics`):
        used as they are (their rows of zero-weight inputs may be NaN); in exact mode only the mean
        of their free ends is used (as a rotation start).
    return_result : bool
        Return a :class:`KarcherSolution` instead of the mean.
    atol : float
        Tolerance of the rotation test on the inputs.
    tol_deg : float
        Exact mode: stop when the extrapolated mean moves by less than this many degrees.
    **loop_options
        Passed to :func:`singval.solve` (see :func:`geodesic` for the defaults).

    Returns
    -------
    ndarray, shape (3, 3); a Rotation when ``rotations`` was one; or KarcherSolution.

    Raises
    ------
    ShapeError
        ``rotations`` not ``(k, 3, 3)``, weights of the wrong length, ``n_links < 1``, bad ``init`` shape.
    ParameterValueError
        An input is not a rotation (det ≠ 1 or not orthogonal within ``atol``; the message names
        its index), or bad weights (negative, NaN, all zero).
    """
    t0 = time.perf_counter()
    R, as_rot = _checked_inputs(rotations, n_links, tol_deg, atol)
    k = R.shape[0]
    w = _check_weights(weights, k)
    if n_links is None:
        return _exact(R, w, k, init, solver, loop_options, float(tol_deg), atol, t0, as_rot, return_result)
    n = int(n_links)
    name, opts = _solver_and_options(solver, loop_options)
    active = np.flatnonzero(w > 0)
    Ra, wa = R[active], w[active]
    ka = active.size
    radius, _ = enclosing_radius(Ra)
    results: dict[str, Any] = {}

    chains = np.full((k, n + 1, 3, 3), np.nan)
    if ka == 1:  # the mean is that rotation; its chain is constant
        mean = Ra[0].copy()
        chains[active[0]] = mean
        return _karcher_out(R, w, chains, mean, radius, results, t0, n, as_rot, return_result)

    # ---- starting chains (ka, n+1, 3, 3)
    mean0, start = _start(init, Ra, wa, active, k, n, atol, name, opts, results)
    if n == 1:
        if "centroid" not in results:  # init given: still solve the n = 1 problem from it
            nodes = [[Ra[j], 0] for j in range(ka)]
            prob, X = _chain_problem(nodes, 1, np.sqrt(wa), mean0[None])
            results["main"] = _solve(prob, name, opts, "karcher_mean")
            mean = project_to_rotations(np.asarray(X.value)[0])
        else:
            results["main"] = results.pop("centroid")
            mean = mean0
        chains[active, 0] = Ra
        chains[active, 1] = mean
        return _karcher_out(R, w, chains, mean, radius, results, t0, n, as_rot, return_result)

    if start is None:
        # Step 2: each chain R^j -> mean0 by (21).
        gsol = geodesic(Ra, mean0[None], n, solver=name, return_result=True, **loop_options)
        results["geodesics"] = gsol
        start = gsol.path

    # ---- the full problem (22): X[0] = R, X[1 + j (n-1) + (i-1)] = R^j_i
    nvar = 1 + ka * (n - 1)
    nodes = [[Ra[j]] + [1 + j * (n - 1) + i for i in range(n - 1)] + [0] for j in range(ka)]
    init_X = np.concatenate([start[:1, -1], start[:, 1:-1].reshape(-1, 3, 3)])
    prob, X = _chain_problem(nodes, nvar, np.sqrt(n * wa), init_X)
    results["main"] = _solve(prob, name, opts, "karcher_mean")
    Xv = np.asarray(X.value)
    mean = project_to_rotations(Xv[0])
    chains[active, 0] = Ra
    chains[active, 1:-1] = project_to_rotations(Xv[1:]).reshape(ka, n - 1, 3, 3)
    chains[active, -1] = mean
    return _karcher_out(R, w, chains, mean, radius, results, t0, n, as_rot, return_result)


def _exact(R, w, k, init, solver, loop_options, tol_deg, atol, t0, as_rot, return_result):
    """Exact mode of :func:`karcher_mean`: levels 1, 2, … extrapolated in 1/n² (karcher_exact)."""
    name, opts = _solver_and_options(solver, loop_options)
    active = np.flatnonzero(w > 0)
    Ra, wa = R[active], w[active]
    radius, _ = enclosing_radius(Ra)
    if active.size == 1:
        chains = np.full((k, 2, 3, 3), np.nan)
        chains[active[0]] = Ra[0]
        return _karcher_out(R, w, chains, Ra[0].copy(), radius, {}, t0, 1, as_rot, return_result)
    if isinstance(init, str):
        if init != "paper":
            raise SingvalError(f"init must be 'paper' or an array; got {init!r}.")
        mean0 = (wa[:, None, None] * Ra).sum(axis=0)  # the Euclidean centroid, as in the paper
    else:
        I0 = np.asarray(init, dtype=float)
        if I0.shape == (3, 3):
            mean0, _ = _as_rotations(I0, "init", atol=max(atol, 1e-4))
        elif I0.ndim == 4 and I0.shape[0] == k and I0.shape[2:] == (3, 3):
            ends = I0[active, -1]
            if not np.all(np.isfinite(ends)):
                raise ParameterValueError("init chains of positive-weight inputs contain NaN or inf.")
            mean0 = project_to_rotations(ends.mean(axis=0))
        else:
            raise ShapeError(f"init must be 'paper', a rotation (3, 3) or chains ({k}, n+1, 3, 3); got shape "
                             f"{I0.shape}.")
    ex = refine_mean(Ra, wa, mean0, name, opts, tol_deg)
    n = ex.levels[-1]
    chains = np.full((k, n + 1, 3, 3), np.nan)
    chains[active] = ex.chains
    sol = _karcher_out(R, w, chains, ex.mean, radius, ex.results, t0, n, as_rot, True, stacklevel=5)
    sol.levels, sol.level_means, sol.change_deg = ex.levels, ex.level_means, ex.change_deg
    return sol if return_result else _maybe_rotation(sol.mean, as_rot)


def _karcher_out(R, w, chains, mean, radius, results, t0, n, as_rot, return_result, stacklevel=4):
    active = np.flatnonzero(w > 0)
    if radius >= np.pi / 2:
        radius = min(radius, enclosing_radius(R[active], mean[None])[0])
    unique = radius < np.pi / 2
    if not unique:
        _uniqueness_warning(radius, stacklevel=stacklevel)  # -> karcher_mean's caller
    energy = float((w[active] * discrete_energy(chains[active])).sum())
    sol = KarcherSolution(mean=mean, geodesics=chains, weights=w, energy=energy, radius=radius, unique=unique,
                          results=results, time=time.perf_counter() - t0, n_links=n)
    if return_result:
        return sol
    return _maybe_rotation(mean, as_rot)


# exploration grid (Figure 11)
