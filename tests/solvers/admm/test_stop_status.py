"""SINGVAL_ADMM's status is honest: "optimal" only for a map that meets the bound by SVD."""

from singval.apps.deformation import deform
from singval.mesh import bar
from singval.solvers.admm import solver as admm_solver

from .test_inexact import K, bend, distortion


def test_optimal_only_when_the_map_meets_the_bound(monkeypatch):
    """With no margin and certify_tol 0 some solves end their three tightenings with the map a few 1e-6 over
    bcd(1.3) (measured 3.8e-6 and 1.0e-5 on this bar): those are optimal_inaccurate (they were reported
    optimal), every optimal one meets the bound by an independent numpy SVD of D x, and the loop still ends
    certified (it judges the inaccurate maps itself). ``margin_max`` 0: the margin may not widen."""
    seen = []
    real = admm_solver.AdmmSolver._finish

    def spy(self, run, status, it, t0):
        out = real(self, run, status, it, t0)
        seen.append((out["status"], run.tightened, *distortion(self.D, run.x)))
        return out

    monkeypatch.setattr(admm_solver.AdmmSolver, "_finish", spy)
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=K, init="aaap", solver="SINGVAL_ADMM",
                 max_iters=8, tol=0.0, solver_options={"margin": 0.0, "certify_tol": 0.0, "margin_max": 0.0})
    assert seen
    for status, tightened, dist, flips in seen:
        if status == "optimal":
            assert flips == 0 and dist <= K
        else:
            assert status == "optimal_inaccurate" and tightened == 3 and dist > K
    assert any(s == "optimal_inaccurate" for s, *_ in seen) and any(s == "optimal" for s, *_ in seen)
    assert res.status == "certified" and res.certificate.distortion.max() <= K * (1 + 1e-4)


def test_a_failed_check_widens_the_margin_before_the_tolerance(monkeypatch):
    """The same solves with the margin allowed to widen (to 4e-3): a map over the bound at the residual
    tolerance widens the working bound's margin first, so every solve ends optimal with the map within
    bcd(1.3) by an independent numpy SVD, no tolerance tightened three times, and the margin kept between
    solves (it never shrinks) and at most ``margin_max``."""
    seen = []
    real = admm_solver.AdmmSolver._finish

    def spy(self, run, status, it, t0):
        out = real(self, run, status, it, t0)
        seen.append((out["status"], run.tightened, self.margin, *distortion(self.D, run.x)))
        return out

    monkeypatch.setattr(admm_solver.AdmmSolver, "_finish", spy)
    V, T = bar(5, 2, 2)
    res = deform(V, T, bend(V), energy="arap", constraint="bcd", k=K, init="aaap", solver="SINGVAL_ADMM",
                 max_iters=8, tol=0.0, solver_options={"margin": 0.0, "certify_tol": 0.0, "margin_max": 4e-3})
    assert seen
    margins = [m for _, _, m, *_ in seen]
    assert margins[-1] > 0.0 and max(margins) <= 4e-3  # it widened, within its cap
    assert all(b >= a for a, b in zip(margins, margins[1:], strict=False))
    for status, tightened, _, dist, flips in seen:
        assert status == "optimal" and tightened < 3 and flips == 0 and dist <= K
    assert res.status == "certified" and res.certificate.distortion.max() <= K * (1 + 1e-4)
