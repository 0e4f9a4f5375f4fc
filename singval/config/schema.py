"""JSON Schema of the run configs, generated from the pydantic models.

The schema comes from the public union :data:`singval.config.AppConfig` (one model per ``app:``), so it
follows the models wherever they are defined. ``configs/run.schema.json`` is this module's output
(``singval schema > configs/run.schema.json``); a test keeps the two equal.

>>> from singval.config.schema import app_models, run_schema
>>> "deformation" in app_models()
True
>>> run_schema("deformation")["properties"]["app"]["const"]
'deformation'
"""

from __future__ import annotations

import json
import typing
from typing import Any

from pydantic import BaseModel, TypeAdapter

__all__ = ["JSON_SCHEMA_DIALECT", "SCHEMA_FILE_NAME", "app_models", "run_schema", "schema_text"]

#: File name of the committed schema next to the example configs (``configs/run.schema.json``).
SCHEMA_FILE_NAME = "run.schema.json"
#: The dialect pydantic v2 generates.
JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _union_members() -> tuple[type[BaseModel], ...]:
    from singval.config import AppConfig

    union = typing.get_args(AppConfig)[0]  # Annotated[Union[...], Field(discriminator="app")]
    return typing.get_args(union)


def app_models() -> dict[str, type[BaseModel]]:
    """Each ``app:`` value with its pydantic model, in the union's order.

    Returns
    -------
    dict[str, type[pydantic.BaseModel]]
        ``{"deformation": DeformationConfig, ...}``.
    """
    out: dict[str, type[BaseModel]] = {}
    for model in _union_members():
        (name,) = typing.get_args(model.model_fields["app"].annotation)
        out[name] = model
    return out


def run_schema(app: str | None = None) -> dict[str, Any]:
    """The JSON Schema of a run config.

    Parameters
    ----------
    app : str, optional
        One application (a value of ``app:``); ``None`` for the union of all of them.

    Returns
    -------
    dict
        A JSON Schema (draft 2020-12) document.

    Raises
    ------
    singval.errors.ConfigError
        If ``app`` is not a known application.
    """
    from singval.config import AppConfig
    from singval.errors import ConfigError

    models = app_models()
    if app is None:
        body = TypeAdapter(AppConfig).json_schema()
        title = "singval run config"
        description = "A YAML run file of `singval run`; `app:` selects one of: " + ", ".join(models) + "."
    elif app in models:
        body = models[app].model_json_schema()
        title = f"singval run config, app: {app}"
        description = body.pop("description", None) or title
    else:
        raise ConfigError(f"unknown app {app!r}; choose one of: {', '.join(models)}")
    return {"$schema": JSON_SCHEMA_DIALECT, "title": title, "description": description,
            **{k: v for k, v in body.items() if k not in ("title", "description")}}


def schema_text(app: str | None = None) -> str:
    """:func:`run_schema` as the text ``singval schema`` prints and ``configs/run.schema.json`` holds.

    Parameters
    ----------
    app : str, optional
        One application, or ``None`` for all.

    Returns
    -------
    str
        Indented JSON with a final newline.
    """
    return json.dumps(run_schema(app), indent=2, ensure_ascii=False) + "\n"
