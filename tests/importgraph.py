"""The import graph of the ``singval`` package, read from the source by AST (nothing is imported).

Every ``import`` / ``from ... import`` of a ``singval`` module counts: at module level, inside a
function (a lazy import still ties the two modules together) and under ``if TYPE_CHECKING:`` (a
type-only import is still a dependency of the design; it only hides the cycle from the interpreter).
``from singval.a import b`` is an edge to ``singval.a.b`` when that is a module, else to ``singval.a``.
Importing ``singval.a.b`` runs the package ``singval.a`` first, so it is an edge to that package as
well, unless the package encloses the importing module (it is then already being imported) or is
the top-level ``singval``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "singval"


def module_files(root: Path = ROOT) -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of the package."""
    out = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def imports(module: str, path: Path, modules: dict[str, Path]) -> Iterator[tuple[str, int]]:
    """``(imported singval module, line)`` for every import in one file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name in modules:
                    yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target.split(".")[0] != "singval":
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in modules:
                    yield sub, node.lineno
                elif target in modules:
                    yield target, node.lineno


def _with_packages(module: str, target: str) -> list[str]:
    """``target`` and the packages it runs first (those not enclosing ``module``, not ``singval``)."""
    parts = target.split(".")
    out = [target]
    for i in range(2, len(parts)):
        pkg = ".".join(parts[:i])
        if not (module == pkg or module.startswith(pkg + ".")):
            out.append(pkg)
    return out


def graph(root: Path = ROOT) -> dict[str, dict[str, int]]:
    """module -> {imported module: first line}."""
    modules = module_files(root)
    g: dict[str, dict[str, int]] = {}
    for name, path in modules.items():
        edges: dict[str, int] = {}
        for target, line in imports(name, path, modules):
            for t in _with_packages(name, target):
                if t != name:
                    edges.setdefault(t, line)
        g[name] = edges
    return g


def cycles(g: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in g.get(v, {}):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return sorted(out)


if __name__ == "__main__":
    for comp in cycles(graph()):
        print(" <-> ".join(comp))
