"""The free step (AdmmOptions.free_step): the energy's unconstrained minimiser, taken only when it is feasible."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from singval.apps.deformation import deform
from singval.apps.handles import Handle, select_vertices
from singval.mesh import bar
from singval.solvers.admm import solver as admm_solver
from singval.solvers.admm.scalars import anchored_feasible


def bend(V, lift=1.5):
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)))
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)))
    return [Handle(lo, V[lo]), Handle(hi, V[hi] + [0.0, lift, 0.0])]


def arap_minimiser(D, vol, R, cols, vals):
    """argmin Σ_j vol_j ||A_j(x) - R_j||² with x[cols] = vals, by scipy (written here, not singval's)."""
    W = sp.diags(np.repeat(vol, 9))
    H = (D.T @ W @ D).tocsc()
    g = D.T @ (W @ R.ravel())
    free = np.setdiff1d(np.arange(D.shape[1]), cols)
    x = np.zeros(D.shape[1])
    x[cols] = vals
    x[free] = spla.spsolve(H[free][:, free], g[free] - H[free][:, cols] @ vals)
    return x


def main_rows(res):
    rows = [r for r in res.iterations if r.get("phase") == "main"]
    assert rows
    return rows


def run(monkeypatch, k, **opts):
    """deform() on the 5×2×2 bar (ARAP + bcd(k)); every free-step attempt with what it saw and what it did."""
    tries = []
    real = admm_solver.AdmmSolver._free_step

    def spy(self, run):
        seen = dict(R=run.R.copy(), cols=self.fixed_cols.copy(), vals=np.asarray(run.fixed_vals).copy(),
                    D=self.D, vol=self.fmap.volumes.copy(), misses=self._free_misses)
        taken = real(self, run)
        tries.append(dict(seen, taken=taken, x=run.x.copy()))
        return taken

    monkeypatch.setattr(admm_solver.AdmmSolver, "_free_step", spy)
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=k, init="aaap", solver="SINGVAL_ADMM",
                 max_iters=6, tol=0.0, solver_options=opts)
    return res, tries


def test_anchored_feasibility_is_the_elementwise_bcd_test():
    rng = np.random.default_rng(3)
    A = np.eye(3) + 0.2 * rng.standard_normal((40, 3, 3))
    A[np.linalg.det(A) < 0] *= -1.0
    U, _, Wt = np.linalg.svd(A + 0.05 * rng.standard_normal((40, 3, 3)))  # anchors near, not at, the polar
    R = U @ Wt
    R[np.linalg.det(R) < 0] *= -1.0
    lam = np.array([np.linalg.eigvalsh(0.5 * (r.T @ a + a.T @ r))[0] for r, a in zip(R, A, strict=True)])
    smax = np.array([np.linalg.svd(a, compute_uv=False)[0] for a in A])
    assert np.all(lam > 0)
    kmin = float(np.max(smax / lam))  # the smallest bcd bound these maps meet with these anchors
    assert anchored_feasible("bcd", A, R, kmin * (1 + 1e-9), 5e-5)
    assert not anchored_feasible("bcd", A, R, kmin * (1 - 1e-9), 5e-5)
    assert anchored_feasible("bsi", A, R, np.sqrt(smax.max() / lam.min()) * (1 + 1e-9), 5e-5)
    assert not anchored_feasible("bsi", A, R, np.sqrt(smax.max() / lam.min()) * (1 - 1e-9), 5e-5)
    B = A.copy()
    B[0] = np.diag([1.0, 1.0, -1.0])  # a flipped element: λmin(sym(Rᵀ B)) <= 0 for every rotation R
    assert not anchored_feasible("bcd", B, R, 1e6, 5e-5)


def test_with_a_slack_bound_each_solve_is_the_ARAP_minimiser_and_no_ADMM_iteration_runs(monkeypatch):
    res, tries = run(monkeypatch, k=10.0)
    assert len(tries) == 6 and all(t["taken"] for t in tries)
    for t in tries:
        x = arap_minimiser(t["D"], t["vol"], t["R"], t["cols"], t["vals"])
        np.testing.assert_allclose(t["x"], x, atol=1e-9 * np.abs(x).max())
    assert all(r["solver_iterations"] == 0 for r in main_rows(res))
    assert res.status == "certified" and res.certificate.distortion.max() <= 10.0
    # the plain ADMM reaches the same maps to its own tolerance
    plain, _ = run(monkeypatch, k=10.0, free_step=False)
    assert plain.objective == pytest.approx(res.objective, rel=1e-4)
    assert sum(r["solver_iterations"] for r in main_rows(plain)) > 0


def test_a_binding_bound_goes_to_the_ADMM_and_is_met(monkeypatch):
    k = 1.3
    res, tries = run(monkeypatch, k=k)
    assert len(tries) == 6 and not any(t["taken"] for t in tries)
    assert [t["misses"] for t in tries] == [0, 1, 2, 2, 2, 2]  # two misses, then not tried again
    assert res.status == "certified" and res.certificate.flips == 0
    assert res.certificate.distortion.max() <= k * (1 + 2e-5)
    assert all(r["solver_iterations"] > 0 for r in main_rows(res))
