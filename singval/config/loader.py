"""Reading run configs: ``yaml.safe_load``, ``--set`` overrides, validation with errors that name the
file, the key path and its line.

Every failure is a :class:`singval.errors.ConfigError` whose message is one line, e.g.::

    configs/bad.yaml:7: constraints.0.k: Input should be greater than or equal to 1 (got 0.5)

The full list of problems is in the exception's ``problems`` attribute (``list[str]``).
"""

from __future__ import annotations

import difflib
import json
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from singval.config.limits import MAX_BYTES, check_size, check_yaml
from singval.errors import ConfigError

if typing.TYPE_CHECKING:
    from pydantic import BaseModel, TypeAdapter

    from singval.config.models import RunConfigBase

# pydantic and the models (~0.35 s of imports) load on first validation, after the size and YAML limits are
# checked: a hostile file (the alias bomb of issue 18) is refused before they are imported.

__all__ = [
    "Override",
    "app_names",
    "apply_overrides",
    "config_dict",
    "key_lines",
    "load_config",
    "parse_config",
    "parse_override",
]

PathKey = tuple[str | int, ...]
_ADAPTER: TypeAdapter | None = None


def _adapter() -> TypeAdapter:
    global _ADAPTER
    if _ADAPTER is None:
        from pydantic import TypeAdapter

        from singval.config.models import AppConfig

        _ADAPTER = TypeAdapter(AppConfig)
    return _ADAPTER


def app_names() -> list[str]:
    """The values ``app:`` accepts."""
    from singval.config.models import APP_MODELS

    return [typing.get_args(m.model_fields["app"].annotation)[0] for m in APP_MODELS]


def _one_line(text: str) -> str:
    """``text`` with line breaks and other control characters escaped (messages stay one line)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _error(message: str, problems: list[str] | None = None) -> ConfigError:
    exc = ConfigError(message)
    exc.problems = problems or [message]  # type: ignore[attr-defined]
    return exc


# --------------------------------------------------------------------------------------------- lines


def _line_map(text: str, source: str) -> dict[PathKey, int]:
    """Key path -> 1-based line, from the YAML node tree (also rejects duplicate keys)."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError:
        return {}
    lines: dict[PathKey, int] = {}

    def walk(node: yaml.Node, path: PathKey) -> None:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for knode, vnode in node.value:
                line = knode.start_mark.line + 1
                if not isinstance(knode, yaml.ScalarNode):
                    dotted = ".".join(map(str, path)) or "(top level)"
                    raise _error(f"{source}:{line}: {dotted}: a key must be a plain name, not a "
                                 f"{'list' if isinstance(knode, yaml.SequenceNode) else 'mapping'}; write key: value")
                key = knode.value
                if key in seen and key != "<<":
                    dotted = ".".join(map(str, path + (key,)))
                    raise _error(f"{source}:{line}: {dotted}: duplicate key (first given on line {seen[key]}); "
                                 "keep one of them")
                seen[key] = line
                lines[path + (key,)] = line
                walk(vnode, path + (key,))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                lines[path + (i,)] = item.start_mark.line + 1
                walk(item, path + (i,))

    if root is not None:
        lines[()] = root.start_mark.line + 1
        walk(root, ())
    return lines


# ----------------------------------------------------------------------------------------- overrides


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
        raise _error(f"--set {text!r}: expected dotted.key=value (e.g. constraints.0.k=3)")
    key, raw = text.split("=", 1)
    key = key.strip()
    parts = key.split(".")
    if not key or any(not p.strip() for p in parts):
        raise _error(f"--set {text!r}: empty key part in {key!r}; write e.g. loop.max_iters=20")
    path: list[str | int] = []
    for p in parts:
        p = p.strip()
        path.append(int(p) if p.lstrip("-").isdigit() else p)
    try:
        check_yaml(raw, f"--set {key}")
        value = yaml.safe_load(raw) if raw.strip() else None
    except yaml.YAMLError as exc:
        raise _error(f"--set {text!r}: the value {raw!r} is not valid YAML ({' '.join(str(exc).split())})") from None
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
            raise _error(f"{source}: --set {_one_line(ov.text)}: {where} is a list; index it with a number, "
                         f"e.g. {where}.0")
        if not -len(cur) <= part <= len(cur):
            raise _error(f"{source}: --set {_one_line(ov.text)}: index {part} is out of range; {where} has "
                         f"{len(cur)} item(s) (use {len(cur)} to append)")
        if part == len(cur):
            cur.append({} if not last else None)
    elif isinstance(cur, dict):
        if isinstance(part, int):
            raise _error(f"{source}: --set {_one_line(ov.text)}: {where} is a mapping, not a list; "
                         f"{part} is not one of its keys")
    else:
        raise _error(f"{source}: --set {_one_line(ov.text)}: {where} is the value {cur!r}, which has no "
                     f"key {part!r}")
    if last:
        cur[part] = ov.value
        return None
    if (cur[part] if isinstance(cur, list) and isinstance(part, int) else cur.get(part)) is None:
        cur[part] = {}
    return cur[part]


# ---------------------------------------------------------------------------------------- validation


def _unwrap(tp: Any) -> list[Any]:
    """Candidate types behind Optional/Union/Annotated/list[...] for walking the schema."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return _unwrap(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        return [t for a in typing.get_args(tp) for t in _unwrap(a)]
    return [tp]


def _model_at(model: type[BaseModel], path: PathKey) -> type[BaseModel] | None:
    """The pydantic model that holds the keys at ``path`` (None if not a model)."""
    from pydantic import BaseModel

    cur: Any = model
    for part in path:
        if isinstance(cur, type) and issubclass(cur, BaseModel):
            if not isinstance(part, str) or part not in cur.model_fields:
                return None
            cands = _unwrap(cur.model_fields[part].annotation)
        elif typing.get_origin(cur) in (list, tuple) and isinstance(part, int):
            args = typing.get_args(cur)
            cands = _unwrap(args[0] if args else Any)
        else:
            return None
        nxt = [c for c in cands if c is not type(None)]
        cur = next((c for c in nxt if isinstance(c, type) and issubclass(c, BaseModel)), nxt[0] if nxt else None)
    return cur if isinstance(cur, type) and issubclass(cur, BaseModel) else None


def _data_path(data: Any, loc: Sequence[Any], err_type: str) -> PathKey:
    """Map pydantic's ``loc`` onto the keys of the input data (drops union tags and member names)."""
    path: list[str | int] = []
    cur = data
    for i, part in enumerate(loc):
        if (isinstance(cur, dict) and part in cur
                or isinstance(cur, list) and isinstance(part, int) and 0 <= part < len(cur)):
            path.append(part)
            cur = cur[part]
        elif i == len(loc) - 1 and err_type == "missing" and isinstance(part, str):
            path.append(part)
        # anything else is a union tag or member name in loc: skip it
    return tuple(path)


def _short(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else json.dumps(value, default=str)
    return text if len(text) <= 60 else text[:57] + "..."


def _describe(err: Mapping[str, Any], path: PathKey, model: type[BaseModel] | None, data: Any) -> str:
    typ = err["type"]
    if typ == "extra_forbidden":
        key = path[-1] if path else "?"
        parent = _model_at(model, path[:-1]) if model is not None else None
        if parent is not None:
            allowed = list(parent.model_fields)
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            return f"unknown key {key!r}{hint}; allowed here: {', '.join(allowed)}"
        return f"unknown key {key!r}"
    if typ == "missing":
        return "required key is missing"
    if typ in ("union_tag_invalid", "union_tag_not_found"):
        got = data.get("app") if isinstance(data, dict) else None
        known = ", ".join(app_names())
        if got is None:
            return f"required key is missing; say which application to run: one of {known}"
        return f"unknown application {got!r}; use one of {known}"
    msg = err["msg"]
    msg = msg.removeprefix("Value error, ")
    inp = err.get("input")
    if typ not in ("value_error", "assertion_error") and not isinstance(inp, dict) and "input" in err:
        msg += f" (got {_short(inp)})"
    return msg


def _validate(data: Any, *, source: str, lines: Mapping[PathKey, int], base_dir: Path,
              overridden: Mapping[PathKey, str]) -> RunConfigBase:
    if not isinstance(data, dict):
        raise _error(f"{source}:1: the file must hold a mapping of keys (app:, mesh:, ...); got "
                     f"{type(data).__name__}")
    from pydantic import ValidationError

    from singval.config.models import APP_MODELS

    try:
        return _adapter().validate_python(data, context={"base_dir": str(base_dir)})
    except ValidationError as exc:
        errors = exc.errors(include_url=False)
    model = next((m for m in APP_MODELS if typing.get_args(m.model_fields["app"].annotation)[0] == data.get("app")),
                 None)
    found: list[tuple[float, str]] = []
    seen: set[PathKey] = set()
    for err in errors:
        typ = err["type"]
        path = _data_path(data, err["loc"], typ)
        if typ in ("union_tag_invalid", "union_tag_not_found"):
            path = ("app",)
        if path in seen:  # one message per key (unions report once per member)
            continue
        seen.add(path)
        dotted = ".".join(map(str, path)) or "(top level)"
        via = next((txt for op, txt in overridden.items()
                    if path[:len(op)] == op or (path == op[:len(path)] and path not in lines)), None)
        if via is not None:
            where, order = f"{source}: --set {via}", float("inf")
        else:
            probe = path
            while probe and probe not in lines:
                probe = probe[:-1]
            order = lines.get(probe, 1)
            where = f"{source}:{order}"
        found.append((order, f"{where}: {dotted}: {_describe(err, path, model, data)}"))
    problems = [msg for _, msg in sorted(found, key=lambda t: t[0])]
    more = f" (+{len(problems) - 1} more problem{'s' if len(problems) > 2 else ''})" if len(problems) > 1 else ""
    raise _error(problems[0] + more, problems)


def parse_config(text: str, *, source: str = "<config>", base_dir: str | Path = ".",
                 overrides: Iterable[Override | str] = (), default_name: str | None = None) -> RunConfigBase:
    """Validate a config given as YAML text.

    Parameters
    ----------
    text : str
        YAML.
    source : str
        Name used in error messages (usually the file path).
    base_dir : path
        Folder that relative paths in the config are resolved against.
    overrides : iterable of str or Override
        ``dotted.key=value`` settings applied before validation.
    default_name : str, optional
        ``name`` when the config gives none.

    Returns
    -------
    DeformationConfig or QuasiconformalConfig (any model of :data:`APP_MODELS`)

    Raises
    ------
    ConfigError
        One-line message naming the source, line, key path and problem.
    """
    check_yaml(text, source)  # alias bombs, deep nesting, huge input: refused before anything expands them
    lines = _line_map(text, source)
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f":{mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise _error(f"{source}{line}: not valid YAML ({' '.join(str(problem).split())})") from None
    if data is None:
        raise _error(f"{source}: the file is empty; it needs at least 'app:' and the app's keys")
    ovs = [parse_override(o) if isinstance(o, str) else o for o in overrides]
    if ovs:
        if not isinstance(data, dict):
            raise _error(f"{source}:1: the file must hold a mapping of keys; got {type(data).__name__}")
        data = apply_overrides(data, ovs, source=source)
    overridden = {o.path: _one_line(o.text) for o in ovs}
    cfg = _validate(data, source=source, lines=lines, base_dir=Path(base_dir), overridden=overridden)
    if cfg.name is None and default_name is not None:
        cfg = cfg.model_copy(update={"name": default_name})
    return cfg


def load_config(path: str | Path, overrides: Iterable[Override | str] = ()) -> RunConfigBase:
    """Read and validate a YAML run config (``name`` defaults to the file's stem).

    Parameters
    ----------
    path : str or Path
    overrides : iterable of str or Override
        ``dotted.key=value`` settings (the CLI's ``--set``).

    Returns
    -------
    RunConfigBase
        The application's model, e.g. :class:`~singval.config.models.DeformationConfig`.

    Raises
    ------
    ConfigError
        Missing/unreadable file, invalid YAML, or invalid values (the message names file, line, key).
    """
    p = Path(path)
    if not p.exists():
        raise _error(f"{p}: no such config file (working directory {Path.cwd()})")
    if p.is_dir():
        raise _error(f"{p}: is a folder; give a YAML config file")
    if not p.is_file():
        raise _error(f"{p}: is not a regular file (a device, pipe or socket); give a YAML config file")
    try:
        check_size(p.stat().st_size, str(p))
        with p.open("rb") as fh:
            raw = fh.read(MAX_BYTES + 1)  # the file may grow after stat
        check_size(len(raw), str(p))
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise _error(f"{p}: cannot read the config ({exc})") from None
    stem = "".join(c if c.isalnum() or c in "._-" else "_" for c in p.stem) or "run"
    return parse_config(text, source=str(p), base_dir=p.resolve().parent, overrides=overrides, default_name=stem)


def key_lines(path: str | Path) -> dict[PathKey, int]:
    """Key path -> 1-based line of a YAML config file (empty if unreadable), for error messages."""
    try:
        return _line_map(Path(path).read_text(encoding="utf-8"), str(path))
    except (OSError, UnicodeDecodeError, ConfigError):
        return {}


def config_dict(cfg: RunConfigBase) -> dict:
    """The resolved config as plain JSON-ready data (every default filled in)."""
    return cfg.model_dump(mode="json")
