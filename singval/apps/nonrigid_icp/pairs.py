"""Registration pairs with ground truth, built offline from meshes that ship in installed wheels.

Sources: pymeshlab's sample meshes (``bone.ply`` — a bone, like the paper's anatomical
dataset — ``cow.obj``, ``bunny.obj`` decimated to a few thousand triangles), located at run
time from ``pymeshlab.__file__``, and pyvista's ``pv.Sphere()``. Nothing is downloaded.

A target is the source *resampled* (pymeshlab isotropic remeshing, so target vertices are
not source vertices), with a *missing part* (the triangles within a ball around a surface
point removed), mapped by a known non-rigid deformation Ψ (bend, twist, or a smooth random
displacement field) followed by a rigid motion, plus Gaussian noise. The true image of
every source point ``p`` is ``Ψ(p)``: correspondence errors are exact.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from singval.apps.nonrigid_icp.geometry import as_surface, bbox_diagonal, closest_points
from singval.errors import MeshError, SingvalError
from singval.names import IcpDeformation, IcpSource, values
from singval.options import PAIR, SOURCE_FACES

__all__ = ["SOURCES", "DEFORMATIONS", "load_source", "Deformation", "make_deformation", "RegistrationPair",
           "make_pair", "sample_mesh_path"]

SOURCES = values(IcpSource)
DEFORMATIONS = values(IcpDeformation)


def sample_mesh_path(name: str) -> str:
    """Path of one of pymeshlab's bundled sample meshes (``pymeshlab/tests/sample_meshes/<name>``)."""
    import pymeshlab

    path = os.path.join(os.path.dirname(pymeshlab.__file__), "tests", "sample_meshes", name)
    if not os.path.exists(path):
        raise MeshError(f"pymeshlab's sample mesh {name!r} is not in this installation ({path}); "
                        "reinstall pymeshlab or pass your own surface.")
    return path


def _pymeshlab_filter(V: NDArray, F: NDArray, apply: Callable) -> tuple[NDArray, NDArray]:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.asarray(V, dtype=float), face_matrix=np.asarray(F, dtype=np.int32)))
    apply(ms, pymeshlab)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=float), np.asarray(m.face_matrix(), dtype=np.int64)


@lru_cache(maxsize=8)
def _load(name: str, faces: int) -> tuple[NDArray, NDArray]:
    from singval.mesh import load_surface

    if name == "sphere":
        import pyvista as pv

        s = pv.Sphere(radius=0.5, theta_resolution=40, phi_resolution=40).triangulate().clean()
        V, F = np.asarray(s.points, dtype=float), np.asarray(s.faces, dtype=np.int64).reshape(-1, 4)[:, 1:]
    elif name in ("bone", "cow", "bunny"):
        V, F = load_surface(sample_mesh_path({"bone": "bone.ply", "cow": "cow.obj", "bunny": "bunny.obj"}[name]))
    else:
        raise SingvalError(f"Unknown source {name!r}; use one of {', '.join(SOURCES)}.")
    S = as_surface(V, F, name)
    V, F = S.V, S.F
    if faces and len(F) > faces:
        V, F = _pymeshlab_filter(V, F, lambda ms, pm: ms.meshing_decimation_quadric_edge_collapse(
            targetfacenum=int(faces), preservetopology=True, qualitythr=0.5))
        S = as_surface(V, F, name)
        V, F = S.V, S.F
    return V, F


def load_source(name: str, faces: int = SOURCE_FACES) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """A bundled source surface, decimated to at most ``faces`` triangles (0: as shipped).

    Parameters
    ----------
    name : {"bone", "cow", "bunny", "sphere"}
    faces : int

    Returns
    -------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3), int64
    """
    V, F = _load(name, int(faces))
    return V.copy(), F.copy()


@dataclass
class Deformation:
    """A known map ``Ψ = rigid ∘ nonrigid`` of 3D space.

    Attributes
    ----------
    kind : str
    params : dict
    nonrigid : callable (p, 3) -> (p, 3)
    R : ndarray, shape (3, 3)
    t : ndarray, shape (3,)
    """

    kind: str
    params: dict
    nonrigid: Callable[[NDArray], NDArray]
    R: NDArray[np.float64]
    t: NDArray[np.float64]

    def __call__(self, X: NDArray) -> NDArray[np.float64]:
        """``Ψ(X)`` for points ``X`` (p, 3)."""
        return self.nonrigid(np.asarray(X, dtype=float)) @ self.R.T + self.t


def make_deformation(V: NDArray, kind: str, *, strength: float = 1.0, rotation_deg: float = 25.0,
                     translation: float = 0.1, seed: int = 0) -> Deformation:
    """A ground-truth deformation for the shape with vertices ``V`` (n, 3).

    Parameters
    ----------
    V : ndarray, shape (n, 3)
        Sets the frame: centroid and principal axes (bend and twist act along the longest one).
    kind : {"bend", "twist", "random"}
        ``bend``: the long axis bent into a circular arc of total angle ``60° · strength``;
        ``twist``: cross-sections rotated about the long axis, ``90° · strength`` end to end;
        ``random``: a sum of 6 Gaussian bumps (width 0.25 × diagonal, amplitude
        0.04 × diagonal × strength) with random directions.
    strength : float
    rotation_deg : float
        Angle of the rigid motion (random axis).
    translation : float
        Length of the rigid translation, relative to the bounding-box diagonal.
    seed : int

    Returns
    -------
    Deformation
    """
    if kind not in DEFORMATIONS:
        raise SingvalError(f"Unknown deformation {kind!r}; use one of {', '.join(DEFORMATIONS)}.")
    rng = np.random.default_rng(seed)
    V = np.asarray(V, dtype=float)
    c = V.mean(axis=0)
    _, _, Vt = np.linalg.svd(V - c, full_matrices=False)
    axes = Vt  # rows: principal directions
    diag = bbox_diagonal(V)
    local = (V - c) @ axes.T
    lo, hi = local[:, 0].min(), local[:, 0].max()
    length, mid = hi - lo, 0.5 * (lo + hi)
    params: dict = {"strength": strength, "seed": seed}

    if kind == "bend":
        theta = np.radians(60.0) * strength
        radius = length / theta
        params.update(angle_deg=float(np.degrees(theta)), radius=float(radius))

        def nonrigid(X: NDArray) -> NDArray:
            u, v, w = ((X - c) @ axes.T).T
            phi = (u - mid) / radius
            out = np.stack([mid + (radius - v) * np.sin(phi), radius - (radius - v) * np.cos(phi), w], axis=1)
            return out @ axes + c
    elif kind == "twist":
        tau = np.radians(90.0) * strength
        params.update(angle_deg=float(np.degrees(tau)))

        def nonrigid(X: NDArray) -> NDArray:
            u, v, w = ((X - c) @ axes.T).T
            a = tau * (u - mid) / length
            out = np.stack([u, np.cos(a) * v - np.sin(a) * w, np.sin(a) * v + np.cos(a) * w], axis=1)
            return out @ axes + c
    else:
        k = 6
        centres = V[rng.choice(len(V), size=k, replace=False)]
        dirs = rng.normal(size=(k, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        amp = 0.04 * diag * strength
        sigma = 0.25 * diag
        params.update(amplitude=float(amp), width=float(sigma), bumps=k)

        def nonrigid(X: NDArray) -> NDArray:
            d2 = np.sum((X[:, None, :] - centres[None]) ** 2, axis=2)
            return X + np.exp(-d2 / (2 * sigma**2)) @ (amp * dirs)

    axis = rng.normal(size=3)
    R = Rotation.from_rotvec(np.radians(rotation_deg) * axis / np.linalg.norm(axis)).as_matrix()
    tdir = rng.normal(size=3)
    t = translation * diag * tdir / np.linalg.norm(tdir)
    # rotate about the centroid: Ψ(x) = R (ψ(x) - c) + c + t
    t_full = c + t - R @ c
    params.update(rotation_deg=rotation_deg, translation=translation)
    return Deformation(kind, params, nonrigid, R, t_full)


@dataclass
class RegistrationPair:
    """A source, a target made from it, and the ground truth.

    Attributes
    ----------
    name : str
    source : (V (ns, 3), F (ks, 3))
    target : (V (nt, 3), F (kt, 3))
    truth : ndarray, shape (ns, 3)
        ``Ψ(p)`` for every source vertex.
    observed : ndarray of bool, shape (ns,)
        Source vertices whose true image lies on the target (within 1% of the diagonal of
        the noise-free target): outside the missing part.
    deformation : Deformation
    info : dict
    """

    name: str
    source: tuple[NDArray[np.float64], NDArray[np.int64]]
    target: tuple[NDArray[np.float64], NDArray[np.int64]]
    truth: NDArray[np.float64]
    observed: NDArray[np.bool_]
    deformation: Deformation
    info: dict = field(default_factory=dict)


def make_pair(source: str | tuple[NDArray, NDArray], deformation: str, *, seed: int = PAIR.seed,
              strength: float = PAIR.strength, noise: float = PAIR.noise, resample: float = PAIR.resample,
              missing: float = PAIR.missing, rotation_deg: float = PAIR.rotation_deg,
              translation: float = PAIR.translation, faces: int = SOURCE_FACES, name: str | None = None
              ) -> RegistrationPair:
    """A registration pair with known correspondence.

    Parameters
    ----------
    source : str or (V, F)
        A name from :data:`SOURCES` or a surface.
    deformation : {"bend", "twist", "random"}
    seed : int
    strength : float
        Scales the deformation (see :func:`make_deformation`).
    noise : float
        Standard deviation of the Gaussian noise on target vertices, relative to the diagonal.
    resample : float
        Target edge length as a multiple of the source's mean edge length (isotropic
        remeshing); 0 keeps the source vertices.
    missing : float
        Radius of the removed ball, relative to the diagonal (0: nothing removed).
    rotation_deg, translation : float
        The rigid motion (see :func:`make_deformation`).
    faces : int
        Decimation of named sources.
    name : str, optional

    Returns
    -------
    RegistrationPair
    """
    if isinstance(source, str):
        SV, SF = load_source(source, faces)
        label = source
    else:
        S = as_surface(*source, "source")
        SV, SF = S.V, S.F
        label = "surface"
    rng = np.random.default_rng(seed + 1000)
    diag = bbox_diagonal(SV)
    psi = make_deformation(SV, deformation, strength=strength, rotation_deg=rotation_deg, translation=translation,
                           seed=seed)
    if resample > 0:
        edges = np.linalg.norm(SV[SF[:, [1, 2, 0]]] - SV[SF], axis=2)
        target_len = float(resample * edges.mean())
        TV, TF = _pymeshlab_filter(SV, SF, lambda ms, pm: ms.meshing_isotropic_explicit_remeshing(
            iterations=6, targetlen=pm.PureValue(target_len)))
    else:
        TV, TF = SV.copy(), SF.copy()
    if missing > 0:
        centre = SV[rng.integers(len(SV))]
        gone = np.linalg.norm(TV - centre, axis=1) < missing * diag
        TF = TF[~gone[TF].any(axis=1)]
    T = as_surface(TV, TF, "target")
    TV, TF = psi(T.V), T.F
    truth = psi(SV)
    observed = closest_points(truth, TV, TF).distance <= 0.01 * diag
    TV = TV + rng.normal(scale=noise * diag, size=TV.shape)
    info = {"source": label, "deformation": deformation, "seed": seed, "noise": noise, "resample": resample,
            "missing": missing, "n_source_vertices": len(SV), "n_target_vertices": len(TV),
            "observed_fraction": float(observed.mean()), **{f"psi_{k}": v for k, v in psi.params.items()}}
    return RegistrationPair(name or f"{label}-{deformation}", (SV, SF), (TV, TF), truth, observed, psi, info)
