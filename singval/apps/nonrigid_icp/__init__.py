"""Non-rigid ICP with bounded isometric distortion (paper §6.2, Figures 5–9).

A source surface S is registered to a target T by deforming an auxiliary tet mesh M that
encloses S (S's vertices in barycentric coordinates of M's tets). bsi-ICP minimises the
two-sided closest-point fit (eq. 16) plus aaap smoothness subject to the map being
k-bounded scaled-isometric, ``k⁽ⁿ⁾ = 1 + nΔ`` up to ``k_max``; the baseline replaces the
constraint by an arap term whose weight decreases each iteration (eq. 17).

Entry point: :func:`register_surfaces` → :class:`IcpResult`. Pieces: :mod:`.enclosing`
(M and the embedding), :mod:`.correspondence` (pairs, rejection, weights), :mod:`.fit`
(eq. 16 as a Parameter-driven quadratic), :mod:`.features` (HKS), :mod:`.rigid`
(Kabsch/ICP), :mod:`.loops` (the two loops), :mod:`.amberg` (trimesh comparison),
:mod:`.pairs` (benchmark pairs with ground truth), :mod:`.figures` (pictures).
"""

from singval.apps.nonrigid_icp.api import METHODS, IcpResult, register_surfaces
from singval.apps.nonrigid_icp.correspondence import CorrespondenceOptions, Correspondences, find_correspondences
from singval.apps.nonrigid_icp.enclosing import Embedding, EnclosingMesh, embed, enclosing_mesh
from singval.apps.nonrigid_icp.features import heat_kernel_signature
from singval.apps.nonrigid_icp.measures import (
    IsometricDistortion,
    correspondence_error,
    hausdorff,
    isometric_distortion,
)
from singval.apps.nonrigid_icp.pairs import RegistrationPair, load_source, make_deformation, make_pair
from singval.apps.nonrigid_icp.rigid import Similarity, kabsch, rigid_align, rigid_icp

__all__ = [
    "register_surfaces", "IcpResult", "METHODS",
    "CorrespondenceOptions", "Correspondences", "find_correspondences",
    "EnclosingMesh", "Embedding", "embed", "enclosing_mesh",
    "heat_kernel_signature",
    "IsometricDistortion", "isometric_distortion", "correspondence_error", "hausdorff",
    "RegistrationPair", "load_source", "make_deformation", "make_pair",
    "Similarity", "kabsch", "rigid_align", "rigid_icp",
]
