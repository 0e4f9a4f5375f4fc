"""Inexact solves inside the re-anchoring loop (AdmmOptions.inexact): what an early stop may accept."""

import numpy as np
import pytest

from singval.apps.deformation import deform
from singval.apps.handles import Handle, select_vertices
from singval.mesh import bar
from singval.solvers.admm import solver as admm_solver

K = 1.3


def bend(V):
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)))
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)))
    return [Handle(lo, V[lo]), Handle(hi, V[hi] + [0.0, 1.5, 0.0])]


def arap_energy(D, vol, x, R):
    """ARAP written out independently: Σ_j vol_j ||A_j - R_j||² (volumes normalised to sum 1)."""
    A = (D @ x).reshape(-1, 3, 3)
    return float(np.sum(vol * np.sum((A - R) ** 2, axis=(1, 2))))


def distortion(D, x):
    A = (D @ x).reshape(-1, 3, 3)
    s = np.linalg.svd(A, compute_uv=False)
    return float(np.max(s[:, 0] / s[:, -1])), int(np.sum(np.linalg.det(A) <= 0))


def run(monkeypatch, max_iters=15, **opts):
    """deform() on the 5×2×2 bar with the given ADMM options; every offer the solver judged, with its map."""
    offers = []
    real = admm_solver.AdmmSolver._offer

    def spy(self, run, it):
        before, f0 = run.next_offer, run.f0
        taken = real(self, run, it)
        if run.next_offer != before:  # an offer was made at this check
            x = run.x.copy()
            offers.append(dict(taken=taken, x=x, f0=f0, D=self.D, f=self._energy(run, x),
                               f_indep=arap_energy(self.D, self.fmap.volumes, x, run.R)))
        return taken

    monkeypatch.setattr(admm_solver.AdmmSolver, "_offer", spy)
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=K, init="aaap", solver="SINGVAL_ADMM",
                 max_iters=max_iters, tol=0.0, solver_options=opts)
    return res, offers


def test_an_inexact_stop_takes_only_certified_maps_that_lower_the_objective(monkeypatch):
    res, offers = run(monkeypatch, inexact=True, inexact_every=5, inexact_decrease=1e-4)
    taken = [o for o in offers if o["taken"]]
    declined = [o for o in offers if not o["taken"]]
    assert taken and declined  # the rule had both kinds of maps to judge
    for o in offers:
        assert o["f"] == pytest.approx(o["f_indep"], rel=1e-10, abs=1e-14)
        dist, flips = distortion(o["D"], o["x"])
        meets = flips == 0 and dist <= K * (1 + 2e-5)
        lowers = o["f"] <= o["f0"] - 1e-4 * max(1.0, abs(o["f0"]))
        assert o["taken"] == (meets and lowers)
    # some declined maps lowered the objective but broke the bound: the plain stop would not take them either
    assert any(not (distortion(o["D"], o["x"])[1] == 0 and distortion(o["D"], o["x"])[0] <= K * (1 + 2e-5))
               for o in declined)
    assert res.status == "certified" and res.certificate.flips == 0
    assert res.certificate.distortion.max() <= K * (1 + 2e-5)


def test_the_loop_with_inexact_steps_ends_where_clarabel_does(monkeypatch):
    """Inexact steps move less per re-anchoring; given the iterations, the loop ends at Clarabel's objective."""
    res, offers = run(monkeypatch, max_iters=40, inexact=True, inexact_every=5)
    assert any(o["taken"] for o in offers)
    V, T = bar(5, 2, 2)
    ref = deform(V, T, bend(V), energy="arap", constraint="bcd", k=K, init="aaap", solver="CLARABEL", max_iters=40,
                 tol=0.0)
    assert res.status == "certified" and res.certificate.distortion.max() <= K * (1 + 2e-5)
    assert res.objective == pytest.approx(ref.objective, rel=1e-4)


def test_small_problems_solve_exactly_by_default(monkeypatch):
    _, offers = run(monkeypatch)
    assert offers == []  # below INEXACT_MIN_ELEMENTS nothing is offered


def test_the_presets_never_let_the_loop_stop_on_an_inexact_step():
    """An inexact stop needs a decrease of inexact_decrease · max(1, |f|); the loop stops on a decrease of at most
    tol · max(1, |f|): so each preset's inexact_decrease must be above its loop tolerance."""
    from singval.solvers.presets import LOOP_TOL, preset_options

    for preset, tol in LOOP_TOL["SINGVAL_ADMM"].items():
        assert preset_options("SINGVAL_ADMM", preset)["inexact_decrease"] > tol, preset


def test_exact_solves_after_the_stall_balance_rho_again(monkeypatch):
    """Inexact mode holds ρ fixed (no balancing); once its margin has stalled to the exact one, every later solve
    is exact and balances ρ again. The loop still ends certified at Clarabel's objective."""
    seen = []
    real = admm_solver.AdmmSolver._finish

    def spy(self, run, status, it, t0):
        seen.append((self._m_in, self.margin, self.adapt))
        return real(self, run, status, it, t0)

    monkeypatch.setattr(admm_solver.AdmmSolver, "_finish", spy)
    res, _ = run(monkeypatch, max_iters=40, inexact=True, inexact_every=5)
    stalled = [adapt for m_in, margin, adapt in seen if m_in is not None and m_in <= margin]
    early = [adapt for m_in, margin, adapt in seen if m_in is not None and m_in > margin]
    assert stalled and early  # both phases happened in this run
    assert all(a == 0 for a in early) and all(a == admm_solver.AdmmOptions().adapt_every for a in stalled)
    V, T = bar(5, 2, 2)
    ref = deform(V, T, bend(V), energy="arap", constraint="bcd", k=K, init="aaap", solver="CLARABEL", max_iters=40,
                 tol=0.0)
    assert res.status == "certified" and res.certificate.distortion.max() <= K * (1 + 2e-5)
    assert res.objective == pytest.approx(ref.objective, rel=1e-4)
