"""The x-update's factorisation (singval.solvers.admm.linsolve) against a plain SuperLU of M_ff."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from singval.errors import SolverError
from singval.maps import SimplicialMap
from singval.mesh import bar
from singval.solvers.admm.linsolve import METHODS, FreeSolve, available_methods


def xupdate_matrix():
    """``Q + ρ n_c DᵀWD`` of an ARAP bar (Q = 2 × Dirichlet Hessian), as SINGVAL_ADMM builds it."""
    V, T = bar(6, 3, 3)
    f = SimplicialMap(V, T)
    L = f.dirichlet_hessian.tocsr()
    return (2.0 * L + 3.7 * 2 * L).tocsr(), f.n


def reference(M, free, b):
    return spla.splu(M[free][:, free].tocsc()).solve(b)


def free_sets(n):
    ends = np.arange(4)
    whole = np.setdiff1d(np.arange(3 * n), (ends[:, None] * 3 + np.arange(3)).ravel())   # shared, interleaved
    partial = np.setdiff1d(np.arange(3 * n), [0, 1, 2, 4, 8, 3 * n - 1])                    # per-coordinate blocks
    return {"whole vertices": whole, "single coordinates": partial}


@pytest.mark.parametrize("method", available_methods())
@pytest.mark.parametrize("case", ["whole vertices", "single coordinates"])
def test_free_solve_equals_superlu(method, case):
    M, n = xupdate_matrix()
    free = free_sets(n)[case]
    fs = FreeSolve(M, free, 3, method)
    assert fs.separable
    assert fs.shared == (case == "whole vertices")
    b = np.random.default_rng(1).standard_normal(free.size)
    y, ref = fs.solve(b), reference(M, free, b)
    assert np.abs(y - ref).max() <= 1e-10 * np.abs(ref).max()
    assert np.abs(M[free][:, free] @ y - b).max() <= 1e-10 * np.abs(b).max()


@pytest.mark.parametrize("method", available_methods())
def test_free_solve_of_a_coupled_matrix(method):
    M, n = xupdate_matrix()
    rng = np.random.default_rng(2)
    C = sp.random(3 * n, 3 * n, density=0.01, random_state=3)
    M = (M + 0.1 * (C @ C.T)).tocsr()  # couples coordinates: one factor of the whole block
    free = free_sets(n)["whole vertices"]
    fs = FreeSolve(M, free, 3, method)
    assert not fs.separable
    b = rng.standard_normal(free.size)
    ref = reference(M, free, b)
    assert np.abs(fs.solve(b) - ref).max() <= 1e-10 * np.abs(ref).max()


def test_unknown_or_missing_method_is_a_clear_error(monkeypatch):
    M, n = xupdate_matrix()
    with pytest.raises(SolverError, match="unknown linsolve"):
        FreeSolve(M, np.arange(3 * n), 3, "umfpack")
    import singval.solvers.admm.linsolve as ls

    monkeypatch.setattr(ls, "_has_cholespy", lambda: False)
    assert ls.available_methods() == ["superlu"]
    with pytest.raises(SolverError, match="not installed"):
        FreeSolve(M, np.arange(3 * n), 3, "cholespy")
    assert FreeSolve(M, np.arange(4, 3 * n), 3, "auto").method == "superlu"
    assert set(METHODS) == {"cholespy", "superlu"}
