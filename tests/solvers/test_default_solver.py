"""default_solver follows the measured crossover (singval.solvers.registry, decision 12)."""

import cvxpy as cp
import pytest

import singval as sv
from singval.constraints import bcd, positions
from singval.energies import arap
from singval.maps import SimplicialMap
from singval.mesh import bar
from singval.solvers import default_solver
from singval.solvers.registry import DEFAULT_ADMM_MIN_CONES, DEFAULT_CLARABEL_MAX_CONES, usable_solvers


@pytest.mark.skipif(not {"CLARABEL", "SCS"} <= set(usable_solvers()), reason="needs Clarabel and SCS")
def test_crossover_by_size_and_structure():
    assert default_solver(DEFAULT_ADMM_MIN_CONES - 1, admm_ok=True) == "CLARABEL"
    assert default_solver(DEFAULT_ADMM_MIN_CONES, admm_ok=True) == "SINGVAL_ADMM"
    assert default_solver(2 * 2784, admm_ok=True) == "SINGVAL_ADMM"  # the Figure 2 bar, bcd
    assert default_solver(2 * 2784, admm_ok=False) == "CLARABEL"
    assert default_solver(DEFAULT_CLARABEL_MAX_CONES + 1, admm_ok=False) == "SCS"


def test_a_bcd_bar_above_the_crossover_is_solved_by_the_admm_and_certified():
    V, T = bar(16, 5, 5)  # 1,440 tets: 2,880 σ-matrices
    f = SimplicialMap(V, T)
    ends = [i for i, v in enumerate(V) if v[0] in (V[:, 0].min(), V[:, 0].max())]
    tgt = V[ends] + [[0.0, 0.0, 0.0] if V[i, 0] == V[:, 0].min() else [0.0, 2.0, 0.0] for i in ends]
    prob = cp.Problem(cp.Minimize(arap(f)), bcd(f, 2.0) + positions(f, ends, tgt))
    res = sv.solve(prob, max_iters=2)
    assert res.solver == "SINGVAL_ADMM"
    cert = sv.certify(f.differentials(), distortion=2.0, orientation=True)
    assert cert.ok and cert.distortion.max() <= 2.0 * (1 + 1e-4)
