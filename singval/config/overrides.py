"""``--set dotted.key=value`` overrides of a run config: parsed (the value as YAML, within the size limits) and
applied to the raw YAML data before validation, with errors that say which part of the path is wrong."""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import yaml

from singval.config.limits import check_yaml
from singval.config.messages import PathKey, config_error, one_line

__all__ = ["Override", "apply_overrides", "parse_override"]


@dataclass(frozen=True)
class Override:
    """One ``--set dotted.key=value``: the key path and the value (parsed by ``yaml.safe_load``)."""

    text: str
    path: PathKey
    value: Any = field(default=None)


def parse_override(text: str) -> Override:
    """Parse ``dotted.key=value``; integer parts index lists, the value is read as YAML.

    Examples: ``constraints.0.k=3``, ``mesh.counts=[30,5,5]``, ``solver.name=SCS``, ``loop.tol=null``.

    Raises
    ------
    ConfigError
        No ``=``, an empty key part, or a value that is not valid YAML.
    """
    if "=" not in text:
        raise config_error(f"--set {text!r}: expected dotted.key=value (e.g. constraints.0.k=3)")
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not key or any(not p.strip() for p in parts):
        raise config_error(f"--set {text!r}: empty key part in {key!r}; write e.g. loop.max_iters=20")
    path: list[str | int] = []
    for p in parts:
        p = p.strip()
        path.append(int(p) if p.lstrip("-").isdigit() else p)
    try:
        check_yaml(raw, f"--set {key}")
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise config_error(f"--set {text!r}: the value {raw!r} is not valid YAML ({' '.join(str(exc).split())})"
                           ) from None
    return Override(text=text, path=tuple(path), value=value)


def apply_overrides(data: dict, overrides: Iterable[Override | str], source: str = "<config>") -> dict:
    """Apply overrides to the raw YAML data (a deep copy is returned).

    Missing mappings along the path are created (so any key the schema knows can be set even when the
    file omits it; keys the schema does not know are rejected by validation, naming the ``--set``).
    List parts must index an existing item (or ``len`` to append).

    Raises
    ------
    ConfigError
        Indexing a non-list, an index out of range, or a key below a scalar.
    """
    out = json.loads(json.dumps(data, default=str)) if data else {}
    for ov in overrides:
        ov = parse_override(ov) if isinstance(ov, str) else ov
        cur: Any = out
        for depth, part in enumerate(ov.path):
            cur = _override_step(cur, part, depth, ov, source)
    return out


def _override_step(cur: Any, part: str | int, depth: int, ov: Override, source: str) -> Any:
    """One part of an override's path: set the value at the last part, else return the container below."""
    last = depth == len(ov.path) - 1
    where = ".".join(map(str, ov.path[:depth])) or "the top level"
    if isinstance(cur, list):
        if not isinstance(part, int):
            raise config_error(f"{source}: --set {one_line(ov.text)}: {where} is a list; index it with a number, "
                         f"e.g. {where}.0")
        if not -len(cur) <= part <= len(cur):
            raise config_error(f"{source}: --set {one_line(ov.text)}: index {part} is out of range; {where} has "
                         f"{len(cur)} item(s) (use {len(cur)} to append)")
        if part == len(cur):
            cur.append({} if not last else None)
    elif isinstance(cur, dict):
        if isinstance(part, int):
            raise config_error(f"{source}: --set {one_line(ov.text)}: {where} is a mapping, not a list; "
                         f"{part} is not one of its keys")
    else:
        raise config_error(f"{source}: --set {one_line(ov.text)}: {where} is the value {cur!r}, which has no "
                     f"key {part!r}")
    if last:
        cur[part] = ov.value
        return None
    if (cur[part] if isinstance(cur, list) and isinstance(part, int) else cur.get(part)) is None:
        cur[part] = {}
    return cur[part]
