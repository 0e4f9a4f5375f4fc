"""Reading run configs: ``yaml.safe_load``, ``--set`` overrides, validation with errors that name the
file, the key path and its line.

Every failure is a :class:`singval.errors.ConfigError` whose message is one line, e.g.::

    configs/bad.yaml:7: constraints.0.k: Input should be greater than or equal to 1 (got 0.5)

The full list of problems is in the exception's ``problems`` attribute (``list[str]``).
"""

from __future__ import annotations

import typing
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from singval.config.limits import MAX_BYTES, check_size, check_yaml
from singval.config.messages import PathKey, app_names, config_error, data_path, describe, one_line
from singval.config.overrides import Override, apply_overrides, parse_override
from singval.errors import ConfigError

if typing.TYPE_CHECKING:
    from pydantic import TypeAdapter

    from singval.config.models import RunConfigBase

# pydantic and the models (~0.35 s of imports) load on first validation, after the size and YAML limits are
# checked: a hostile file (the alias bomb of issue 18) is refused before they are imported. The ``--set``
# overrides live in :mod:`.overrides`, the wording of problems in :mod:`.messages`; their public names are
# importable from here as before.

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

_ADAPTER: TypeAdapter | None = None


def _adapter() -> TypeAdapter:
    global _ADAPTER
    if _ADAPTER is None:
        from pydantic import TypeAdapter

        from singval.config.models import AppConfig

        _ADAPTER = TypeAdapter(AppConfig)
    return _ADAPTER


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
                    raise config_error(f"{source}:{line}: {dotted}: a key must be a plain name, not a "
                                 f"{'list' if isinstance(knode, yaml.SequenceNode) else 'mapping'}; write key: value")
                key = knode.value
                if key in seen and key != "<<":
                    dotted = ".".join(map(str, path + (key,)))
                    raise config_error(f"{source}:{line}: {dotted}: duplicate key (first given on line {seen[key]}); "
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


# ---------------------------------------------------------------------------------------- validation


def _validate(data: Any, *, source: str, lines: Mapping[PathKey, int], base_dir: Path,
              overridden: Mapping[PathKey, str]) -> RunConfigBase:
    if not isinstance(data, dict):
        raise config_error(f"{source}:1: the file must hold a mapping of keys (app:, mesh:, ...); got "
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
        path = data_path(data, err["loc"], typ)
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
        found.append((order, f"{where}: {dotted}: {describe(err, path, model, data)}"))
    problems = [msg for _, msg in sorted(found, key=lambda t: t[0])]
    more = f" (+{len(problems) - 1} more problem{'s' if len(problems) > 2 else ''})" if len(problems) > 1 else ""
    raise config_error(problems[0] + more, problems)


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
        raise config_error(f"{source}{line}: not valid YAML ({' '.join(str(problem).split())})") from None
    if data is None:
        raise config_error(f"{source}: the file is empty; it needs at least 'app:' and the app's keys")
    ovs = [parse_override(o) if isinstance(o, str) else o for o in overrides]
    if ovs:
        if not isinstance(data, dict):
            raise config_error(f"{source}:1: the file must hold a mapping of keys; got {type(data).__name__}")
        data = apply_overrides(data, ovs, source=source)
    overridden = {o.path: one_line(o.text) for o in ovs}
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
        raise config_error(f"{p}: no such config file (working directory {Path.cwd()})")
    if p.is_dir():
        raise config_error(f"{p}: is a folder; give a YAML config file")
    if not p.is_file():
        raise config_error(f"{p}: is not a regular file (a device, pipe or socket); give a YAML config file")
    try:
        check_size(p.stat().st_size, str(p))
        with p.open("rb") as fh:
            raw = fh.read(MAX_BYTES + 1)  # the file may grow after stat
        check_size(len(raw), str(p))
        text = raw.decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise config_error(f"{p}: cannot read the config ({exc})") from None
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
