"""How an option is declared: a dataclass field with its default, a one-line doc and its bounds.

Every application's options are frozen :mod:`dataclasses` built from :func:`option` fields (standard
library only, so the config layer can read them without importing numerics). From one declaration come

* the Python defaults: the apps' keyword defaults are read from an instance (``k_max: float = ICP.k_max``),
  and :func:`call_kwargs` passes a config's values back under the same names;
* the YAML schema: :func:`singval.config.common.options_model` turns the fields into pydantic fields
  (default, ``description``, bounds), hence ``singval validate``, ``--set`` and the JSON schema;
* the app's own argument checks: :func:`check_bounds`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from enum import StrEnum
from typing import Any

__all__ = ["BOUND_KEYS", "call_kwargs", "check_bounds", "defaults", "option"]

#: Bound keywords an option may carry (pydantic's names): numbers ``ge gt le lt``, sizes ``min_length max_length``.
BOUND_KEYS = ("ge", "gt", "le", "lt", "min_length", "max_length")
_MISSING: Any = dataclasses.MISSING


def option(default: Any = _MISSING, doc: str = "", *, factory: Callable[[], Any] | None = None,
           param: str | None = None, **bounds: float | int) -> Any:
    """A dataclass field declaring one option.

    Parameters
    ----------
    default : object
        The default (leave out, with ``factory=None``, for a required option); a :mod:`singval.names` member
        is stored as its plain string, so results and dumps never hold enum members.
    doc : str
        One line for the schema's ``description`` and the docs.
    factory : callable, optional
        Default factory (mutable defaults such as lists).
    param : str, optional
        The app function's keyword when it differs from the YAML key (e.g. ``enclosing`` for
        ``enclosing.method``).
    **bounds
        Any of :data:`BOUND_KEYS`; numbers are also required to be finite.
    """
    unknown = set(bounds) - set(BOUND_KEYS)
    if unknown:
        raise TypeError(f"unknown bound(s) {sorted(unknown)}; use {', '.join(BOUND_KEYS)}")
    meta = {"doc": doc, "bounds": dict(bounds), "param": param}
    if isinstance(default, StrEnum):  # a name from singval.names: the default is its plain string
        default = str(default.value)
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return _MISSING


def defaults(cls: type) -> dict[str, Any]:
    """``{field: default}`` of an options dataclass (required fields left out)."""
    out = {f.name: _default(f) for f in dataclasses.fields(cls)}
    return {k: v for k, v in out.items() if v is not _MISSING}


def call_kwargs(values: Any, cls: type, *, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """The app-function keywords of ``cls``'s fields, read from ``values`` (a config model or an instance).

    Each field ``name`` is passed as its ``param`` (the field's name unless declared otherwise).
    """
    out = {}
    for f in dataclasses.fields(cls):
        if f.name not in skip:
            out[f.metadata.get("param") or f.name] = getattr(values, f.name)
    return out


def _violates(v: float, bounds: Mapping[str, float]) -> str | None:
    if not math.isfinite(v):
        return "a finite number"
    rules = {"ge": (v >= bounds.get("ge", -math.inf), ">="), "gt": (v > bounds.get("gt", -math.inf), ">"),
             "le": (v <= bounds.get("le", math.inf), "<="), "lt": (v < bounds.get("lt", math.inf), "<")}
    bad = [f"{op} {bounds[k]:g}" for k, (ok, op) in rules.items() if k in bounds and not ok]
    return " and ".join(bad) if bad else None


def check_bounds(values: Any, cls: type, error: type[Exception] = ValueError) -> None:
    """Raise ``error`` naming the first numeric field of ``cls`` in ``values`` outside its declared bounds.

    ``None`` passes (optional options), and so do non-numbers (their types are the caller's business).
    """
    for f in dataclasses.fields(cls):
        v = getattr(values, f.name)
        bounds = {k: b for k, b in f.metadata.get("bounds", {}).items() if k in ("ge", "gt", "le", "lt")}
        if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not bounds:
            continue
        need = _violates(float(v), bounds)
        if need:
            raise error(f"{f.name} must be {need}; got {v}.")
