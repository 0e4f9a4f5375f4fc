"""What every run config shares: strict models, number types, pydantic fields made from the apps' options
(:func:`options_model`), the solver and certificate keys, and surface references (sample name or file)."""

from __future__ import annotations

import dataclasses
import difflib
import re
import types
import typing
from enum import StrEnum
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationInfo, create_model, field_validator

from singval.names import values
from singval.options import CertifyOptions, SolverOptions
from singval.options.spec import BOUND_KEYS

__all__ = ["Bound", "CertifySpec", "Count", "Finite", "NonNegative", "Positive", "RunConfigBase", "SolverSpec",
           "Strict", "enum_literal", "options_model", "surface_ref"]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Count = Annotated[int, Field(ge=2)]
Bound = Annotated[float, Field(ge=1, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")
_SURFACE_SUFFIXES = ".obj, .off, .ply, .stl"


class Strict(BaseModel):
    """Every model rejects unknown keys."""

    model_config = ConfigDict(extra="forbid", frozen=True)


# ------------------------------------------------------------------------------ fields from the options


def enum_literal(enum: type[StrEnum]) -> Any:
    """``Literal["a", "b", ...]`` of a :mod:`singval.names` enum: plain strings in the schema and in dumps."""
    return Literal[values(enum)]  # type: ignore[valid-type]


def _yaml_type(tp: Any) -> Any:
    """The pydantic annotation of an option's type: StrEnums become Literals of their values."""
    if isinstance(tp, type) and issubclass(tp, StrEnum):
        return enum_literal(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = tuple(_yaml_type(a) for a in typing.get_args(tp))
        return typing.Union[args]  # noqa: UP007  (built from a tuple)
    return tp


def _is_float(tp: Any) -> bool:
    return tp is float or any(a is float for a in typing.get_args(tp))


def option_field(f: dataclasses.Field, hint: Any) -> tuple[Any, Any]:
    """``(annotation, FieldInfo)`` of one option: its default, doc and bounds (numbers also finite)."""
    meta = f.metadata
    kw: dict[str, Any] = {k: v for k, v in meta.get("bounds", {}).items() if k in BOUND_KEYS}
    if _is_float(hint):
        kw["allow_inf_nan"] = False
    if meta.get("doc"):
        kw["description"] = meta["doc"]
    # a factory's value is the default itself (pydantic copies mutable defaults), so the schema shows it
    default = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
    if isinstance(default, StrEnum):
        default = str(default.value)
    return _yaml_type(hint), Field(... if default is dataclasses.MISSING else default, **kw)


def options_model(options: type, name: str, *, base: type[BaseModel] = Strict, module: str = __name__,
                  doc: str | None = None, skip: tuple[str, ...] = (), **extra: Any) -> Any:
    """A pydantic model whose fields are the dataclass ``options``' fields (same names, defaults, bounds, docs).

    Parameters
    ----------
    options : dataclass type
        One of :mod:`singval.options`.
    name, module : str
        The model's ``__name__`` and ``__module__`` (assign it to that name there, so it pickles).
    base : pydantic model type
        Usually :class:`Strict`; a config can derive from the result to add keys and validators.
    skip : tuple of str
        Fields to leave out. ``**extra``: more fields, ``name=(annotation, default_or_Field)``, or a
        replacement of an option's field (e.g. a YAML-specific item type).
    """
    hints = typing.get_type_hints(options)
    own = {f.name: option_field(f, hints[f.name]) for f in dataclasses.fields(options) if f.name not in skip}
    # new keys first (e.g. a discriminating ``kind``), replacements of an option's field in its place
    fields: dict[str, Any] = {k: v for k, v in extra.items() if k not in own}
    fields.update({k: extra.get(k, v) for k, v in own.items()})
    return create_model(name, __base__=base, __module__=module, __doc__=doc or options.__doc__, **fields)


# ------------------------------------------------------------------------------------ shared sections

_SolverKeys: Any = options_model(SolverOptions, "_SolverKeys")
_CertifyKeys: Any = options_model(CertifyOptions, "_CertifyKeys")


class SolverSpec(_SolverKeys):
    """Solver backend (``null``: singval's default by problem size), tolerance preset, extra options."""


class CertifySpec(_CertifyKeys):
    """Relative tolerance of the SVD certificate."""


class RunConfigBase(Strict):
    """Keys every application accepts."""

    app: str
    name: str | None = None
    description: str | None = None
    solver: SolverSpec = Field(default_factory=SolverSpec)
    certify: CertifySpec = Field(default_factory=CertifySpec)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str | None) -> str | None:
        if v is not None and not _NAME_RE.match(v):
            raise ValueError(f"{v!r} is not a valid run name: use letters, digits, '.', '_', '-' (it names the "
                             "output folder)")
        return v


def surface_ref(v: str, info: ValidationInfo, samples: tuple[str, ...]) -> str:
    """A named sample (kept as written) or a surface file (resolved against the config's folder)."""
    if v in samples:
        return v
    base = Path((info.context or {}).get("base_dir", "."))
    raw = Path(v).expanduser()
    p = (raw if raw.is_absolute() else base / raw).resolve()
    if p.is_file():
        return str(p)
    if not raw.suffix and len(raw.parts) == 1:  # a bare word: meant as a sample name
        close = difflib.get_close_matches(v, samples, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown sample mesh {v!r}{hint}; use one of {', '.join(samples)}, or the path of a "
                         f"surface file ({_SURFACE_SUFFIXES})")
    where = "" if raw.is_absolute() else f" (relative paths are relative to the config's folder {base.resolve()})"
    raise ValueError(f"no such surface file {p}{where}; fix the path, or use a sample: {', '.join(samples)}")
