"""Anderson acceleration of the ADMM's fixed-point map, with a residual safeguard.

One ADMM iteration is a map ``s -> G(s)`` on the state ``s = (Z, U, T, u)`` (the copies, the
scaled duals and the bound scalars; ``x`` and θ are functions of ``s``). The plain iteration's
fixed-point residual ``||G(s) - s||`` (in the volume-weighted norm) does not increase, the
property ADMM's convergence proof rests on. Type-II Anderson acceleration (Walker & Ni 2011;
for ADMM, Zhang, Peng, Deng 2019) proposes ``s' = G(s) - ΔG γ`` with ``γ`` the least-squares fit
of the latest residual by the last ``window`` residual differences. The safeguard keeps the
property of the plain iteration: a proposed point is kept only if its own residual is smaller
than that of the last accepted point; otherwise it is discarded, the history cleared, and the
iteration continues from the plain image ``G`` of the last accepted point.

Stopping tests and the SVD certificate are unchanged: they are evaluated on the output of a plain
ADMM iteration (``x``, ``Z``, ``U`` produced by one ``G``), whatever its input was.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["Anderson"]

Array = NDArray[np.float64]


class Anderson:
    """Safeguarded type-II Anderson acceleration of ``s -> G(s)`` on flat vectors.

    Parameters
    ----------
    window : int
        Number of residual differences kept (memory: ``2 window`` state vectors).
    sqrt_weights : ndarray, shape (n,)
        Square roots of the norm's weights per entry of the state.
    reg : float
        Tikhonov regularisation of the least-squares fit, relative to the Gram matrix's trace.

    Attributes
    ----------
    accepted, rejected : int
        Proposed points kept / discarded by the safeguard.
    """

    def __init__(self, window: int, sqrt_weights: Array, reg: float = 1e-10) -> None:
        self.window = int(window)
        self.sw = sqrt_weights
        self.reg = reg
        n = sqrt_weights.size
        self.dG = np.zeros((self.window, n))
        self.dF = np.zeros((self.window, n))
        self.gram = np.zeros((self.window, self.window))
        self.accepted = 0
        self.rejected = 0
        self.reset()

    def reset(self) -> None:
        """Forget the history (after a change of ρ, or a rejected point)."""
        self.count = 0
        self.g_prev: Array | None = None
        self.f_prev: Array | None = None
        self.r_prev = np.inf
        self.proposed = False  # the current input is an accelerated point

    def step(self, s: Array, g: Array) -> tuple[Array, float]:
        """The next input after a plain iteration mapped ``s`` to ``g = G(s)``.

        (Products by ``einsum``, not BLAS: multi-threaded BLAS on these long thin products cost 4×
        the CPU time on the shared 2-core machine, measured.)

        Parameters
        ----------
        s, g : ndarray, shape (n,)

        Returns
        -------
        next : ndarray, shape (n,)
            An accelerated point, ``g`` (no history yet), or, when the safeguard rejects ``s``,
            the plain image of the last accepted point.
        residual : float
            ``||g - s||`` in the weighted norm.
        """
        f = (g - s) * self.sw
        r = float(np.sqrt(np.einsum("i,i->", f, f)))
        if self.proposed and not r < self.r_prev:
            fallback = self.g_prev
            self.rejected += 1
            self.reset()
            assert fallback is not None
            return fallback, r
        if self.proposed:
            self.accepted += 1
        if self.f_prev is not None:
            slot = self.count % self.window
            self.dF[slot] = f - self.f_prev
            assert self.g_prev is not None
            self.dG[slot] = g - self.g_prev
            self.count += 1
            k = min(self.count, self.window)
            col = np.einsum("ij,j->i", self.dF[:k], self.dF[slot])
            self.gram[slot, :k] = col
            self.gram[:k, slot] = col
        self.g_prev, self.f_prev, self.r_prev = g, f, r
        k = min(self.count, self.window)
        if k == 0:
            self.proposed = False
            return g, r
        G = self.gram[:k, :k]
        rhs = np.einsum("ij,j->i", self.dF[:k], f)
        lam = self.reg * max(float(np.trace(G)), 1e-300)
        try:
            gamma = np.linalg.solve(G + lam * np.eye(k), rhs)
        except np.linalg.LinAlgError:
            self.proposed = False
            return g, r
        self.proposed = True
        return g - np.einsum("i,ij->j", gamma, self.dG[:k]), r
