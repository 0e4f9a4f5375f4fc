"""Every public name of ``singval/__init__.py`` has an entry in the API reference (docs/reference/api.md)."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import singval

ROOT = Path(__file__).resolve().parents[2]
API = ROOT / "docs" / "reference" / "api.md"


def _resolve(path: str) -> object:
    """The object a ``::: dotted.path`` directive names (the longest importable module, then attributes)."""
    parts = path.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ModuleNotFoundError:
            continue
        for name in parts[i:]:
            obj = getattr(obj, name)
        return obj
    raise AssertionError(f"{path} does not import")


def test_every_public_name_is_in_the_api_reference():
    documented = [_resolve(p) for p in re.findall(r"^::: ([\w.]+)\s*$", API.read_text(encoding="utf-8"), re.M)]
    missing = [n for n in singval.__all__ if n != "__version__"
               and not any(obj is getattr(singval, n) for obj in documented)]
    assert not missing, f"add '::: <module>.<name>' entries for {missing} to {API}"
