"""The layers of ../shared/DESIGN.md as a test: what each layer's modules must not import.

Read from the source by AST (``tests/importgraph.py``): module-level, lazy (inside a function) and
``TYPE_CHECKING`` imports all count. The table below is DESIGN.md's "must not know about" column;
"nothing below ``apps`` imports from above it" adds ``config``, ``runs`` and ``cli`` to every layer
below ``apps``. Modules outside the table (new top-level modules) are only checked for cycles
(``tests/test_import_cycles.py``).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from importgraph import module_files  # noqa: E402

#: layers above ``apps`` (DESIGN.md: nothing below apps imports from them)
ABOVE_APPS = {"singval.config", "singval.runs", "singval.cli"}
#: the maths, which ``runs`` and ``cli`` must not know about (they go through ``apps`` and ``solvers``)
MATHS = {"cvxpy", "singval.atoms", "singval.lowering", "singval.iterate", "singval.energies",
         "singval.constraints", "singval.maps", "singval.structure"}
NUMERICS = {"numpy", "scipy", "cvxpy"} | MATHS | {"singval.rotations", "singval.solvers", "singval.mesh",
                                                  "singval.metrics", "singval.apps", "singval.viz"}

#: layer (a module or package of singval) -> what it must not import (a module and everything under it)
FORBIDDEN: dict[str, set[str]] = {
    "singval.atoms": {"singval.mesh", "singval.maps", "yaml", "singval.solvers", "singval.lowering", "singval.iterate",
                      "singval.apps", "singval.energies", "singval.constraints"} | ABOVE_APPS,
    "singval.rotations": {"cvxpy", "singval.atoms", "singval.lowering", "singval.solvers", "singval.iterate",
                          "singval.mesh", "singval.apps"} | ABOVE_APPS,
    "singval.lowering": {"singval.iterate", "singval.solvers", "singval.mesh", "singval.maps", "singval.apps",
                         "singval.energies", "singval.constraints"} | ABOVE_APPS,
    "singval.solvers": {"singval.iterate", "singval.mesh", "singval.maps", "singval.apps", "singval.energies",
                        "singval.constraints"} | ABOVE_APPS,
    "singval.iterate": {"singval.mesh", "singval.maps", "singval.apps", "singval.energies",
                        "singval.constraints"} | ABOVE_APPS,
    "singval.mesh": {"cvxpy", "singval.atoms", "singval.lowering", "singval.solvers", "singval.iterate",
                     "singval.maps", "singval.structure", "singval.energies", "singval.constraints",
                     "singval.apps"} | ABOVE_APPS,
    "singval.viz": {"cvxpy", "singval.atoms", "singval.lowering", "singval.solvers", "singval.iterate",
                    "singval.energies", "singval.constraints", "singval.apps"} | ABOVE_APPS,
    "singval.energies": {"singval.solvers", "singval.iterate", "singval.apps"} | ABOVE_APPS,
    "singval.constraints": {"singval.solvers", "singval.iterate", "singval.apps"} | ABOVE_APPS,
    "singval.metrics": {"cvxpy", "singval.atoms", "singval.lowering", "singval.solvers", "singval.iterate",
                        "singval.apps"} | ABOVE_APPS,
    "singval.maps": {"singval.solvers", "singval.iterate", "singval.apps"} | ABOVE_APPS,
    "singval.structure": {"singval.solvers", "singval.iterate", "singval.apps"} | ABOVE_APPS,
    "singval.apps": {"yaml"} | ABOVE_APPS,
    "singval.config": NUMERICS | {"singval.runs", "singval.cli"},
    "singval.runs": MATHS | {"singval.cli"},
    "singval.cli": MATHS,
    # beside runs and cli: reads run folders and results databases (sqlite3), no maths; imported by singval (sv.show)
    "singval.view": MATHS | {"singval.runs", "singval.cli", "singval.apps", "singval.solvers"},
    "singval.errors": {"singval"},  # the base of everything: imports no other singval module
    "singval.atomic": {"singval"},
    "singval.interrupts": {"singval"},  # stop requests: standard library only, every layer may call checkpoint()
    "singval.memo": {"singval"},  # numeric results remembered by content: numpy only, shared by every layer
    "singval.linalg3": {"singval"},  # numba 3×3 pieces (the ADMM kernels, the rotations): numpy and numba only
}


def _layer(module: str) -> str | None:
    for layer in sorted(FORBIDDEN, key=len, reverse=True):
        if module == layer or module.startswith(layer + "."):
            return layer
    return None


def _under(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


def _absolute_imports(module: str, path: Path) -> list[tuple[str, int]]:
    """Every imported name (``a.b`` of ``import a.b`` / ``from a.b import c``, relative ones resolved)."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out += [(f"{target}.{a.name}", node.lineno) for a in node.names]
    return out


MODULES = module_files()


def test_every_layer_of_design_md_exists():
    for layer in FORBIDDEN:
        assert any(_under(m, layer) for m in MODULES), f"{layer} (a layer of DESIGN.md) has no module"


@pytest.mark.parametrize("module", [m for m in MODULES if _layer(m) is not None])
def test_layer_imports_nothing_it_must_not_know(module):
    layer = _layer(module)
    path = MODULES[module]
    bad = []
    for name, line in _absolute_imports(module, path):
        for forbidden in FORBIDDEN[layer]:
            if _under(name, forbidden) and not _under(name, layer) and not (
                    forbidden == "singval" and _under(name, "singval.errors")):
                bad.append(f"{path.relative_to(path.parents[len(module.split('.')) - 1])}:{line} imports {name} "
                           f"(layer {layer} must not know {forbidden})")
    assert not bad, "\n".join(bad)


def test_the_checker_sees_lazy_relative_and_type_checking_imports(tmp_path):
    pkg = tmp_path / "singval" / "atoms"
    pkg.mkdir(parents=True)
    src = pkg / "x.py"
    src.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from singval.mesh import Mesh\n"
                   "def f():\n    from ..iterate import solve\n    import yaml\n")
    names = {n for n, _ in _absolute_imports("singval.atoms.x", src)}
    assert {"singval.mesh.Mesh", "singval.iterate.solve", "yaml"} <= names
