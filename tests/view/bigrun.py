"""A run folder of a 45,000-tet bar written with the project's writers (no solve): ``mesh.vtu`` with the
cell fields of a twisted, bent map certified by numpy SVD, and a ``result.json`` saying so."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from singval.mesh import bar, element_differentials, save
from singval.metrics import certify
from singval.runs.outputs import write_json

COUNTS = (76, 11, 11)  # 75 x 10 x 10 grid cubes x 6 tets = 45,000 tets


def twisted(V: np.ndarray) -> np.ndarray:
    """A smooth map of the bar (n, 3) -> (n, 3): a twist about the long axis, then a bend."""
    x, y, z = (V - V.mean(axis=0)).T
    L = np.ptp(V[:, 0])
    a = 1.2 * x / L
    y2, z2 = y * np.cos(a) - z * np.sin(a), y * np.sin(a) + z * np.cos(a)
    return np.column_stack([x, y2 + 0.08 * x**2 / L * 10, z2 * (1.0 + 0.3 * x / L)])


def make_big_run(folder: Path, counts: tuple[int, int, int] = COUNTS, bound: float = 2.0) -> Path:
    """Write the run folder; returns it."""
    V, T = bar(*counts)
    U = twisted(V)
    cert = certify(element_differentials(V, T, U), distortion=bound, orientation=True)
    folder = Path(folder)
    save(folder / "mesh.vtu", U, T, point_data={"rest": V, "displacement": U - V},
         cell_data={"sigma_max": cert.sigma_max, "sigma_min": cert.sigma_min, "distortion": cert.distortion,
                    "det": cert.det})
    write_json(folder / "result.json", {
        "name": f"bar_{len(T)}", "app": "deformation", "status": "certified" if cert.ok else "bound_violated",
        "solver": {"name": "none (generated map)"}, "certificate": cert.summary(),
        "distortion_bound": {"value": bound, "label": "bcd bound"},
        "mesh": {"dim": 3, "n_vertices": len(V), "n_elements": len(T)}, "files": ["result.json", "mesh.vtu"]})
    return folder


def make_icp_like_run(folder: Path, steps: int = 4) -> Path:
    """A small ``nonrigid_icp``-shaped run folder (no solve): the enclosing map ``mesh.vtu`` (isometric distortion
    as cell data), ``target.vtu``, and ``sequence.npz`` moving the source (the box's boundary) from rest to the
    twisted bar in ``steps`` steps; returns the folder."""
    from singval.mesh import boundary_faces

    V, T = bar(9, 4, 4)
    U = twisted(V)
    cert = certify(element_differentials(V, T, U), orientation=True)
    iso = np.sqrt(cert.sigma_max / cert.sigma_min)
    F = boundary_faces(T)
    folder = Path(folder)
    save(folder / "mesh.vtu", U, T, point_data={"rest": V}, cell_data={"isometric_distortion": iso,
                                                                     "sigma_max": cert.sigma_max})
    save(folder / "target.vtu", U + 0.05, F)
    w = np.linspace(0.0, 1.0, steps)[:, None, None]
    pos = (1 - w) * V[None] + w * U[None]
    dist = np.stack([np.full(len(F), 1.0 + 0.5 * float(s)) for s in w[:, 0, 0]])
    np.savez(folder / "sequence.npz", positions=pos.astype(np.float32), faces=F, distortion=dist.astype(np.float32),
             labels=np.asarray([f"n = {i}" for i in range(steps)]))
    write_json(folder / "result.json", {
        "name": "icp_like", "app": "nonrigid_icp", "status": "certified", "solver": {"name": "none"},
        "certificate": {"k_max": 1.5, "max_isometric_distortion": float(iso.max()), "flips": 0, "ok": True},
        "mesh": {"dim": 3, "n_vertices": len(V), "n_elements": len(T)}})
    return folder
