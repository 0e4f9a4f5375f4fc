"""MkDocs hook: reference pages generated at build time from the code, so they cannot drift.

- ``docs/reference/yaml.md`` holds ``<!-- yaml-reference -->``: replaced by one section per application
  (from :func:`singval.config.schema.run_schema`, i.e. the pydantic models of the public union
  ``singval.config.AppConfig``) and one per nested block.
- ``docs/reference/cli.md`` holds ``<!-- cli-reference -->``: replaced by every ``singval`` command with its
  arguments and options (from the typer app, :data:`singval.cli.app`).

Nothing is written to disk.
"""

from __future__ import annotations

import json
import re
from typing import Any

MARKERS = {"reference/yaml.md": "<!-- yaml-reference -->", "reference/cli.md": "<!-- cli-reference -->"}


def _anchor(name: str) -> str:
    return "block-" + name.lower()


def _inline(text: str) -> str:
    """One table cell: pydantic descriptions keep RST double backticks; cells cannot hold newlines or pipes."""
    return " ".join(text.replace("``", "`").split()).replace("|", "\\|")


def _type(s: dict[str, Any]) -> str:
    if "$ref" in s:
        name = s["$ref"].rsplit("/", 1)[1]
        return f"[{name}](#{_anchor(name)})"
    if "const" in s:
        return f"`{json.dumps(s['const'])}`"
    if "enum" in s:
        return "one of " + ", ".join(f"`{json.dumps(v)}`" for v in s["enum"])
    for key in ("anyOf", "oneOf"):
        if key in s:
            return " or ".join(dict.fromkeys(_type(x) for x in s[key]))
    t = s.get("type")
    if t == "array":
        if "prefixItems" in s:
            return "[" + ", ".join(_type(x) for x in s["prefixItems"]) + "]"
        inner = _type(s.get("items", {}))
        return f"list of {inner}{_limits(s)}"
    if t == "object" and "additionalProperties" in s and isinstance(s["additionalProperties"], dict):
        return f"mapping to {_type(s['additionalProperties']) or 'any'}"
    if t is None:
        return "any"
    return f"{t}{_limits(s)}"


def _limits(s: dict[str, Any]) -> str:
    parts = []
    for key, sym in (("minimum", "≥"), ("exclusiveMinimum", ">"), ("maximum", "≤"), ("exclusiveMaximum", "<")):
        if key in s:
            parts.append(f"{sym} {s[key]:g}")
    lo, hi = s.get("minItems"), s.get("maxItems")
    if lo is not None and lo == hi:
        parts.append(f"{lo} items")
    else:
        parts += [f"≥ {lo} items"] * (lo is not None) + [f"≤ {hi} items"] * (hi is not None)
    return f" ({', '.join(parts)})" if parts else ""


def _table(model: dict[str, Any]) -> list[str]:
    props = model.get("properties", {})
    if not props:
        return ["(no keys)", ""]
    required = set(model.get("required", []))
    notes = any(s.get("description") for s in props.values())  # a notes column only when a field has one
    rows = ["| key | type | default |" + (" notes |" if notes else ""), "|---|---|---|" + ("---|" if notes else "")]
    for key, s in props.items():
        default = "**required**" if key in required else (f"`{json.dumps(s['default'], ensure_ascii=False)}`"
                                                          if "default" in s else "optional")
        note = f" {_inline(s.get('description', ''))} |" if notes else ""
        rows.append(f"| `{key}` | {_type(s)} | {default} |{note}")
    return [*rows, ""]


def _description(s: dict[str, Any]) -> list[str]:
    text = s.get("description", "").replace("``", "`").strip()
    return [text, ""] if text else []


def _unwrap(s: dict[str, Any]) -> dict[str, Any]:
    """A block whose schema is ``anyOf: [shorthand, object]`` (e.g. a rotation's bare ``identity``)."""
    if "properties" not in s:
        for alt in s.get("anyOf", []):
            if "properties" in alt:
                return alt
    return s


def reference_markdown() -> str:
    """The generated part of the YAML reference page."""
    from singval.config.schema import app_models, run_schema

    out: list[str] = []
    defs: dict[str, Any] = {}
    for app in app_models():
        schema = run_schema(app)
        defs.update(schema.get("$defs", {}))
        out += [f"## `app: {app}`", "", *_description(schema), *_table(schema)]
    out += ["## Nested blocks", "", "The blocks the tables above refer to.", ""]
    for name in sorted(defs):
        block = defs[name]
        out += [f"### {name} {{#{_anchor(name)}}}", "", *_description(block)]
        if "enum" in block:
            out += [f"{_type(block)}.", ""]
        else:
            shorthand = [a for a in block.get("anyOf", []) if "properties" not in a]
            if shorthand:
                out += ["Also accepted instead of the mapping: " + " or ".join(_type(a) for a in shorthand) + ".", ""]
            out += _table(_unwrap(block))
    return "\n".join(out)


def _cli_text(text: str | None) -> str:
    """Help text for Markdown: rich's escaped ``\\[`` unescaped, ``<name>`` kept as text (not HTML)."""
    return (text or "").replace("\\[", "[").replace("<", "&lt;").replace(">", "&gt;").strip()


def _param_row(p: Any) -> str:
    if p.param_type_name == "argument":
        name = f"`{p.metavar or p.name.upper()}`" + ("" if p.required else " (optional)")
    else:
        name = ", ".join(f"`{o}`" for o in [*p.opts, *p.secondary_opts])
        if not getattr(p, "is_flag", False) and p.metavar:
            name += f" `{p.metavar}`"
    default = p.default if not callable(p.default) else None
    shown = "" if default in (None, False, (), []) or p.required else f"`{default}`"
    return f"| {name} | {_inline(_cli_text(getattr(p, 'help', None)))} | {shown} |"


def cli_markdown() -> str:
    """Every ``singval`` command with its parameters, from the typer app."""
    import typer

    from singval.cli import app

    group = typer.main.get_command(app)
    ctx = typer.Context(group, info_name="singval")
    out: list[str] = []
    for name in group.list_commands(ctx):
        cmd = group.get_command(ctx, name)
        params = [p for p in cmd.params if p.name != "help"]
        usage = " ".join(["singval", name, *cmd.collect_usage_pieces(ctx)])
        out += [f"## `singval {name}`", "", "```text", usage, "```", "",
                _cli_text(cmd.help).replace("``", "`"), ""]
        if params:
            out += ["| argument / option | meaning | default |", "|---|---|---|", *map(_param_row, params), ""]
    return "\n".join(out)


GENERATORS = {"reference/yaml.md": reference_markdown, "reference/cli.md": cli_markdown}


def on_page_markdown(markdown: str, page: Any, config: Any, files: Any) -> str:
    """Replace a generated page's marker by its generated text (MkDocs event)."""
    marker = MARKERS.get(page.file.src_uri)
    if marker is None:
        return markdown
    if marker not in markdown:
        raise ValueError(f"{page.file.src_uri} lost its marker {marker!r}: the generated text has nowhere to go")
    return markdown.replace(marker, GENERATORS[page.file.src_uri]())


_ROLE = re.compile(r":(?:py:)?(?:class|func|meth|attr|data|mod|exc|obj):<code>(~?)([^<]*)</code>")


def _role(m: re.Match[str]) -> str:
    target = m.group(2)
    return f"<code>{target.rsplit('.', 1)[-1] if m.group(1) else target}</code>"


def on_page_content(html: str, page: Any, config: Any, files: Any) -> str:
    """Docstrings use Sphinx roles (``:class:`~x.Y```); show them as the code they name (MkDocs event)."""
    return _ROLE.sub(_role, html)
