"""The ADMM's x-update solve: ``M_ff y = b`` on the free entries, factorised once per ρ.

``M = Q + ρ n_c DᵀWD`` is symmetric positive definite on the free entries. For singval's
isotropic energies it does not couple coordinates, and when the handles fix whole vertices the
three coordinate blocks are the same matrix: then one factor of the ``(n_free, n_free)`` vertex
block solves all ``d`` coordinates as a multi-right-hand-side solve.

Factorisation libraries, picked by ``method`` (``"auto"``: the first one installed, in this order):

* ``"cholespy"`` — sparse Cholesky (``cholespy`` wheel, BSD; the ``fast`` extra). Measured at the
  bcd bar's 30k / 60k tets (vertex block 5.8k / 11.7k): 1.8 / 11.8 ms per 3-column solve, against
  17 / 65 ms for three SuperLU solves (load 10 on 2 cores, one run; decision 12).
* ``"superlu"`` — scipy's SuperLU in symmetric mode (``MMD_AT_PLUS_A``, no pivoting), always there:
  6.4 / 15.5 ms per 3-column solve.

(CHOLMOD through scikit-sparse has no wheel and needs the system SuiteSparse; Pardiso through
pypardiso was slower than SuperLU here: 49 / 241 ms, it re-hashes the matrix on every solve.)
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from numpy.typing import NDArray

from singval.errors import SolverError

__all__ = ["METHODS", "FreeSolve", "available_methods", "resolve_method"]

Array = NDArray[np.float64]

#: Known factorisation libraries, fastest first (measured, see the module docstring).
METHODS = ("cholespy", "superlu")


def _has_cholespy() -> bool:
    try:
        import cholespy  # noqa: F401
    except ImportError:
        return False
    return True


def available_methods() -> list[str]:
    """The methods of :data:`METHODS` usable here, fastest first."""
    return [m for m in METHODS if m != "cholespy" or _has_cholespy()]


class _SuperLU:
    """Symmetric-mode SuperLU of an SPD matrix (no pivoting, minimum degree on ``A + Aᵀ``)."""

    name = "superlu"

    def __init__(self, A: sp.csc_matrix) -> None:
        self.lu = spla.splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                            options={"SymmetricMode": True})

    def solve(self, B: Array) -> Array:
        return np.asarray(self.lu.solve(B), dtype=np.float64)


class _Cholespy:
    """``cholespy.CholeskySolverD`` (CPU) of an SPD matrix."""

    name = "cholespy"

    def __init__(self, A: sp.csc_matrix) -> None:
        from cholespy import CholeskySolverD, MatrixType

        C = A.tocoo()
        self.n = A.shape[0]
        self.ch = CholeskySolverD(self.n, C.row.astype(np.int32), C.col.astype(np.int32),
                                  np.ascontiguousarray(C.data, dtype=np.float64), MatrixType.COO)

    def solve(self, B: Array) -> Array:
        B = np.ascontiguousarray(B, dtype=np.float64)
        X = np.empty_like(B)
        self.ch.solve(B, X)
        return X


def _same(A: sp.csr_matrix, B: sp.csr_matrix) -> bool:
    """Equal sparse matrices up to rounding (1e-14 of the largest entry)."""
    diff = abs(A - B)
    return diff.nnz == 0 or float(diff.max()) <= 1e-14 * float(abs(B).max())


def _factor(A: sp.csc_matrix, method: str) -> _SuperLU | _Cholespy | None:
    if A.shape[0] == 0:
        return None
    return _Cholespy(A) if method == "cholespy" else _SuperLU(A)


def resolve_method(method: str) -> str:
    """``"auto"`` → the fastest installed; a named one must be installed (else :class:`SolverError`)."""
    usable = available_methods()
    if method == "auto":
        return usable[0]
    if method not in METHODS:
        raise SolverError(f"SINGVAL_ADMM: unknown linsolve {method!r}; known: auto, {', '.join(METHODS)}.",
                          solver="SINGVAL_ADMM")
    if method not in usable:
        raise SolverError(f"SINGVAL_ADMM: linsolve {method!r} is not installed (pip install 'singval[fast]').",
                          solver="SINGVAL_ADMM")
    return method


class FreeSolve:
    """Solve ``M_ff y = b`` for the free entries ``free`` of an ``(N, N)`` SPD ``M`` (``N = n d``).

    Parameters
    ----------
    M : scipy.sparse matrix, shape (N, N)
    free : ndarray of int, shape (n_free,)
        Free entries of ``x`` (row-major ``(n, d)`` layout: entry ``i`` is coordinate ``i % d``).
    d : int
    method : str
        ``"auto"`` or one of :data:`METHODS`.
    """

    def __init__(self, M: sp.spmatrix, free: NDArray[np.int64], d: int, method: str = "auto") -> None:
        self.method = resolve_method(method)
        self.free = free
        Mff = sp.csr_matrix(M)[free][:, free].tocsc()
        coord = free % d
        cross = Mff.tocoo()
        self.separable = bool(np.all(coord[cross.row] == coord[cross.col]))
        self.shared = False
        if not self.separable:
            self.whole = _factor(Mff, self.method)
            return
        self.sels = [np.flatnonzero(coord == a) for a in range(d)]
        blocks = [Mff[s][:, s].tocsr() for s in self.sels]
        self.shared = all(s.size == self.sels[0].size for s in self.sels) and all(
            np.array_equal(free[s] // d, free[self.sels[0]] // d) and _same(b, blocks[0])
            for s, b in zip(self.sels[1:], blocks[1:], strict=True))
        # whole vertices free, in order: the (n_free / d, d) reshape of b is the right-hand side
        self.interleaved = self.shared and all(np.array_equal(s, np.arange(a, free.size, d))
                                               for a, s in enumerate(self.sels))
        if self.shared:
            self.one = _factor(blocks[0].tocsc(), self.method)
        else:
            self.parts = [_factor(b.tocsc(), self.method) for b in blocks]

    def solve(self, b: Array) -> Array:
        """``y`` with ``M_ff y = b``; ``b`` of shape (n_free,)."""
        if not self.separable:
            return self.whole.solve(b) if self.whole is not None else b.copy()
        if self.shared:
            if self.one is None:
                return b.copy()
            if self.interleaved:
                return self.one.solve(b.reshape(-1, len(self.sels))).ravel()
            B = np.column_stack([b[s] for s in self.sels])
            Y = self.one.solve(B)
            out = np.empty_like(b)
            for a, s in enumerate(self.sels):
                out[s] = Y[:, a]
            return out
        out = np.empty_like(b)
        for s, f in zip(self.sels, self.parts, strict=True):
            if f is not None:
                out[s] = f.solve(b[s])
        return out
