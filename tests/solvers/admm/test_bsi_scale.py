"""bsi's written scale: the one the loop's per-element judgement finds least violated."""

import numpy as np

from singval.solvers.admm.scalars import bsi_loop_scale


def loop_violation(smax, smin, k, s):
    """The loop's measure (iterate.points.breaks_bounds): each entry of σmax_j <= k s and σmin_j >= s / k
    against that element's σmax, the worst of both."""
    return max(np.max((smax - k * s) / smax), np.max((s / k - smin) / smax))


def test_the_scale_minimises_the_loops_violation_over_a_grid():
    rng = np.random.default_rng(3)
    for _ in range(5):
        smin = rng.uniform(0.5, 1.0, 200)
        smax = smin * rng.uniform(1.0, 2.5, 200)
        k = 1.5
        s = bsi_loop_scale(smax, smin, k)
        grid = np.linspace(0.2, 3.0, 20_001)
        best = min(loop_violation(smax, smin, k, g) for g in grid)
        assert loop_violation(smax, smin, k, s) <= best + 1e-9
        # not the geometric-mean scale in general: the lower side is measured against σmax, so it is cheaper
        gm = np.sqrt(smax.max() * smin.min())
        assert loop_violation(smax, smin, k, s) <= loop_violation(smax, smin, k, gm) + 1e-12
