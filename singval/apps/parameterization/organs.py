"""Organ surfaces from the frog tissue segmentation bundled with pyvista (``examples/frog_tissues.vti``,
``pyvista.examples.load_frog_tissues``; nothing is downloaded): real, non-convex genus-0 volumes.

A label's voxels are filled (holes closed), blurred by a Gaussian of ``sigma`` voxels and contoured at 1/2
(VTK marching cubes through pyvista); the largest connected piece is kept. Without the blur the voxel
staircase leaves small tunnels (measured, sigma 0: liver genus 17, heart 3, kidney 1); with sigma 1.5 the
organs listed in :data:`ORGANS` are closed, manifold, one piece and genus 0 (checked again on loading).
Label numbers follow VTK's frog tissue list (1 blood, 2 brain, 6 heart, 8 kidney, 10 liver, 11 lung, ...).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from singval.errors import MeshError

__all__ = ["ORGANS", "organ_surface"]

#: sample name -> (label in frog_tissues.vti, description)
ORGANS: dict[str, tuple[int, str]] = {
    "frog-liver": (10, "frog liver (label 10 of pyvista's bundled frog tissue segmentation, smoothed)"),
    "frog-heart": (6, "frog heart (label 6 of pyvista's bundled frog tissue segmentation, smoothed)"),
    "frog-kidney": (8, "frog kidney (label 8 of pyvista's bundled frog tissue segmentation, smoothed)"),
    "frog-brain": (2, "frog brain (label 2 of pyvista's bundled frog tissue segmentation, smoothed)"),
    "frog-lung": (11, "frog lung (label 11 of pyvista's bundled frog tissue segmentation, smoothed)"),
}

#: Gaussian blur of the label mask before contouring, in voxels
SIGMA = 1.5


def organ_surface(path: Path, label: int, sigma: float = SIGMA) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The smoothed boundary surface of one label of a segmentation image.

    Parameters
    ----------
    path : Path
        A ``.vti`` image of integer labels (``frog_tissues.vti``).
    label : int
    sigma : float
        Gaussian blur of the filled mask, in voxels.

    Returns
    -------
    V : ndarray, shape (n, 3)
        In the image's physical coordinates (its spacing applied).
    F : ndarray, shape (b, 3)
        The largest connected piece of the contour.

    Raises
    ------
    MeshError
        The label is absent from the image.
    """
    import pyvista as pv
    import scipy.ndimage as ndi

    img = pv.read(path)
    nx, ny, nz = img.dimensions
    mask = np.asarray(img.active_scalars).reshape(nz, ny, nx) == label
    if not mask.any():
        raise MeshError(f"{path}: no voxel has label {label}.")
    idx = np.nonzero(mask)
    lo = np.maximum([int(i.min()) - 6 for i in idx], 0)
    hi = [int(i.max()) + 7 for i in idx]
    sub = ndi.binary_fill_holes(mask[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]])
    sub = np.pad(sub, 2).astype(np.float32)  # a closed contour even where the organ touches the image's side
    sub = ndi.gaussian_filter(sub, sigma)
    sx, sy, sz = img.spacing
    ox, oy, oz = img.origin
    grid = pv.ImageData(dimensions=sub.shape[::-1], spacing=(sx, sy, sz),
                        origin=(ox + (lo[2] - 2) * sx, oy + (lo[1] - 2) * sy, oz + (lo[0] - 2) * sz))
    grid.point_data["m"] = sub.ravel()
    surf = grid.contour([0.5], scalars="m").triangulate().clean()
    surf = surf.connectivity("largest").extract_surface(algorithm="dataset_surface").triangulate().clean()
    V = np.asarray(surf.points, dtype=np.float64)
    F = np.asarray(surf.faces).reshape(-1, 4)[:, 1:].astype(np.int64)
    return V, F
