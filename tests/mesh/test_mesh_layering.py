"""The mesh and viz layers must not import CVXPY (DESIGN.md, layers)."""

import ast
from pathlib import Path

import pytest

import singval.mesh
import singval.viz

FILES = sorted(Path(singval.mesh.__file__).parent.glob("*.py")) + sorted(
    Path(singval.viz.__file__).parent.glob("*.py"))


@pytest.mark.parametrize("path", FILES, ids=lambda p: f"{p.parent.name}/{p.name}")
def test_no_cvxpy_import(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        else:
            continue
        bad = [n for n in names if n.split(".")[0] == "cvxpy"]
        assert not bad, f"{path} imports {bad} at line {node.lineno}"
        above = [n for n in names if n.startswith("singval.") and n.split(".")[1] in
                 ("atoms", "iterate", "solvers", "apps", "energies", "constraints", "runs", "cli")]
        assert not above, f"{path} imports a higher layer {above} at line {node.lineno}"
