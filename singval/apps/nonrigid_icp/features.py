"""Heat kernel signatures (Sun, Ovsjanikov and Guibas 2009) for weighting correspondences (paper eq. 16).

``HKS(x, t) = Σ_i exp(−λ_i t) φ_i(x)²`` from the smallest eigenpairs of the cotangent
Laplacian (``L φ = λ M φ``, lumped mass). Each time sample is divided by the heat trace
``Σ_i exp(−λ_i t)`` and the descriptor is its logarithm, so descriptors of a shape and of a
(nearly) isometric copy are comparable; pass the source's ``times`` to the target so both use
the same samples.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from singval.errors import MeshError

__all__ = ["cotan_laplacian", "heat_kernel_signature"]


def cotan_laplacian(V: NDArray, F: NDArray) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Cotangent stiffness ``L`` (PSD) and lumped mass ``M`` of a triangle mesh.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3)

    Returns
    -------
    L, M : scipy.sparse.csr_matrix, shape (n, n)
    """
    n = len(V)
    rows, cols, vals = [], [], []
    area = 0.5 * np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    for a in range(3):
        i, j, k = F[:, a], F[:, (a + 1) % 3], F[:, (a + 2) % 3]
        e1, e2 = V[j] - V[i], V[k] - V[i]
        cross = np.linalg.norm(np.cross(e1, e2), axis=1)
        cot = np.einsum("ij,ij->i", e1, e2) / np.maximum(cross, 1e-300)
        cot = np.clip(cot, -1e3, 1e3)
        w = 0.5 * cot  # weight of the edge (j, k) opposite corner i
        rows += [j, k, j, k]
        cols += [k, j, j, k]
        vals += [-w, -w, w, w]
    L = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    mass = np.zeros(n)
    for a in range(3):
        np.add.at(mass, F[:, a], area / 3.0)
    return L, sp.diags(np.maximum(mass, 1e-300 + 1e-12 * mass.max())).tocsr()


def heat_kernel_signature(V: NDArray, F: NDArray, *, n_eigen: int = 60, n_times: int = 8,
                          times: NDArray | None = None) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Scale-normalised log heat kernel signature per vertex.

    Parameters
    ----------
    V : ndarray, shape (n, 3)
    F : ndarray, shape (k, 3)
    n_eigen : int
        Eigenpairs used (fewer on tiny meshes).
    n_times : int
        Time samples, log-spaced over ``[4 ln 10 / λ_max, 4 ln 10 / λ_2]`` (Sun et al.).
    times : ndarray, optional
        Use these time samples instead (e.g. the source's, for the target).

    Returns
    -------
    hks : ndarray, shape (n, n_times)
    times : ndarray, shape (n_times,)
    """
    n = len(V)
    if n < 5:
        raise MeshError(f"heat_kernel_signature needs at least 5 vertices; got {n}.")
    L, M = cotan_laplacian(V, F)
    k = int(min(n_eigen, n - 2))
    lam, phi = spla.eigsh(L, k=k, M=M, sigma=-1e-6 * max(1.0, float(abs(L.diagonal()).max())), which="LM")
    order = np.argsort(lam)
    lam, phi = np.maximum(lam[order], 0.0), phi[:, order]
    if times is None:
        nz = lam[lam > 1e-9 * max(lam.max(), 1e-300)]
        lo, hi = 4 * np.log(10) / nz.max(), 4 * np.log(10) / nz.min()
        times = np.geomspace(lo, hi, n_times)
    times = np.asarray(times, dtype=float)
    heat = np.exp(-np.outer(lam, times))  # (k, t)
    hks = (phi**2) @ heat / heat.sum(axis=0)
    return np.log(np.maximum(hks, 1e-300)), times
