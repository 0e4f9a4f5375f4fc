import pytest

from singval.errors import SolverError
from singval.solvers import default_solver, get_backend, preset_options, unusable_solvers, usable_solvers
from singval.solvers.presets import loop_tolerance


def test_scs_and_clarabel_are_usable_and_versioned():
    usable = usable_solvers()
    assert "SCS" in usable and "CLARABEL" in usable
    import clarabel
    import scs

    assert get_backend("scs").version() == scs.__version__
    assert get_backend("Clarabel").version() == clarabel.__version__


def test_unusable_solvers_are_not_listed_as_usable():
    assert not set(unusable_solvers()) & set(usable_solvers())


def test_unknown_solver_lists_usable_ones():
    with pytest.raises(SolverError) as info:
        get_backend("GUROBI_XYZ")
    assert "SCS" in str(info.value) and "CLARABEL" in str(info.value)


def test_presets_map_to_solver_options():
    assert preset_options("SCS", "high")["eps_abs"] < preset_options("SCS", "default")["eps_abs"]
    assert preset_options("CLARABEL", "low")["tol_gap_rel"] > preset_options("CLARABEL", "default")["tol_gap_rel"]
    assert preset_options("UNKNOWN", "default") == {}
    assert loop_tolerance("SCS", "low") > loop_tolerance("CLARABEL", "low")
    with pytest.raises(SolverError):
        preset_options("SCS", "extreme")


def test_default_solver_by_size():
    assert default_solver(10) == "CLARABEL"
    assert default_solver(10**6) == "SCS"
