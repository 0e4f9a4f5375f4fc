"""The fitting energy (paper eq. 16) as a quadratic in the map's unknowns, with its targets in Parameters.

``f_fit(x) = Σ_v ||G_v (p_v(x)) − r_v||²`` with ``p_v(x) = (E x)_v`` the embedded source
vertices (``E = B ⊗ I3`` constant), ``G_v = W_v^{1/2}`` and ``r_v = G_v⁺ b_v`` from
:func:`~singval.apps.nonrigid_icp.correspondence.fit_blocks`. ``G`` and ``r`` are CVXPY
Parameters: a new set of correspondences changes their values, never the problem.

For the structure-exploiting backend (SINGVAL_ADMM) the expression carries a
:class:`~singval.structure.QuadraticInX` tag, built like
:func:`singval.energies.positional`'s: ``g()`` and ``c()`` read the current Parameter
values, and ``H = Eᵀ blockdiag(W_v) E`` is refreshed by :meth:`FitTerm.update`. H is
constant during one :func:`singval.solve` call (the ADMM reads it when its session
starts, once per call) and changes between ICP steps only because the weights and — in
point-to-plane mode — the normals change. In point-to-point mode ``W_v = a_v I`` and H is
coordinate-separable (the ADMM factorises per coordinate); point-to-plane couples the
coordinates (the ADMM falls back to one full factorisation per solve call).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from singval.apps.nonrigid_icp.enclosing import Embedding
from singval.maps import SimplicialMap
from singval.structure import QuadraticInX, tag

__all__ = ["FitTerm", "block_sqrt"]


def block_sqrt(W: NDArray, b: NDArray) -> tuple[NDArray, NDArray]:
    """``G_v = W_v^{1/2}`` and ``r_v = G_v⁺ b_v`` for a stack of PSD blocks.

    Parameters
    ----------
    W : ndarray, shape (p, 3, 3)
    b : ndarray, shape (p, 3)

    Returns
    -------
    G : ndarray, shape (p, 3, 3)
    r : ndarray, shape (p, 3)
        ``||G p − r||² = pᵀ W p − 2 bᵀ p + ||r||²`` for every ``p``.
    """
    lam, Q = np.linalg.eigh(0.5 * (W + np.transpose(W, (0, 2, 1))))
    scale = max(float(np.abs(lam).max(initial=0.0)), 1e-300)
    lam = np.where(lam > 1e-12 * scale, lam, 0.0)
    sq = np.sqrt(lam)
    inv = np.divide(1.0, sq, out=np.zeros_like(sq), where=sq > 0)
    G = np.einsum("pij,pj,pkj->pik", Q, sq, Q)
    Gp = np.einsum("pij,pj,pkj->pik", Q, inv, Q)
    return G, np.einsum("pij,pj->pi", Gp, b)


class FitTerm:
    """``f_fit`` on a simplicial map, as a CVXPY expression with Parameter targets and a structure tag.

    Parameters
    ----------
    fmap : SimplicialMap
        The map of the enclosing mesh M.
    embedding : Embedding
        The source vertices in M (``p = B U``), ``B`` of shape (ns, n).
    isotropic : bool
        ``W_v = a_v I`` (point-to-point): 3 Parameters instead of 9, separable Hessian.

    Attributes
    ----------
    expr : cvxpy.Expression, shape ()
        ``Σ_v ||G_v p_v − r_v||²``, tagged with :attr:`info`.
    info : QuadraticInX
    """

    def __init__(self, fmap: SimplicialMap, embedding: Embedding, *, isotropic: bool = True) -> None:
        self.fmap = fmap
        self.isotropic = isotropic
        self.ns = embedding.B.shape[0]
        self.E: sp.csr_matrix = embedding.operator(3)
        ns = self.ns
        P = cp.reshape(self.E @ fmap.x, (ns, 3), order="C")
        if isotropic:
            self.G = cp.Parameter((ns, 3), name="fit_sqrt_weight", value=np.zeros((ns, 3)))
            self.r = cp.Parameter((ns, 3), name="fit_target", value=np.zeros((ns, 3)))
            expr = cp.sum_squares(cp.multiply(self.G, P) - self.r)
        else:
            self.G = cp.Parameter((ns, 9), name="fit_sqrt_weight", value=np.zeros((ns, 9)))
            self.r = cp.Parameter((ns, 3), name="fit_target", value=np.zeros((ns, 3)))
            parts = []
            for a in range(3):
                row = sum(cp.multiply(self.G[:, 3 * a + c], P[:, c]) for c in range(3))
                parts.append(cp.sum_squares(row - self.r[:, a]))
            expr = cp.sum(cp.hstack(parts))
        N = fmap.x.size
        self._b = np.zeros(3 * ns)
        self.info = QuadraticInX(fmap.x, sp.csr_matrix((N, N)), g=self._g, c=self._c, name="fit")
        self.expr = tag(cp.sum(expr), self.info)
        self.W = np.zeros((ns, 3, 3))

    def _g(self) -> NDArray[np.float64]:
        return -2.0 * (self.E.T @ self._b)

    def _c(self) -> float:
        return float(np.sum(np.asarray(self.r.value) ** 2))

    def update(self, W: NDArray, b: NDArray) -> None:
        """Set the per-vertex blocks ``W`` (ns, 3, 3) and linear terms ``b`` (ns, 3) of the next solve."""
        W = np.asarray(W, dtype=float)
        b = np.asarray(b, dtype=float)
        if self.isotropic:
            a = W[:, 0, 0]
            sq = np.sqrt(np.maximum(a, 0.0))
            r = np.divide(b, sq[:, None], out=np.zeros_like(b), where=sq[:, None] > 0)
            self.G.value = np.repeat(sq[:, None], 3, axis=1)
            self.r.value = r
            blocks = sp.diags(np.repeat(a, 3))
            W = a[:, None, None] * np.eye(3)
        else:
            G, r = block_sqrt(W, b)
            self.G.value = G.reshape(self.ns, 9)
            self.r.value = r
            blocks = sp.block_diag(list(W), format="csr") if self.ns < 2 else \
                sp.bsr_matrix((W, np.arange(self.ns), np.arange(self.ns + 1)), shape=(3 * self.ns, 3 * self.ns))
        self.W = W
        self._b = b.ravel()
        H = (self.E.T @ blocks @ self.E).tocsr()
        H.eliminate_zeros()
        self.info.H = H

    def value(self, x: NDArray) -> float:
        """``f_fit`` at ``x`` (n*3,) for the current Parameters (numpy)."""
        return float(x @ (self.info.H @ x) + self.info.linear() @ x + self.info.constant())

    @property
    def H(self) -> sp.csr_matrix:
        """Current Hessian ``Eᵀ blockdiag(W_v) E``, shape (n*3, n*3)."""
        return self.info.H
