"""Spherical embedding of a closed genus-0 triangle surface (the boundary of a tet mesh).

Floater's mean-value weights (positive, so the planar map is a bijection onto a convex
domain) flatten the surface minus one vertex's fan onto the unit disc; an inverse
stereographic projection takes the disc to the sphere and the removed vertex to the north
pole; a Möbius normalisation (hyperbolic translations of the ball) then moves the
area-weighted centre of the image to the origin, which spreads the image over the sphere
as evenly as a conformal-ish map can.
"""

from __future__ import annotations

import logging

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from singval.errors import MeshError

__all__ = ["area_ratios", "flipped_on_sphere", "mobius_centre", "spherical_embedding", "triangle_areas"]

log = logging.getLogger("singval.parameterization")


def triangle_areas(P: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Areas of flat triangles.

    Parameters
    ----------
    P : ndarray, shape (n, 3)
    F : ndarray, shape (b, 3)

    Returns
    -------
    ndarray, shape (b,)
    """
    return 0.5 * np.linalg.norm(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]), axis=1)


def _mean_value_matrix(V: NDArray[np.float64], F: NDArray[np.int64], n: int,
                       factor: NDArray[np.float64] | None = None) -> sp.csr_matrix:
    """Row-normalised mean-value weights ``W`` (n, n): ``u_i = Σ_j W_ij u_j`` for interior vertices.

    ``factor`` (b,) scales each triangle's contributions (positive: the weights stay positive).
    """
    rows, cols, vals = [], [], []
    fac = np.ones(len(F)) if factor is None else factor
    for a, b, c in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        i, j, k = F[:, a], F[:, b], F[:, c]
        e1, e2 = V[j] - V[i], V[k] - V[i]
        l1, l2 = np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1)
        cos = np.clip(np.einsum("ij,ij->i", e1, e2) / np.maximum(l1 * l2, 1e-300), -1.0, 1.0)
        t = np.tan(0.5 * np.arccos(cos))  # tan of half the angle at i
        rows += [i, i]
        cols += [j, k]
        vals += [fac * t / np.maximum(l1, 1e-300), fac * t / np.maximum(l2, 1e-300)]
    W = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    s = np.asarray(W.sum(axis=1)).ravel()
    s[s == 0] = 1.0
    return sp.diags(1.0 / s) @ W


def _ring(F: NDArray[np.int64], p: int) -> NDArray[np.int64]:
    """The neighbours of vertex ``p`` in cyclic (counter-clockwise, seen from outside) order."""
    fan = F[np.equal(F, p).any(axis=1)]
    nxt = {}
    for tri in fan:
        r = int(np.flatnonzero(tri == p)[0])
        nxt[int(tri[(r + 1) % 3])] = int(tri[(r + 2) % 3])
    start = next(iter(nxt))
    ring = [start]
    while True:
        v = nxt.get(ring[-1])
        if v is None:
            raise MeshError(f"vertex {p} of the boundary surface has a non-manifold fan; the tet mesh's "
                            "boundary must be a closed manifold surface.")
        if v == start:
            break
        ring.append(v)
        if len(ring) > len(fan):
            raise MeshError(f"vertex {p} of the boundary surface has a non-manifold fan.")
    if len(ring) != len(fan):
        raise MeshError(f"vertex {p} of the boundary surface is a pinch point ({len(fan)} triangles, one ring of "
                        f"{len(ring)}); the tet mesh's boundary must be a manifold surface.")
    return np.asarray(ring, dtype=np.int64)


def mobius_centre(S: NDArray[np.float64], weights: NDArray[np.float64], F: NDArray[np.int64],
                  max_iters: int = 200, tol: float = 1e-6) -> NDArray[np.float64]:
    """Apply hyperbolic translations of the unit ball until the weighted centre of the image is at 0.

    Parameters
    ----------
    S : ndarray, shape (n, 3)
        Points on the unit sphere.
    weights : ndarray, shape (b,)
        Weight of each triangle (e.g. its area on the original surface).
    F : ndarray, shape (b, 3)
        Triangles; their centres (normalised means of the corners) carry the weights.
    max_iters : int
    tol : float
        Stop when the centre's norm is below ``tol``.

    Returns
    -------
    ndarray, shape (n, 3)
        Points on the unit sphere.
    """
    w = weights / weights.sum()
    for it in range(max_iters):  # noqa: B007 (the log below reports it)
        C = S[F].mean(axis=1)
        C /= np.maximum(np.linalg.norm(C, axis=1, keepdims=True), 1e-300)
        c = w @ C
        r = float(np.linalg.norm(c))
        if r < tol:
            break
        c = c * min(1.0, 0.9 / r) if r >= 0.9 else c  # damp very large steps
        # φ_c(x) = ((1-|c|²)(x-c) - |x-c|² c) / |x-c|²  on the sphere (|x| = 1): sends c to 0 ... and is
        # the inverse of the translation taking 0 to c; it moves mass away from c.
        d = S - c
        nd2 = np.einsum("ij,ij->i", d, d)
        S = ((1.0 - c @ c) * d - nd2[:, None] * c) / nd2[:, None]
        S /= np.linalg.norm(S, axis=1, keepdims=True)
    log.debug("mobius_centre: %d iterations, |centre| %.2e", it, r)
    return S


def area_ratios(S: NDArray[np.float64], V: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """Per-triangle ratio of the (normalised) image area on the sphere to the (normalised) surface area.

    Parameters
    ----------
    S : ndarray, shape (n, 3)
    V : ndarray, shape (n, 3)
    F : ndarray, shape (b, 3)

    Returns
    -------
    ndarray, shape (b,)
        1 everywhere for an area-preserving map (up to the chord approximation).
    """
    a_s = triangle_areas(S, F)
    a_v = triangle_areas(V, F)
    return (a_s / a_s.sum()) / np.maximum(a_v / a_v.sum(), 1e-300)


def spherical_embedding(V: NDArray[np.float64], F: NDArray[np.int64], *, pole: int | None = None,
                        balance_steps: int = 0, balance_power: float = 0.25, balance_spread: float = 4.0
                        ) -> tuple[NDArray[np.float64], dict]:
    """Embed a closed genus-0 surface on the unit sphere.

    The surface minus the fan of ``pole`` is flattened onto a disc with mean-value weights (positive,
    so every flattening is a bijection, Floater), the disc goes to the sphere by an inverse
    stereographic projection (the pole to the north pole), and a Möbius normalisation moves the
    area-weighted centre of the image to the origin. With ``balance_steps = 0`` this is a
    near-conformal map, which shrinks protrusions exponentially (a part of length L and girth C by
    an area factor of about exp(-4πL/C)). With ``balance_steps > 0`` the triangle weights are
    multiplied, cumulatively, by ``ρ^balance_power`` (ρ: the triangle's image area over its rest area,
    both normalised; ``div(ρ ∇u) = 0`` grows the shrunken parts) for up to that many flattenings, the
    ring radius set so that the pole's fan gets its share of the sphere; the iterate with the least
    spread ``ρ_95/ρ_5`` is kept (stopping early below ``balance_spread``).

    Parameters
    ----------
    V : ndarray, shape (n, 3)
        Surface vertex positions (unused vertices get the north pole).
    F : ndarray, shape (b, 3)
        Closed, manifold, genus-0 triangles oriented outward.
    pole : int, optional
        The vertex sent to the north pole (default: the vertex with the largest z).
    balance_steps : int
        Area-balancing flattenings (0: near-conformal).
    balance_power : float
        Exponent of each reweighting.
    balance_spread : float
        Stop balancing when ``ρ_95/ρ_5`` is at most this.

    Returns
    -------
    S : ndarray, shape (n, 3)
        Unit vectors.
    info : dict
        ``conformal_spread`` and ``area_spread`` (ρ_95/ρ_5 of the near-conformal and of the returned
        map), ``steps`` (balancing step kept), ``flipped`` (triangles inverted on the sphere).
    """
    n = len(V)
    used = np.unique(F)
    if pole is None:
        pole = int(used[np.argmax(V[used, 2])])
    ring = _ring(F, pole)
    seg = np.linalg.norm(V[np.roll(ring, -1)] - V[ring], axis=1)
    ang = 2 * np.pi * np.concatenate([[0.0], np.cumsum(seg)[:-1]]) / seg.sum()
    fan = np.equal(F, pole).any(axis=1)
    Fk = F[~fan]
    free = np.setdiff1d(used, np.concatenate([[pole], ring]))
    unused = np.setdiff1d(np.arange(n), used)
    src_area = triangle_areas(V, F)
    flip_x: list[bool] = []

    def embed(factor: NDArray[np.float64], radius: float) -> NDArray[np.float64]:
        uv = np.zeros((n, 2))
        uv[ring] = radius * np.column_stack([np.cos(ang), np.sin(ang)])
        L = (sp.eye(n, format="csr") - _mean_value_matrix(V, Fk, n, factor)).tocsr()
        uv[free] = spla.splu(L[free][:, free].tocsc()).solve(-(L[free][:, ring] @ uv[ring]))
        a = uv[Fk[:, 1]] - uv[Fk[:, 0]]
        b = uv[Fk[:, 2]] - uv[Fk[:, 0]]
        if np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] < 0) > len(Fk) / 2:  # ring runs ccw seen from outside
            uv[:, 1] *= -1.0
        r2 = np.sum(uv**2, axis=1)  # inverse stereographic projection: infinity -> north pole
        S = np.column_stack([2 * uv[:, 0], 2 * uv[:, 1], r2 - 1.0]) / (1.0 + r2)[:, None]
        S[pole] = [0.0, 0.0, 1.0]
        S[unused] = [0.0, 0.0, 1.0]
        if not flip_x:  # orientation convention of the projection, fixed once
            flip_x.append(bool(np.sum(_signed_on_sphere(S, F) < 0) > len(F) / 2))
        if flip_x[0]:
            S[:, 0] *= -1.0
        return S

    def spread(S: NDArray[np.float64]) -> float:
        lo, hi = np.percentile(area_ratios(S, V, F), [5, 95])
        return float(hi / max(lo, 1e-300))

    S = mobius_centre(embed(np.ones(len(Fk)), 1.0), src_area, F)
    info = {"conformal_spread": spread(S), "steps": 0}
    best, best_spread = S, info["conformal_spread"]
    if balance_steps > 0 and best_spread > balance_spread:
        # the cap outside radius r gets the area fraction 1/(1 + r²): give it the fan's share
        share = float(src_area[fan].sum() / src_area.sum())
        radius = float(np.sqrt(max(1.0 / max(share, 1e-12) - 1.0, 1.0)))
        factor = np.ones(len(Fk))
        for step in range(1, balance_steps + 1):
            S_raw = embed(factor, radius)
            S_c = mobius_centre(S_raw, src_area, F)
            now = spread(S_c)
            log.debug("spherical_embedding: balancing step %d, area spread %.4g, flipped %d", step, now,
                      flipped_on_sphere(S_c, F))
            if now < best_spread and flipped_on_sphere(S_c, F) == 0:
                best, best_spread, info["steps"] = S_c, now, step
            if now <= balance_spread:
                break
            rho = area_ratios(S_raw, V, F)[~fan]
            factor = factor * np.clip(rho, 1e-3, 1e3) ** balance_power
            factor = np.clip(factor / np.exp(np.mean(np.log(factor))), 1e-6, 1e6)  # keep the solve well conditioned
    info["area_spread"] = best_spread
    info["flipped"] = flipped_on_sphere(best, F)
    return best, info


def _signed_on_sphere(S: NDArray[np.float64], F: NDArray[np.int64]) -> NDArray[np.float64]:
    """``det[s0, s1, s2]`` per triangle: positive when the flat triangle is seen counter-clockwise from outside."""
    return np.einsum("ij,ij->i", S[F[:, 0]], np.cross(S[F[:, 1]], S[F[:, 2]]))


def flipped_on_sphere(S: NDArray[np.float64], F: NDArray[np.int64]) -> int:
    """Number of triangles whose image on the sphere is inverted.

    Parameters
    ----------
    S : ndarray, shape (n, 3)
    F : ndarray, shape (b, 3)

    Returns
    -------
    int
    """
    return int(np.sum(_signed_on_sphere(S, F) <= 0))
