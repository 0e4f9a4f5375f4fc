"""The Figure 11 exploration grid: bilinearly weighted Karcher means vs Alexa's log-exp average."""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation, Slerp

from singval.apps.rotations._base import Array, _as_rotations
from singval.apps.rotations.karcher import KarcherSolution, _uniqueness_warning, enclosing_radius, karcher_mean
from singval.display import facts_html, facts_repr
from singval.errors import ShapeError
from singval.options.rotations import EXPLORE
from singval.rotations import geodesic_angle


@dataclass
class BorderDeviation:
    """How far one border of a grid is from the exact geodesic between its two corners.

    Attributes
    ----------
    slerp_deg : float
        Max angle (degrees) between the border entries and SLERP between the corners at the
        entry's parameter (``u = c/(cols−1)`` along rows, ``v = r/(rows−1)`` along columns).
    curve_deg : float
        Max angle (degrees) from the border entries to the geodesic *curve* between the
        corners (closest point over the parameter): 0 means the border lies on the geodesic.
    """

    slerp_deg: float
    curve_deg: float


@dataclass
class ExploreResult:
    """The Figure 11 grid by both methods.

    Attributes
    ----------
    ours, alexa : ndarray, shape (rows, cols, 3, 3)
        Weighted Karcher means (eq. 22) and Alexa's ``exp(Σ w_i log R_i)``.
    weights : ndarray, shape (rows, cols, 4)
        Bilinear weights of the corners (:func:`bilinear_weights`).
    border_ours, border_alexa : dict of str -> BorderDeviation
        Keys ``"top"`` (corners 0→1), ``"bottom"`` (2→3), ``"left"`` (0→2), ``"right"`` (1→3).
    solutions : list of KarcherSolution
        One per grid cell (row-major) that needed a solve; corners are copied.
    time : float
        Seconds for the whole grid.
    """

    ours: Array
    alexa: Array
    weights: Array
    border_ours: dict[str, BorderDeviation]
    border_alexa: dict[str, BorderDeviation]
    solutions: list[KarcherSolution] = field(default_factory=list)
    time: float = 0.0

    def max_border(self, which: Literal["ours", "alexa"] = "ours", kind: Literal["slerp", "curve"] = "curve") -> float:
        """Worst border deviation (degrees) of one grid."""
        table = self.border_ours if which == "ours" else self.border_alexa
        return max(getattr(b, f"{kind}_deg") for b in table.values())

    @property
    def iterations(self) -> int:
        """Main-phase solves summed over all cells."""
        return sum(s.iterations for s in self.solutions)

    def facts(self) -> dict[str, Any]:
        """The headline facts shown by ``repr`` and in Jupyter."""
        rows, cols = np.asarray(self.ours).shape[:2]
        return {"grid": f"{rows} x {cols}", "border_curve_deg_ours": self.max_border("ours"),
                "border_curve_deg_alexa": self.max_border("alexa"), "solves": len(self.solutions),
                "iterations": self.iterations, "time": f"{self.time:.3g} s"}

    def __repr__(self) -> str:
        return facts_repr("ExploreResult", self.facts())

    def _repr_html_(self) -> str:
        return facts_html("singval ExploreResult", self.facts())


# input checking


def _check_grid(corners: Any, shape: tuple[int, int]) -> tuple[Array, bool, int, int]:
    C, as_rot = _as_rotations(corners, "corners")
    if C.shape != (4, 3, 3):
        raise ShapeError(f"corners must be 4 rotations (4, 3, 3) ordered top-left, top-right, bottom-left, "
                         f"bottom-right; got shape {C.shape}.")
    try:
        rows, cols = (int(s) for s in shape)
    except (TypeError, ValueError):
        raise ShapeError(f"shape must be (rows, cols); got {shape!r}.") from None
    if rows < 2 or cols < 2:
        raise ShapeError(f"shape must be at least (2, 2) so the grid has its four corners; got {shape!r}.")
    return C, as_rot, rows, cols


def bilinear_weights(shape: tuple[int, int]) -> Array:
    """Bilinear corner weights of a ``rows × cols`` grid.

    Corner order: 0 top-left ``(0, 0)``, 1 top-right ``(0, cols−1)``, 2 bottom-left
    ``(rows−1, 0)``, 3 bottom-right. With ``u = c/(cols−1)``, ``v = r/(rows−1)``:
    ``w = [(1−u)(1−v), u(1−v), (1−u)v, uv]``.

    Parameters
    ----------
    shape : (rows, cols), each >= 2

    Returns
    -------
    ndarray, shape (rows, cols, 4)
    """
    rows, cols = (int(s) for s in shape)
    if rows < 2 or cols < 2:
        raise ShapeError(f"shape must be at least (2, 2); got {shape!r}.")
    u = np.linspace(0.0, 1.0, cols)[None, :]
    v = np.linspace(0.0, 1.0, rows)[:, None]
    return np.stack([(1 - u) * (1 - v), u * (1 - v), (1 - u) * v, u * v], axis=-1)


def alexa_mean(rotations: ArrayLike | Rotation, weights: ArrayLike | None = None) -> Array:
    """Alexa's (2002) log-exp average ``exp(Σ_j w_j log R_j)``, via ``Rotation.as_rotvec``/``from_rotvec``.

    Parameters
    ----------
    rotations : array_like, shape (k, 3, 3), or Rotation
    weights : array_like, shape (..., k), optional
        Uniform by default; not normalised (Alexa's linear combination).

    Returns
    -------
    ndarray, shape (..., 3, 3)
    """
    R, _ = _as_rotations(rotations, "rotations")
    R = R.reshape(-1, 3, 3)
    w = np.full(R.shape[0], 1.0 / R.shape[0]) if weights is None else np.asarray(weights, dtype=float)
    if w.shape[-1] != R.shape[0]:
        raise ShapeError(f"weights must end with one entry per rotation ({R.shape[0]}); got shape {w.shape}.")
    logs = Rotation.from_matrix(R).as_rotvec()
    v = w @ logs
    return Rotation.from_rotvec(v.reshape(-1, 3)).as_matrix().reshape(*v.shape[:-1], 3, 3)


def alexa_grid(corners: ArrayLike | Rotation, shape: tuple[int, int]) -> Array:
    """The Figure 11 grid by Alexa's log-exp averaging.

    Parameters
    ----------
    corners : array_like, shape (4, 3, 3), or Rotation of length 4
        Top-left, top-right, bottom-left, bottom-right.
    shape : (rows, cols)

    Returns
    -------
    ndarray, shape (rows, cols, 3, 3)
    """
    C, _, rows, cols = _check_grid(corners, shape)
    return alexa_mean(C, bilinear_weights((rows, cols)))


_BORDERS = {"top": (0, 1), "bottom": (2, 3), "left": (0, 2), "right": (1, 3)}


def _border_entries(grid: Array, name: str) -> Array:
    return {"top": grid[0], "bottom": grid[-1], "left": grid[:, 0], "right": grid[:, -1]}[name]


def _distance_to_geodesic(Q: Array, Ra: Array, Rb: Array) -> Array:
    """Angle from each ``Q`` (m, 3, 3) to the closest point of the geodesic arc ``Ra → Rb`` (closed form).

    On the arc ``P(s) = Ra (I + sin s K + (1 − cos s) K²)``, ``s ∈ [0, φ]`` (``φ K`` the log of
    ``Raᵀ Rb``, ``K`` the unit-axis cross-product matrix), ``tr(Qᵀ P(s)) = α + β sin s − γ cos s`` with
    ``β = tr(M K)``, ``γ = tr(M K²)``, ``α = tr M + γ``, ``M = Qᵀ Ra``; the angle is smallest where the
    trace is largest: at ``s* = atan2(β, −γ)`` if it is on the arc, else at an end.
    """
    rv = Rotation.from_matrix(Ra.T @ Rb).as_rotvec()
    phi = float(np.linalg.norm(rv))
    if phi < 1e-15:
        return geodesic_angle(Ra[None], Q)
    a = rv / phi
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    M = np.swapaxes(Q, -1, -2) @ Ra
    beta = np.einsum("mij,ji->m", M, K)
    gamma = np.einsum("mij,ji->m", M, K @ K)
    s_star = np.mod(np.arctan2(beta, -gamma), 2 * np.pi)
    cands = np.stack([np.zeros_like(s_star), np.full_like(s_star, phi), np.clip(s_star, 0.0, phi)], axis=1)
    P = Ra + np.sin(cands)[..., None, None] * (Ra @ K) + (1 - np.cos(cands))[..., None, None] * (Ra @ K @ K)
    return geodesic_angle(P, Q[:, None]).min(axis=1)


def border_deviation(grid: ArrayLike, corners: ArrayLike | Rotation) -> dict[str, BorderDeviation]:
    """How far each border of a grid is from the exact geodesic between its corners.

    Parameters
    ----------
    grid : array_like, shape (rows, cols, 3, 3)
    corners : array_like, shape (4, 3, 3), or Rotation
        Top-left, top-right, bottom-left, bottom-right.

    Returns
    -------
    dict
        ``"top"``, ``"bottom"``, ``"left"``, ``"right"`` -> :class:`BorderDeviation` (degrees).
    """
    G = np.asarray(grid, dtype=float)
    if G.ndim != 4 or G.shape[-2:] != (3, 3):
        raise ShapeError(f"grid must be (rows, cols, 3, 3); got shape {G.shape}.")
    C = _check_grid(corners, G.shape[:2])[0]
    out = {}
    for name, (a, b) in _BORDERS.items():
        Q = _border_entries(G, name)
        t = np.linspace(0.0, 1.0, len(Q))
        ref = Slerp([0.0, 1.0], Rotation.from_matrix(C[[a, b]]))(t).as_matrix()
        out[name] = BorderDeviation(
            slerp_deg=float(np.degrees(geodesic_angle(Q, ref)).max()),
            curve_deg=float(np.degrees(_distance_to_geodesic(Q, C[a], C[b])).max()),
        )
    return out


def explore(
    corners: ArrayLike | Rotation,
    shape: tuple[int, int] = EXPLORE.shape,
    *,
    n_links: int | None = EXPLORE.n_links,
    solver: str | None = None,
    warm_start: bool = EXPLORE.warm_start,
    return_result: bool = False,
    tol_deg: float = EXPLORE.tol_deg,
    **loop_options: Any,
) -> Array | ExploreResult:
    """Figure 11: bilinearly weighted Karcher means of four corner rotations on a grid.

    Cell ``(r, c)`` is ``karcher_mean(corners, bilinear_weights(shape)[r, c])``. The
    corners are copied; on the border only two weights are non-zero, so those cells are
    two-rotation means, which lie exactly on the geodesic between the two corners (at a
    parameter that tends to ``u`` or ``v`` as ``n_links`` grows).

    Parameters
    ----------
    corners : array_like, shape (4, 3, 3), or Rotation of length 4
        Top-left, top-right, bottom-left, bottom-right.
    shape : (rows, cols)
        Each >= 2.
    n_links : int or None
        Segments per geodesic (4 by default; the paper used 5); ``None``: every cell is an exact Karcher
        mean (:func:`karcher_mean` with ``n_links=None``, to ``tol_deg``).
    solver : str, optional
        Clarabel by default.
    warm_start : bool
        Start each cell from the chains of the previous cell of its row (or the cell above
        for a row's first cell), instead of the paper's two-step initialisation: the same
        means (the problem is re-solved to convergence) in fewer solves. In exact mode the
        neighbour's mean starts the cell's first level.
    return_result : bool
        Return an :class:`ExploreResult` with both grids (ours and Alexa's), the corner weights
        and the border deviations, instead of our grid only.
    tol_deg : float
        Exact mode's tolerance (degrees) per cell.
    **loop_options
        Passed to :func:`singval.solve`.

    Returns
    -------
    ndarray, shape (rows, cols, 3, 3), or ExploreResult.
    """
    t0 = time.perf_counter()
    C, _, rows, cols = _check_grid(corners, shape)
    W = bilinear_weights((rows, cols))
    grid = np.empty((rows, cols, 3, 3))
    solutions: list[KarcherSolution] = []
    prev_row_first: KarcherSolution | None = None
    corner_of = {(0, 0): 0, (0, cols - 1): 1, (rows - 1, 0): 2, (rows - 1, cols - 1): 3}
    with warnings.catch_warnings():
        # uniqueness is checked once for the corners below, not per cell
        warnings.filterwarnings("ignore", message="karcher_mean: no ball", category=RuntimeWarning)
        for r in range(rows):
            prev: KarcherSolution | None = None
            for c in range(cols):
                if (r, c) in corner_of:
                    grid[r, c] = C[corner_of[(r, c)]]
                    prev = None
                    continue
                seed = prev if prev is not None else (prev_row_first if c <= 1 else None)
                init: Any = "paper"
                if warm_start and seed is not None:
                    init = seed.mean if n_links is None else _warm_chains(seed, W[r, c], C, n_links)
                sol = karcher_mean(C, W[r, c], n_links=n_links, solver=solver, init=init, return_result=True,
                                   tol_deg=tol_deg, **loop_options)
                solutions.append(sol)
                grid[r, c] = sol.mean
                prev = sol
                if c <= 1:
                    prev_row_first = sol
    radius, _ = enclosing_radius(C)
    if radius >= np.pi / 2:
        _uniqueness_warning(radius, stacklevel=3)  # -> explore's caller
    if not return_result:
        return grid
    alexa = alexa_mean(C, W)
    return ExploreResult(ours=grid, alexa=alexa, weights=W, border_ours=border_deviation(grid, C),
                         border_alexa=border_deviation(alexa, C), solutions=solutions,
                         time=time.perf_counter() - t0)


def _warm_chains(seed: KarcherSolution, w: Array, C: Array, n_links: int) -> Array | str:
    """Chains for a cell with weights ``w`` from a neighbour's solution; a rotation where the neighbour had none."""
    chains = seed.geodesics.copy()
    missing = ~np.isfinite(chains).all(axis=(1, 2, 3)) & (w > 0)
    if missing.any():  # a corner the neighbour ignored: start its chain from the linear interpolant
        t = (np.arange(n_links + 1) / n_links)[:, None, None]
        for j in np.flatnonzero(missing):
            chains[j] = (1 - t) * C[j] + t * seed.mean
    return chains
