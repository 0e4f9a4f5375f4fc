"""No import cycles anywhere in ``singval`` (read by AST: lazy and TYPE_CHECKING imports count)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from importgraph import cycles, graph  # noqa: E402


def _describe(g: dict[str, dict[str, int]], comp: list[str]) -> str:
    inside = set(comp)
    edges = [f"  {a} -> {b} (line {line})" for a in comp for b, line in sorted(g[a].items()) if b in inside]
    return " <-> ".join(comp) + "\n" + "\n".join(edges)


def test_no_import_cycles():
    g = graph()
    found = cycles(g)
    assert not found, "import cycles:\n" + "\n".join(_describe(g, c) for c in found)


def test_cycle_finder_finds_a_cycle_through_a_package_and_a_lazy_import(tmp_path):
    root = tmp_path / "singval"
    (root / "a").mkdir(parents=True)
    (root / "__init__.py").write_text("")
    (root / "a" / "__init__.py").write_text("from singval.a.x import f\n")
    (root / "a" / "x.py").write_text("def f():\n    from singval.b import g\n")
    (root / "b.py").write_text("from singval.a import y\n")  # runs singval/a/__init__ first
    (root / "c.py").write_text("import singval.b\n")
    g = graph(root)
    assert cycles(g) == [["singval.a", "singval.a.x", "singval.b"]]
