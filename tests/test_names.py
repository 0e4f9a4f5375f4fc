"""singval.names: the shared StrEnum names equal the tables and strings the code actually uses."""

from __future__ import annotations

import ast
import json
from pathlib import Path

import cvxpy.settings as cps

from singval import names
from singval.names import (
    Constraint,
    Energy,
    IcpDeformation,
    IcpMethod,
    IcpSource,
    LoopStatus,
    ParamSample,
    Phase1Mode,
    Preset,
    RunStatus,
    SolveStatus,
    values,
)


def test_members_are_their_strings():
    assert Energy.ARAP == "arap" and f"{Energy.L1CM}" == "l1cm" and str(RunStatus.CERTIFIED) == "certified"
    assert json.dumps({"s": LoopStatus.MAX_ITERS}) == '{"s": "max_iters"}'
    assert {"converged": 1}[LoopStatus.CONVERGED] == 1
    assert values(Constraint) == ("bi", "bsi", "bcd")


def test_energies_are_the_energy_table():
    from singval.energies import ENERGIES

    assert set(values(Energy)) == set(ENERGIES)


def test_solve_statuses_are_cvxpy_spellings():
    for m in SolveStatus:
        assert getattr(cps, m.name) == m.value


def test_samples_are_the_shipped_meshes():
    from singval.apps.nonrigid_icp.api import METHODS
    from singval.apps.parameterization.sources import SAMPLES, sample_path

    assert set(values(ParamSample)) == set(SAMPLES)
    for name in ParamSample:
        assert Path(sample_path(name)).is_file(), name
    assert set(values(IcpSource)) < set(SAMPLES)  # the ICP loads the same shipped surfaces
    assert set(METHODS) == set(values(IcpMethod))
    assert values(IcpDeformation) == ("bend", "twist", "random")


def test_presets_and_phase1_modes_are_the_solvers_and_loops():
    from singval.solvers.presets import PRESETS

    for solver, table in PRESETS.items():
        assert set(table) == set(values(Preset)), solver
    assert values(Phase1Mode) == ("auto", "always", "never")


def test_run_statuses_have_exit_codes():
    from singval.runs.runner import EXIT_CODES

    assert set(EXIT_CODES) == set(values(RunStatus))
    assert EXIT_CODES[RunStatus.CERTIFIED] == 0 and EXIT_CODES[RunStatus.BOUND_VIOLATED] == 3


def test_numerics_free():
    """Only the standard library: every layer (config included) may import it."""
    tree = ast.parse(Path(names.__file__).read_text())
    imported = {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    imported |= {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
    assert imported <= {"__future__", "enum"}
