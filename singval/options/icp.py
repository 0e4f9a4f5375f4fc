"""Options of the non-rigid ICP (paper §6.2, Figures 5-9).

The fields of :class:`IcpOptions` are keywords of :func:`singval.apps.nonrigid_icp.register_surfaces` with the
same names and defaults; :class:`CorrespondenceOptions` is its ``correspondence`` argument; the fields of
:class:`EnclosingOptions` are its enclosing-mesh keywords (``method`` as ``enclosing``) and those of
:func:`singval.apps.nonrigid_icp.enclosing.enclosing_mesh`; :class:`PairOptions` are the keywords of
:func:`singval.apps.nonrigid_icp.make_pair`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

from singval.errors import SingvalError
from singval.names import IcpMethod
from singval.options.spec import option

__all__ = ["CORRESPONDENCE", "ENCLOSING", "ICP", "PAIR", "SOURCE_FACES", "CorrespondenceOptions",
           "EnclosingOptions", "IcpOptions", "PairOptions"]

#: Named source samples are decimated to at most this many triangles (``load_source``, ``make_pair``, the
#: config's ``source_faces``).
SOURCE_FACES = 4000


@dataclass(frozen=True)
class IcpOptions:
    """Method, ``k`` schedule, weights and alignment of a registration."""

    method: IcpMethod = option(IcpMethod.BSI, "bsi (k = 1 + nΔ up to k_max), baseline (decreasing arap weight) "
                                              "or amberg (trimesh).")
    k_max: float = option(1.5, "Final isometric-distortion bound (> 1); every method is certified against it.")
    delta: float = option(0.05, "Step of k: k⁽ⁿ⁾ = 1 + nΔ.", gt=0)
    n_iterations: int | None = option(None, "Outer iterations; null: ceil((k_max - 1)/delta) + extra_iterations.",
                                      ge=1)
    extra_iterations: int = option(5, "Outer iterations after k reached k_max (default count only).", ge=0)
    inner_iterations: int = option(2, "Re-anchoring solves (bsi) / local-global steps (baseline) per outer "
                                      "iteration.", ge=1)
    lambda_f: float = option(1.0, "Weight of the fit (pair weights normalised to sum 1).", gt=0)
    lambda_s: float = option(1e-3, "Weight of the aaap smoothness (tet volumes normalised to sum 1).", ge=0)
    lambda_r_max: float = option(1.0, "Baseline: first arap weight.", gt=0)
    lambda_r_min: float = option(1e-4, "Baseline: last arap weight.", gt=0)
    delta_r: float = option(2.0, "Baseline: λ_r⁽ⁿ⁾ = max(λ_r^max / δ_rⁿ, λ_r^min).", gt=1)
    features: Literal["hks"] | None = option(None, "Weight pairs by heat kernel signatures (hks).")
    hks_times: int = option(8, "HKS time samples.", ge=1)
    rigid: Literal["pca", "centroid", "identity", "none"] = option("pca", "Initial alignment: pca, centroid, "
                                                                          "identity or none.")
    rescale: bool = option(False, "Allow a uniform scale in the initial alignment.")
    max_scale_ratio: float = option(3.0, "Without rescale, refuse sizes (RMS radius) differing by more than this.",
                                    gt=1)
    amberg_steps: list[list[float]] | None = option(None, "method amberg: trimesh's steps (ws, wl, wn, max_iter).")


@dataclass
class CorrespondenceOptions:
    """How pairs are found, rejected and weighted.

    Attributes
    ----------
    mode : {"point", "plane"}
        Forward metric: point-to-point, or point-to-plane blended with ``plane_blend`` of point-to-point.
    plane_blend : float
        Share of point-to-point in ``"plane"`` mode (keeps the tangential directions determined).
    target_share : float
        Total weight of the backward (target → source) pairs; 0 disables them.
    reject_distance : float or None
        Distance cut-off relative to the source's bounding-box diagonal (the loops work in a
        frame where that diagonal is 1).
    reject_factor : float or None
        Also reject pairs farther than this multiple of the median pair distance (off by
        default: measured on the bent bone, 3 × median kept the bent ends from ever being
        pulled in, fit RMS 0.83% vs 0.33% of the diagonal without it).
    reject_angle : float or None
        Reject pairs whose unit normals differ by more than this many degrees.
    reject_boundary : bool
        Reject closest points on boundary edges.
    feature_sigma : float or None
        Width of the feature weight ``exp(−|f − f'|² / (2σ²))``; None: the median feature distance.
    """

    mode: Literal["point", "plane"] = option("plane", "Forward metric: point (to point) or plane (point to plane, "
                                                      "blended).")
    plane_blend: float = option(0.1, "Share of point-to-point in plane mode.", ge=0, le=1)
    target_share: float = option(0.5, "Total weight of the backward (target → source) pairs; 0 disables them.",
                                 ge=0, lt=1)
    reject_distance: float | None = option(0.1, "Reject pairs farther than this × the source's diagonal.", gt=0)
    reject_factor: float | None = option(None, "Reject pairs farther than this × the median pair distance.", gt=0)
    reject_angle: float | None = option(60.0, "Reject pairs whose normals differ by more degrees.", gt=0)
    reject_boundary: bool = option(True, "Reject closest points on boundary edges.")
    feature_sigma: float | None = option(None, "Width of the feature weight; null: the median feature distance.",
                                         gt=0)

    def check(self) -> None:
        """Raise :class:`SingvalError` on an invalid setting."""
        if self.mode not in ("point", "plane"):
            raise SingvalError(f"correspondence mode must be 'point' or 'plane'; got {self.mode!r}.")
        if not 0.0 <= self.plane_blend <= 1.0:
            raise SingvalError(f"plane_blend must be in [0, 1]; got {self.plane_blend}.")
        if not 0.0 <= self.target_share < 1.0:
            raise SingvalError(f"target_share must be in [0, 1); got {self.target_share}.")
        for name in ("reject_distance", "reject_factor", "reject_angle", "feature_sigma"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise SingvalError(f"{name} must be positive (or None to disable); got {v}.")


@dataclass(frozen=True)
class EnclosingOptions:
    """The auxiliary tet mesh M around the source: a ``voxel`` mesh (at most ``max_tets`` tets, or
    ``resolution`` cells along the longest axis) or an ``offset`` surface tetrahedralised by fTetWild."""

    method: Literal["voxel", "offset"] = option("voxel", "voxel (a voxel tet mesh) or offset (fTetWild on an "
                                                         "offset surface).", param="enclosing")
    resolution: int | None = option(None, "voxel: cells along the longest axis; null: from max_tets.", ge=2)
    max_tets: int = option(3000, "voxel: at most this many tets.", ge=6)
    offset: float = option(0.02, "offset: distance × the source's diagonal.", gt=0)
    edge_length_fac: float = option(0.06, "offset: fTetWild's edge length × the diagonal.", gt=0, le=1)


@dataclass(frozen=True)
class PairOptions:
    """A synthetic target with known correspondence: the source resampled (``resample`` × its mean edge length;
    0 keeps its vertices), a ball of radius ``missing`` × diagonal cut out, deformed at ``strength``, moved
    rigidly (``rotation_deg``, ``translation`` × diagonal), plus Gaussian ``noise`` × diagonal; all seeded."""

    seed: int = option(0, "Random seed of the deformation, cut and noise.")
    strength: float = option(1.0, "Strength of the deformation.", ge=0)
    noise: float = option(0.002, "Gaussian noise × the diagonal.", ge=0)
    resample: float = option(1.25, "Resample the target at this × the mean edge length; 0 keeps the vertices.",
                             ge=0)
    missing: float = option(0.12, "Radius × the diagonal of a ball cut out of the target.", ge=0, lt=0.5)
    rotation_deg: float = option(25.0, "Rigid rotation of the target, degrees.")
    translation: float = option(0.1, "Rigid translation × the diagonal.", ge=0)


ICP = IcpOptions()
CORRESPONDENCE = CorrespondenceOptions()
ENCLOSING = EnclosingOptions()
PAIR = PairOptions()
