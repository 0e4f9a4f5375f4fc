"""``import singval`` is lazy (PEP 562): the config layer, ``singval --help``, ``validate`` and bad input given
to ``run``/``batch``/``compare`` do not import CVXPY (nor scipy, pyvista); the public names still resolve to
the objects of their modules, and ``problem.solve(method="singval")`` is registered whichever of singval and
CVXPY is imported first.

Each check runs in a fresh interpreter (``sys.modules`` of this test process already holds everything).
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

import pytest

import singval

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "bar_arap_bcd.yaml"
HEAVY = ("cvxpy", "scipy", "scipy.stats", "pyvista")
MODELS = "singval.config.models"  # pydantic models of the configs: built only when a config is validated

#: prints the exit code of the singval CLI on ARGS and which of HEAVY are imported afterwards
_CLI = f"""
import json, sys
from singval.cli import main
code = main(sys.argv[1:])
print(json.dumps({{"code": code, "heavy": [m for m in {HEAVY + (MODELS,)!r} if m in sys.modules]}}))
"""


def _python(code: str, *args: str) -> dict:
    r = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


def _bomb(path: Path) -> Path:
    """The 9-level alias bomb of issue 18: nine aliases to the previous level, nine times, then ``app:``."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 10)]
    path.write_text("\n".join(lines + ["app: deformation"]) + "\n")
    return path


def test_config_layer_loads_a_config_without_cvxpy():
    out = _python(f"""
import json, sys
import singval
from singval.config import load_config
cfg = load_config({str(CONFIG)!r}, overrides=["constraints.0.k=3"])
print(json.dumps({{"app": cfg.app, "k": cfg.constraints[0].k, "heavy": [m for m in {HEAVY!r} if m in sys.modules]}}))
""")
    assert out == {"app": "deformation", "k": 3, "heavy": []}


@pytest.mark.parametrize("args", [["--help"], ["validate", str(CONFIG)], ["view", "--help"]])
def test_cli_help_and_validate_do_not_import_cvxpy(args):
    assert _python(_CLI, *args) == {"code": 0, "heavy": [MODELS] if args[0] == "validate" else []}


@pytest.mark.parametrize("command", ["validate", "run", "batch", "compare"])
def test_alias_bomb_is_refused_before_the_maths_and_the_models_are_imported(tmp_path, command):
    bomb = _bomb(tmp_path / "bomb.yaml")
    args = [command, str(bomb)] + ([] if command == "validate" else ["--out", str(tmp_path / "out")])
    if command == "compare":
        args += ["--solvers", "SCS"]  # named solvers are probed (CVXPY) only after the config is read
    assert _python(_CLI, *args) == {"code": 2, "heavy": []}
    assert not (tmp_path / "out").exists()


def test_public_names_resolve_to_their_modules_objects():
    from singval import atoms, errors, iterate, metrics, rotations, view

    modules = {"singval.atoms": atoms, "singval.iterate": iterate, "singval.metrics": metrics,
               "singval.rotations": rotations, "singval.view": view}
    for name, module in singval._LAZY.items():
        expected = errors if name == "errors" else getattr(modules[module], name)
        assert getattr(singval, name) is expected, name
    assert set(singval.__all__) - {"__version__"} == set(singval._LAZY)
    assert set(singval.__all__) <= set(dir(singval))
    with pytest.raises(AttributeError, match="no attribute 'not_a_name'"):
        singval.not_a_name  # noqa: B018


def test_type_checking_imports_match_the_lazy_table():
    """What type checkers and griffe read (the ``if TYPE_CHECKING:`` imports) is what ``__getattr__`` loads."""
    tree = ast.parse((ROOT / "singval" / "__init__.py").read_text(encoding="utf-8"))
    block = next(n for n in tree.body if isinstance(n, ast.If) and getattr(n.test, "id", None) == "TYPE_CHECKING")
    seen = {}
    for node in block.body:
        assert isinstance(node, ast.ImportFrom)
        for alias in node.names:
            seen[alias.name] = node.module if node.module != "singval" else f"singval.{alias.name}"
    assert seen == singval._LAZY


@pytest.mark.parametrize("order", ["singval first", "cvxpy first"])
def test_solve_method_is_registered_in_either_import_order(order):
    first, second = ("singval", "cvxpy") if order == "singval first" else ("cvxpy", "singval")
    out = _python(f"""
import json, sys
import {first}
import {second}
import cvxpy as cp
import numpy as np
x = cp.Variable(2)
prob = cp.Problem(cp.Minimize(cp.sum_squares(x - np.array([1.0, -2.0]))))
value = prob.solve(method="singval", solver="CLARABEL")
print(json.dumps({{"value": value, "x": x.value.tolist(), "has_result": hasattr(prob, "singval_result"),
                  "loader": type(cp.__loader__).__name__, "spec_loader": type(cp.__spec__.loader).__name__,
                  "hooks": [type(f).__name__ for f in sys.meta_path if type(f).__module__ == "singval.solve_method"]}}))
""")
    assert out["value"] == pytest.approx(0.0, abs=1e-6)
    np_x = out["x"]
    assert np_x == pytest.approx([1.0, -2.0], abs=1e-4)
    assert out["has_result"]
    # CVXPY keeps its own loader, and the one-shot hook has left sys.meta_path
    assert out["loader"] == out["spec_loader"] == "SourceFileLoader"
    assert out["hooks"] == []
