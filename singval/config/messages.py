"""How a problem in a run config is said: a one-line :class:`~singval.errors.ConfigError` (all problems in its
``problems``), and pydantic's validation errors turned into messages that name the key (an unknown key with the
closest allowed one, an unknown ``app:`` with the known ones).

Numerics-free, and pydantic-free at import: the models load on first use (see :mod:`.loader`).
"""

from __future__ import annotations

import difflib
import json
import types
import typing
from collections.abc import Mapping, Sequence
from typing import Any

from singval.errors import ConfigError

if typing.TYPE_CHECKING:
    from pydantic import BaseModel

__all__ = ["PathKey", "app_names", "config_error", "data_path", "describe", "member_types", "one_line"]

#: A key path into the config data: mapping keys and list indices, e.g. ``("constraints", 0, "k")``.
PathKey = tuple[str | int, ...]


def app_names() -> list[str]:
    """The values ``app:`` accepts."""
    from singval.config.models import APP_MODELS

    return [typing.get_args(m.model_fields["app"].annotation)[0] for m in APP_MODELS]


def one_line(text: str) -> str:
    """``text`` with line breaks and other control characters escaped (messages stay one line)."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def config_error(message: str, problems: list[str] | None = None) -> ConfigError:
    """A :class:`ConfigError` with ``message``; ``problems`` (default: just ``message``) lists every problem found."""
    exc = ConfigError(message)
    exc.problems = problems or [message]  # type: ignore[attr-defined]
    return exc


def member_types(tp: Any) -> list[Any]:
    """Candidate types behind Optional/Union/Annotated for walking the schema (``list[...]`` stays whole)."""
    origin = typing.get_origin(tp)
    if origin is typing.Annotated:
        return member_types(typing.get_args(tp)[0])
    if origin in (typing.Union, types.UnionType):
        return [t for a in typing.get_args(tp) for t in member_types(a)]
    return [tp]


def _model_at(model: type[BaseModel], path: PathKey) -> type[BaseModel] | None:
    """The pydantic model that holds the keys at ``path`` (None if not a model)."""
    from pydantic import BaseModel

    cur: Any = model
    for part in path:
        if isinstance(cur, type) and issubclass(cur, BaseModel):
            if not isinstance(part, str) or part not in cur.model_fields:
                return None
            cands = member_types(cur.model_fields[part].annotation)
        elif typing.get_origin(cur) in (list, tuple) and isinstance(part, int):
            args = typing.get_args(cur)
            cands = member_types(args[0] if args else Any)
        else:
            return None
        nxt = [c for c in cands if c is not type(None)]
        cur = next((c for c in nxt if isinstance(c, type) and issubclass(c, BaseModel)), nxt[0] if nxt else None)
    return cur if isinstance(cur, type) and issubclass(cur, BaseModel) else None


def data_path(data: Any, loc: Sequence[Any], err_type: str) -> PathKey:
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


def describe(err: Mapping[str, Any], path: PathKey, model: type[BaseModel] | None, data: Any) -> str:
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
