"""Size limits of YAML input (config files and ``--set`` values), checked before anything is built.

YAML aliases (``*name``) let a few hundred bytes stand for billions of values (the "billion laughs"
document: nine levels, each a list of nine aliases to the previous level); PyYAML shares the aliased
node, so parsing is cheap, but anything that walks the data (validation, JSON, line maps) would
expand it. :func:`check_yaml` walks the parser's events (no recursion, no expansion) and then the
node graph with memoised sizes, so a hostile document is refused in milliseconds, naming the limit.

The limits are far above any real config (the largest shipped config has < 200 values, depth 5).
"""

from __future__ import annotations

from typing import Any

import yaml

from singval.errors import ConfigError

__all__ = ["MAX_ALIASES", "MAX_BYTES", "MAX_DEPTH", "MAX_VALUES", "check_size", "check_yaml"]

#: Largest config file (bytes).
MAX_BYTES = 1 << 20
#: Most ``*alias`` references in one document.
MAX_ALIASES = 1000
#: Deepest nesting of mappings / lists, aliases expanded.
MAX_DEPTH = 64
#: Most values (scalars, mappings, lists) in a document once its aliases are expanded.
MAX_VALUES = 100_000


def _error(message: str) -> ConfigError:
    exc = ConfigError(message)
    exc.problems = [message]  # type: ignore[attr-defined]
    return exc


def check_size(n_bytes: int, source: str) -> None:
    """Refuse input of more than :data:`MAX_BYTES` bytes.

    Raises
    ------
    ConfigError
        Naming the size and the limit.
    """
    if n_bytes > MAX_BYTES:
        raise _error(f"{source}: the config is {n_bytes} bytes, over singval's limit of {MAX_BYTES} bytes "
                     f"(MAX_BYTES); a run config is a few kB: check that this is the right file")


def _events(text: str, source: str) -> yaml.Node | None:
    """Walk the parser's events (bounded depth and alias count), then compose the node graph."""
    depth = aliases = 0
    try:
        for ev in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_DEPTH:
                    line = ev.start_mark.line + 1
                    raise _error(f"{source}:{line}: the YAML nests deeper than singval's limit of {MAX_DEPTH} "
                                 "levels (MAX_DEPTH); a run config needs fewer than 10")
            elif isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(ev, yaml.AliasEvent):
                aliases += 1
                if aliases > MAX_ALIASES:
                    line = ev.start_mark.line + 1
                    raise _error(f"{source}:{line}: the YAML uses more than {MAX_ALIASES} aliases (*name), over "
                                 f"singval's limit (MAX_ALIASES); write the values out instead")
    except yaml.YAMLError:
        return None  # reported, with its line, by the loader
    try:
        return yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return None


def check_yaml(text: str, source: str) -> None:
    """Refuse YAML over the size limits, before it is loaded.

    Parameters
    ----------
    text : str
        The YAML document (a config file or a ``--set`` value).
    source : str
        Name used in the message (file path, or ``--set key=value``).

    Raises
    ------
    ConfigError
        Naming the limit that is exceeded (:data:`MAX_BYTES`, :data:`MAX_DEPTH`, :data:`MAX_ALIASES`,
        :data:`MAX_VALUES`). Invalid YAML is left to the loader (which reports its line).
    """
    check_size(len(text.encode("utf-8", errors="replace")), source)
    root = _events(text, source)
    if root is None:
        return
    # expanded size and depth of every node, memoised (aliases share nodes); iterative post-order
    size: dict[int, int] = {}
    deep: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(root, False)]
    on_path: set[int] = set()
    while stack:
        node, done = stack.pop()
        nid = id(node)
        if nid in size:
            continue
        kids = _children(node)
        if not done:
            if nid in on_path:  # a recursive alias (PyYAML rejects these, but be safe)
                raise _error(f"{source}: the YAML refers to itself through an alias; write the values out")
            on_path.add(nid)
            stack.append((node, True))
            stack.extend((k, False) for k in kids if id(k) not in size)
            continue
        on_path.discard(nid)
        size[nid] = 1 + sum(size[id(k)] for k in kids)
        deep[nid] = 1 + max((deep[id(k)] for k in kids), default=0)
        if size[nid] > MAX_VALUES:
            line = node.start_mark.line + 1
            raise _error(f"{source}:{line}: the YAML expands to more than {MAX_VALUES} values through its aliases "
                         f"(*name), over singval's limit (MAX_VALUES); write the values out instead")
        if deep[nid] > MAX_DEPTH + 1:
            line = node.start_mark.line + 1
            raise _error(f"{source}:{line}: the YAML nests deeper than singval's limit of {MAX_DEPTH} levels "
                         "(MAX_DEPTH) once its aliases are expanded; a run config needs fewer than 10")


def _children(node: Any) -> list[Any]:
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    return []
