"""Closest-point correspondences in both directions (paper eq. 16), with rejection and weights.

Forward pairs: every vertex ``p`` of the deformed source ``Φ(S)`` and its closest point ``p'``
on the target ``T``. Backward pairs: every target vertex ``q`` and its closest point ``q'`` on
``Φ(S)``, which lies in a source triangle with barycentric coordinates ``β``.

Both directions are folded into one quadratic per source vertex ``v``::

    f_fit ≈ Σ_v (p_v − τ_v)ᵀ W_v (p_v − τ_v) + const,     W_v ⪰ 0 (3×3)

* forward, point-to-point: ``w ||p − p'||²`` gives ``W += w I``, target ``p'``;
  point-to-plane (normal ``n'`` of ``T`` at ``p'``): ``w (n'·(p − p'))²`` gives ``W += w n' n'ᵀ``;
* backward: ``w ||q − Σ_k β_k p_k||²`` is replaced by ``Σ_k w β_k ||p_k − (p̄_k + q − q')||²``
  (``p̄`` the current positions). This *lumped* quadratic has the same value and the same
  gradient as the exact one at the current map and majorises it (``diag β ⪰ β βᵀ`` on the
  simplex), so minimising it cannot increase the exact backward fit (a majorise–minimise
  step), and it keeps every ``W_v`` a per-vertex block: the fit's Hessian is
  ``Eᵀ blockdiag(W_v) E`` with ``E`` the constant barycentric embedding.

Rejection (pairs get weight 0): distance above ``reject_distance`` (absolute) or above
``reject_factor`` × the median distance; normals more than ``reject_angle`` degrees apart;
closest points on a boundary edge of the other surface (holes, the missing part). Weights
of each direction are normalised to sum to ``1 − target_share`` and ``target_share``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from singval.apps.nonrigid_icp.geometry import ClosestPoints, closest_points, vertex_normals
from singval.errors import SingvalError
from singval.options.icp import CorrespondenceOptions

__all__ = ["CorrespondenceOptions", "Correspondences", "find_correspondences", "fit_blocks"]


@dataclass
class Correspondences:
    """Pairs of one ICP step.

    Attributes
    ----------
    forward : ClosestPoints
        For each source vertex (ns), its closest point on the target.
    forward_weight : ndarray, shape (ns,)
        0 for rejected pairs.
    forward_normal : ndarray, shape (ns, 3)
        Target normal at each closest point.
    backward : ClosestPoints or None
        For each target vertex (nt), its closest point on ``Φ(S)`` (faces are source triangles).
    backward_weight : ndarray, shape (nt,)
    stats : dict
        Counts of rejected pairs and distances.
    """

    forward: ClosestPoints
    forward_weight: NDArray[np.float64]
    forward_normal: NDArray[np.float64]
    backward: ClosestPoints | None
    backward_weight: NDArray[np.float64]
    stats: dict = field(default_factory=dict)


def _interp_normals(cp: ClosestPoints, VN: NDArray, F: NDArray) -> NDArray:
    n = np.einsum("qk,qkd->qd", cp.bary, VN[F[cp.faces]])
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


def _on_boundary(cp: ClosestPoints, mask: NDArray, tol: float = 1e-9) -> NDArray:
    return np.any(mask[cp.faces] & (cp.bary <= tol), axis=1)


def _feature_weight(f_here: NDArray | None, f_there: NDArray | None, sigma: float | None) -> NDArray | float:
    if f_here is None or f_there is None:
        return 1.0
    d2 = np.sum((f_here - f_there) ** 2, axis=1)
    s2 = (sigma**2) if sigma is not None else max(float(np.median(d2)), 1e-300)
    return np.exp(-d2 / (2.0 * s2))


def _reject(d: NDArray, cos: NDArray, boundary: NDArray | None, opt: CorrespondenceOptions) -> tuple[NDArray, dict]:
    keep = np.ones(d.shape, dtype=bool)
    stats = {}
    if opt.reject_distance is not None:
        bad = d > opt.reject_distance
        stats["distance"] = int(bad.sum())
        keep &= ~bad
    if opt.reject_factor is not None and d.size:
        bad = d > opt.reject_factor * max(float(np.median(d)), 1e-12)
        stats["median"] = int((bad & keep).sum())
        keep &= ~bad
    if opt.reject_angle is not None:
        bad = cos < np.cos(np.radians(opt.reject_angle))
        stats["angle"] = int((bad & keep).sum())
        keep &= ~bad
    if boundary is not None:
        stats["boundary"] = int((boundary & keep).sum())
        keep &= ~boundary
    return keep, stats


def find_correspondences(P: NDArray, SF: NDArray, TV: NDArray, TF: NDArray, opt: CorrespondenceOptions, *,
                         target_normals: NDArray | None = None, target_boundary: NDArray | None = None,
                         source_boundary: NDArray | None = None, source_features: NDArray | None = None,
                         target_features: NDArray | None = None) -> Correspondences:
    """Closest-point pairs between the deformed source ``(P, SF)`` and the target ``(TV, TF)``.

    Parameters
    ----------
    P : ndarray, shape (ns, 3)
        Current source vertex positions ``Φ(S)``.
    SF : ndarray, shape (ks, 3)
    TV, TF : ndarray, shapes (nt, 3), (kt, 3)
    opt : CorrespondenceOptions
    target_normals : ndarray, shape (nt, 3), optional
        Precomputed target vertex normals.
    target_boundary, source_boundary : ndarray of bool, shapes (kt, 3), (ks, 3), optional
        :func:`~singval.apps.nonrigid_icp.geometry.boundary_edge_mask` of each surface.
    source_features, target_features : ndarray, shapes (ns, f), (nt, f), optional
        Per-vertex descriptors (e.g. HKS); pairs are weighted by their resemblance.

    Returns
    -------
    Correspondences
    """
    TN = vertex_normals(TV, TF) if target_normals is None else target_normals
    SN = vertex_normals(P, SF)
    fwd = closest_points(P, TV, TF)
    fn = _interp_normals(fwd, TN, TF)
    cos = np.einsum("ij,ij->i", SN, fn)
    bnd = _on_boundary(fwd, target_boundary) if (opt.reject_boundary and target_boundary is not None) else None
    keep, st_f = _reject(fwd.distance, cos, bnd, opt)
    tf = None if target_features is None else np.einsum("qk,qkf->qf", fwd.bary, target_features[TF[fwd.faces]])
    wf = keep * _feature_weight(source_features, tf, opt.feature_sigma)
    wf = np.asarray(wf, dtype=float) * np.ones(len(P))
    stats = {"forward_kept": int((wf > 0).sum()), "forward_rejected": st_f,
             "forward_median_distance": float(np.median(fwd.distance))}
    bwd = None
    wb = np.zeros(len(TV))
    if opt.target_share > 0:
        bwd = closest_points(TV, P, SF)
        sn = _interp_normals(bwd, SN, SF)
        cosb = np.einsum("ij,ij->i", TN, sn)
        bb = _on_boundary(bwd, source_boundary) if (opt.reject_boundary and source_boundary is not None) else None
        keepb, st_b = _reject(bwd.distance, cosb, bb, opt)
        sf = None if source_features is None else np.einsum("qk,qkf->qf", bwd.bary,
                                                             source_features[SF[bwd.faces]])
        wb = np.asarray(keepb * _feature_weight(target_features, sf, opt.feature_sigma), dtype=float) * np.ones(len(TV))
        stats.update(backward_kept=int((wb > 0).sum()), backward_rejected=st_b,
                     backward_median_distance=float(np.median(bwd.distance)))
    share_b = opt.target_share if (bwd is not None and wb.sum() > 0) else 0.0
    if wf.sum() <= 0 and share_b == 0:
        raise SingvalError("non-rigid ICP: every correspondence was rejected (source and target do not overlap "
                           "after the rigid alignment?); loosen reject_distance / reject_factor / reject_angle or "
                           "check the inputs' scale and pose.")
    share_f = 1.0 - share_b if wf.sum() > 0 else 0.0
    if share_f == 0:
        share_b = 1.0
    if wf.sum() > 0:
        wf = wf * (share_f / wf.sum())
    if share_b > 0:
        wb = wb * (share_b / wb.sum())
    return Correspondences(fwd, wf, fn, bwd, wb, stats)


def fit_blocks(P: NDArray, SF: NDArray, TV: NDArray, corr: Correspondences, opt: CorrespondenceOptions
               ) -> tuple[NDArray, NDArray]:
    """Per-source-vertex quadratic ``Σ_v p_vᵀ W_v p_v − 2 b_vᵀ p_v`` of the (lumped) fit energy.

    Parameters
    ----------
    P : ndarray, shape (ns, 3)
        Current source positions (the lumping point ``p̄``).
    SF : ndarray, shape (ks, 3)
    TV : ndarray, shape (nt, 3)
    corr : Correspondences
    opt : CorrespondenceOptions

    Returns
    -------
    W : ndarray, shape (ns, 3, 3)
        Symmetric positive semidefinite blocks.
    b : ndarray, shape (ns, 3)
        Linear coefficients (in the range of ``W_v``).
    """
    ns = len(P)
    W = np.zeros((ns, 3, 3))
    b = np.zeros((ns, 3))
    eye = np.eye(3)
    wf, tgt, n = corr.forward_weight, corr.forward.points, corr.forward_normal
    if opt.mode == "point":
        W += wf[:, None, None] * eye
        b += wf[:, None] * tgt
    else:
        a = opt.plane_blend
        M = a * eye + (1 - a) * n[:, :, None] * n[:, None, :]
        W += wf[:, None, None] * M
        b += wf[:, None] * np.einsum("qij,qj->qi", M, tgt)
    if corr.backward is not None and corr.backward_weight.sum() > 0:
        bw = corr.backward
        disp = TV - bw.points  # q - q'
        for k in range(3):
            v = SF[bw.faces, k]
            c = corr.backward_weight * bw.bary[:, k]
            np.add.at(W, v, c[:, None, None] * eye)
            np.add.at(b, v, c[:, None] * (P[v] + disp))
    return W, b
