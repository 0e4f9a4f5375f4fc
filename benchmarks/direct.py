"""The bcd deformation problem of one re-anchoring iteration, assembled by hand for SCS / Clarabel.

This is the floor the CVXPY path is measured against in ``bench_core.py``:
unknowns ``z = [x (n·d), t (m), s (m)]``, objective ``xᵀHx - 2 gᵀx`` (ARAP with
the anchors' rotations), ``x_h = targets`` (handles), ``C s - t >= 0``, the
σmax LMIs ``[[t I, A],[Aᵀ, t I]] ⪰ 0`` and the anchored σmin LMIs
``sym(Rᵀ A) - s I ⪰ 0``, with ``A = D x``. Benchmark-only code.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from singval.atoms.lmi import anchored_product_op, scaled_identity_op, sigma_max_lmi_ops


def svec_op(n: int, m: int, kind: str) -> sp.csr_matrix:
    """Row-major-flattened symmetric blocks (m·n²) -> stacked scaled triangles (m·n(n+1)/2).

    ``kind="scs"``: lower triangle by columns; ``kind="clarabel"``: upper triangle by
    columns. Off-diagonal entries are scaled by √2 and symmetrised.
    """
    rows, cols, vals = [], [], []
    r = 0
    for c in range(n):
        rng = range(c, n) if kind == "scs" else range(0, c + 1)
        for i in rng:
            if i == c:
                rows.append(r)
                cols.append(i * n + c)
                vals.append(1.0)
            else:
                for a, b in ((i, c), (c, i)):
                    rows.append(r)
                    cols.append(a * n + b)
                    vals.append(np.sqrt(2) / 2)
            r += 1
    S = sp.csr_matrix((vals, (rows, cols)), shape=(r, n * n))
    return sp.block_diag([S] * m, format="csr") if m > 1 else S


class DirectBcd:
    """Hand-assembled conic data for one bcd/ARAP solve; anchors enter only the σmin rows."""

    def __init__(self, D, volumes, d, handles_cols, targets, C):
        self.D = D.tocsr()
        self.m = len(volumes)
        self.d = d
        self.N = D.shape[1]
        w = np.repeat(volumes, d * d)
        self.w = w
        self.H = (self.D.T @ sp.diags(w) @ self.D).tocsr()
        self.handles_cols = np.asarray(handles_cols)
        self.targets = np.asarray(targets, dtype=float).ravel()
        self.C = C
        m, N = self.m, self.N
        self.nz = N + 2 * m
        k = len(self.handles_cols)
        self.zero = sp.csr_matrix((np.ones(k), (np.arange(k), self.handles_cols)), shape=(k, self.nz))
        # C s - t >= 0  <=>  slack = b - A z with A z = t - C s, b = 0
        self.lin = sp.hstack([sp.csr_matrix((m, N)), sp.eye(m), -C * sp.eye(m)]).tocsr()
        P6, Q6 = sigma_max_lmi_ops(m, d)
        self._max_block = sp.hstack([P6 @ self.D, Q6, sp.csr_matrix((P6.shape[0], m))]).tocsr()
        self._Q3 = scaled_identity_op(m, d)

    def data(self, R: np.ndarray, kind: str, objective_scale: float = 1.0):
        """(P, q, A, b, cone sizes) for anchors ``R`` (m, d, d); svec layout of ``kind``.

        ``objective_scale`` multiplies the objective (the same factor singval uses for SCS).
        """
        t0 = time.perf_counter()
        m, d = self.m, self.d
        S6 = svec_op(2 * d, m, kind)
        S3 = svec_op(d, m, kind)
        L = anchored_product_op(R) @ self.D
        min_block = sp.hstack([L, sp.csr_matrix((L.shape[0], m)), -self._Q3]).tocsr()
        A = sp.vstack([self.zero, self.lin, -(S6 @ self._max_block), -(S3 @ min_block)]).tocsc()
        b = np.concatenate([self.targets, np.zeros(A.shape[0] - len(self.targets))])
        g = self.D.T @ (self.w * R.ravel())
        q = objective_scale * np.concatenate([-2 * g, np.zeros(2 * m)])
        P = objective_scale * sp.block_diag([2 * self.H, sp.csr_matrix((2 * m, 2 * m))], format="csc")
        cones = {"z": len(self.targets), "l": m, "s": [2 * d] * m + [d] * m}
        return P, q, A, b, cones, time.perf_counter() - t0

    def x_of(self, z: np.ndarray) -> np.ndarray:
        return z[: self.N]


def solve_scs(P, q, A, b, cones, opts, warm=None):
    import scs

    data = {"P": sp.triu(P, format="csc"), "A": A, "b": b, "c": q}
    t0 = time.perf_counter()
    solver = scs.SCS(data, {"z": cones["z"], "l": cones["l"], "s": cones["s"]}, verbose=False, **opts)
    t1 = time.perf_counter()
    sol = solver.solve(warm_start=True, x=warm["x"], y=warm["y"], s=warm["s"]) if warm is not None else solver.solve()
    t2 = time.perf_counter()
    return sol, t1 - t0, t2 - t1, sol["info"]["iter"], sol["info"]["status"]


def solve_clarabel(P, q, A, b, cones, opts):
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    for k, v in opts.items():
        setattr(settings, k, v)
    cl = [clarabel.ZeroConeT(cones["z"]), clarabel.NonnegativeConeT(cones["l"])]
    cl += [clarabel.PSDTriangleConeT(n) for n in cones["s"]]
    t0 = time.perf_counter()
    solver = clarabel.DefaultSolver(sp.triu(P, format="csc"), q, A, b, cl, settings)
    t1 = time.perf_counter()
    sol = solver.solve()
    t2 = time.perf_counter()
    return {"x": np.asarray(sol.x)}, t1 - t0, t2 - t1, sol.iterations, str(sol.status)
