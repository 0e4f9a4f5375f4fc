"""Safeguarded Anderson acceleration (singval.solvers.admm.accel), alone and inside SINGVAL_ADMM."""

import numpy as np
import pytest

from singval.apps.deformation import deform
from singval.apps.handles import Handle, select_vertices
from singval.mesh import bar
from singval.solvers.admm import accel
from singval.solvers.admm.accel import Anderson


def run(G, s0, window, n_it):
    """Drive ``acc`` on ``G``; return the accelerator and per step (input, residual, was rejected, next)."""
    acc = Anderson(window, np.ones(s0.size))
    s, steps = s0, []
    for _ in range(n_it):
        before = acc.rejected
        nxt, r = acc.step(s, G(s))
        steps.append((s, r, acc.rejected > before, nxt))
        s = nxt
    return acc, steps


def test_anderson_finds_the_fixed_point_of_a_slow_linear_contraction():
    rng = np.random.default_rng(0)
    n = 20
    Q = np.linalg.qr(rng.standard_normal((n, n)))[0]
    M = Q @ np.diag(np.linspace(0.5, 0.99, n)) @ Q.T
    b = rng.standard_normal(n)
    fixed = np.linalg.solve(np.eye(n) - M, b)
    acc, steps = run(lambda s: M @ s + b, np.zeros(n), 5, 60)
    assert np.abs(steps[-1][3] - fixed).max() <= 1e-5 * np.abs(fixed).max()
    plain = np.zeros(n)
    for _ in range(60):
        plain = M @ plain + b
    assert np.abs(plain - fixed).max() >= 1e-2 * np.abs(fixed).max()  # 60 plain steps are far from it


def douglas_rachford():
    """DR for a point in (unit ball) ∩ (box [0.1, 2]^n): a firmly nonexpansive, non-smooth map."""
    def ball(s):
        return s / max(1.0, float(np.linalg.norm(s)))

    def G(s):
        p = ball(s)
        return s + np.clip(2 * p - s, 0.1, 2.0) - p
    return G, ball


@pytest.mark.parametrize("window", [3, 5])
def test_the_safeguard_keeps_only_points_the_plain_iteration_would_keep(window):
    G, ball = douglas_rachford()
    s0 = 3 * np.random.default_rng(0).standard_normal(20)
    acc, steps = run(G, s0, window, 100)
    assert acc.rejected > 0 and acc.accepted > 0  # this case triggers the safeguard
    kept, last_kept = [], None
    for s, r, rejected, nxt in steps:
        if rejected:
            # the next input is the plain image of the last kept point, exactly
            np.testing.assert_array_equal(nxt, G(last_kept))
        else:
            kept.append(r)
            last_kept = s
    # the plain DR iteration's residual never increases; neither does that of the kept points
    assert all(b <= a * (1 + 1e-12) for a, b in zip(kept, kept[1:], strict=False))
    p = ball(steps[-1][3])
    assert np.linalg.norm(p) <= 1 + 1e-9 and p.min() >= 0.1 - 1e-6  # a point of the intersection


def bend(V):
    lo = select_vertices(V, box=((None, None, None), (V[:, 0].min(), None, None)))
    hi = select_vertices(V, box=((V[:, 0].max(), None, None), (None, None, None)))
    return [Handle(lo, V[lo]), Handle(hi, V[hi] + [0.0, 1.5, 0.0])]


def test_admm_with_wild_proposals_still_matches_the_plain_iteration(monkeypatch):
    """Proposals pushed 30× further out are rejected; the result is the plain ADMM's, certified."""
    V, T = bar(5, 2, 2)
    args = dict(energy="arap", constraint="bcd", k=1.3, init="aaap", solver="SINGVAL_ADMM", max_iters=8, tol=0.0)
    plain = deform(V, T, bend(V), solver_options={"anderson": 0}, **args)
    counts = {"rejected": 0, "proposed": 0}
    step = accel.Anderson.step

    def wild(self, s, g):
        before = self.rejected
        nxt, r = step(self, s, g)
        counts["rejected"] += self.rejected - before
        if self.proposed:
            counts["proposed"] += 1
            return g + 30.0 * (nxt - g), r
        return nxt, r

    monkeypatch.setattr(accel.Anderson, "step", wild)
    ours = deform(V, T, bend(V), solver_options={"anderson": 5}, **args)
    assert counts["proposed"] > 0 and counts["rejected"] > 0
    assert ours.status == "certified" and plain.status == "certified"
    assert ours.certificate.distortion.max() <= 1.3 * (1 + 2e-5)
    assert ours.certificate.flips == 0
    assert ours.objective == pytest.approx(plain.objective, rel=1e-4)
