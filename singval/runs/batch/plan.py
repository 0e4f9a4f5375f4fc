"""Planning a batch: configs × sweep values × solvers × tolerance presets → a list of :class:`RunSpec`.

Every run has an identity key, the SHA-256 of its resolved config (after ``--set`` overrides, the
sweep values, the solver and the preset), the solver, the preset and singval's version. The key
names the run's output folder and its row in the results store, so rerunning the same command
finds the same runs.

Sweeps: ``key=v1,v2,...`` with each value read as YAML (like ``--set``). Commas inside brackets or
quotes do not split, so ``mesh.counts=[15,3,3],[30,5,5]`` gives two values; ``;`` separates values
explicitly when given (``mesh.counts=[15,3,3];[30,5,5]``).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from singval.config import config_dict, load_config, parse_override
from singval.errors import ConfigError

__all__ = [
    "AUTO",
    "PRESET_NAMES",
    "RunSpec",
    "Sweep",
    "check_solvers",
    "identity",
    "parse_list",
    "parse_sweep",
    "plan_batch",
    "problem_key",
    "run_key",
]

#: Solver label of a run that leaves the choice to singval (config ``solver.name: null``).
AUTO = "auto"
PRESET_NAMES = ("low", "default", "high")
_LABEL_RE = re.compile(r"[^A-Za-z0-9.]+")


@dataclass(frozen=True)
class Sweep:
    """One ``--sweep``: a key path and the values it takes (already YAML-parsed)."""

    key: str
    values: tuple[Any, ...]

    def override(self, value: Any) -> str:
        """The ``--set`` text that gives ``key`` the value ``value``."""
        return f"{self.key}={json.dumps(value, default=str)}"


@dataclass(frozen=True)
class RunSpec:
    """One planned run.

    Attributes
    ----------
    key : str
        Identity key (64 hex digits).
    problem : str
        Key of the problem (resolved config without the solver section): rows sharing it are the
        same problem solved by different solvers/presets.
    config : str
        Absolute path of the YAML config.
    name : str
        The config's run name.
    app : str
    overrides : tuple of str
        Everything applied to the file, in order: ``--set`` values, sweep values, solver, preset.
    sweep : dict
        Sweep key -> value of this run.
    solver : str
        Requested solver, or ``auto``.
    preset : str
        Tolerance preset.
    folder : str
        Output folder name (under the batch's ``--out``); contains a short key.
    resolved : dict
        The resolved config (JSON data), stored with the row.
    """

    key: str
    problem: str
    config: str
    name: str
    app: str
    overrides: tuple[str, ...]
    sweep: dict = field(default_factory=dict)
    solver: str = AUTO
    preset: str = "default"
    folder: str = ""
    resolved: dict = field(default_factory=dict, repr=False)

    def to_json(self) -> dict:
        """Plain data (for a child process or a Dask task)."""
        d = asdict(self)
        d["overrides"] = list(self.overrides)
        return d

    @classmethod
    def from_json(cls, d: dict) -> RunSpec:
        d = dict(d)
        d["overrides"] = tuple(d.get("overrides") or ())
        return cls(**d)

    @property
    def label(self) -> str:
        """Short human description: ``name [k=2] SCS/default``."""
        sw = " ".join(f"{k.rsplit('.', 1)[-1]}={_short_value(v)}" for k, v in self.sweep.items())
        return f"{self.name}{' ' + sw if sw else ''} {self.solver}/{self.preset}"


def _short_value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:g}"
    if isinstance(v, list):
        return "x".join(_short_value(x) for x in v)
    return str(v)


def _canonical(data: Any) -> str:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=True)


def _version() -> str:
    import singval

    return str(singval.__version__)


def identity(resolved: dict, solver: str, preset: str, version: str | None = None) -> dict:
    """The data the run key hashes."""
    return {"config": resolved, "solver": solver, "preset": preset, "singval": version or _version()}


def run_key(resolved: dict, solver: str, preset: str, version: str | None = None) -> str:
    """SHA-256 (hex) of the run's identity."""
    return hashlib.sha256(_canonical(identity(resolved, solver, preset, version)).encode()).hexdigest()


def problem_key(resolved: dict) -> str:
    """SHA-256 (hex) of the resolved config without its ``solver`` and ``description`` entries."""
    data = {k: v for k, v in resolved.items() if k not in ("solver", "description")}
    return hashlib.sha256(_canonical(data).encode()).hexdigest()


# -------------------------------------------------------------------------------------------- parsing


def _split_top(text: str, sep: str) -> list[str]:
    """Split on ``sep`` outside brackets/braces and quotes."""
    parts: list[str] = []
    cur: list[str] = []
    depth, quote = 0, ""  # quote: the open quote character, "" outside quotes
    for ch in text:
        if quote:
            cur.append(ch)
            if ch == quote:
                quote = ""
            continue
        if ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == sep and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return parts


def parse_list(items: Iterable[str] | None, what: str = "value") -> list[str]:
    """``["SCS,CLARABEL", "MOSEK"]`` → ``["SCS", "CLARABEL", "MOSEK"]`` (order kept, duplicates dropped)."""
    out: list[str] = []
    for item in items or ():
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                raise ConfigError(f"empty {what} in {item!r}; separate names with commas, e.g. SCS,CLARABEL")
            if part not in out:
                out.append(part)
    return out


def parse_sweep(text: str) -> Sweep:
    """Parse ``--sweep key=v1,v2,...`` (values are YAML; ``;`` separates values that contain commas).

    Raises
    ------
    ConfigError
        No ``=``, no values, an empty value, a value that is not YAML, or a repeated value.
    """
    if "=" not in text:
        raise ConfigError(f"--sweep {text!r}: expected key=v1,v2,... (e.g. constraints.0.k=1.5,2,3)")
    key, raw = text.split("=", 1)
    key = key.strip()
    raws = raw.split(";") if ";" in raw else _split_top(raw, ",")
    raws = [r.strip() for r in raws]
    if not raw.strip() or any(not r for r in raws):
        raise ConfigError(f"--sweep {text!r}: empty value; give values separated by ',' (or ';' when the values "
                          "contain commas, e.g. mesh.counts=[15,3,3];[30,5,5])")
    values = []
    for r in raws:
        try:
            ov = parse_override(f"{key}={r}")
        except ConfigError as exc:
            raise ConfigError(str(exc).replace("--set", "--sweep", 1)) from None
        values.append(ov.value)
    seen = [json.dumps(v, sort_keys=True) for v in values]
    if len(set(seen)) != len(seen):
        raise ConfigError(f"--sweep {text!r}: a value is repeated")
    return Sweep(key=".".join(str(p) for p in parse_override(f"{key}=0").path), values=tuple(values))


def _has_key(data: Any, path: Sequence[str | int]) -> str | None:
    """None when ``path`` exists in ``data``; else why not."""
    cur = data
    for depth, part in enumerate(path):
        where = ".".join(map(str, path[:depth])) or "the top level"
        if isinstance(cur, list):
            if not isinstance(part, int):
                return f"{where} is a list (index it with a number)"
            if not 0 <= part < len(cur):
                return f"{where} has {len(cur)} item(s)"
            cur = cur[part]
        elif isinstance(cur, dict):
            if part not in cur:
                return f"{where} has no key {part!r}"
            cur = cur[part]
        else:
            return f"{where} is the value {cur!r}"
    return None


def _folder_name(name: str, sweep: dict, solver: str, preset: str, key: str) -> str:
    parts = [name]
    tag = "_".join(f"{k.rsplit('.', 1)[-1]}{_short_value(v)}" for k, v in sweep.items())
    tag = _LABEL_RE.sub("_", tag).strip("_")[:48]
    if tag:
        parts.append(tag)
    parts += [_LABEL_RE.sub("_", solver), preset, key[:10]]
    return "-".join(parts)


def _checked_sweeps(sweeps: Sequence[Sweep | str], presets: Sequence[str]) -> list[Sweep]:
    """The sweeps parsed, none swept twice; every preset known."""
    parsed = [parse_sweep(s) if isinstance(s, str) else s for s in sweeps]
    keys = [s.key for s in parsed]
    dup = {k for k in keys if keys.count(k) > 1}
    if dup:
        raise ConfigError(f"--sweep {sorted(dup)[0]}: swept twice; give all its values in one --sweep")
    for p in presets:
        if p not in PRESET_NAMES:
            raise ConfigError(f"unknown tolerance preset {p!r}; use low, default or high")
    return parsed


def _has_sweep_keys(path: Path, sweeps: list[Sweep], overrides: Sequence[str], skip_missing: bool,
                    warn: list[str] | None) -> bool:
    """Whether the config has every swept key; if not, fail or (``skip_missing``) note it and say no."""
    data = config_dict(load_config(path, overrides=list(overrides)))
    missing = [(s.key, why) for s in sweeps
               if (why := _has_key(data, parse_override(f"{s.key}=0").path)) is not None]
    if not missing:
        return True
    k, why = missing[0]
    msg = f"--sweep {k}: the config {path} has no key {k} ({why})"
    if not skip_missing:
        raise ConfigError(msg + "; sweep only configs that have it, or pass --skip-missing to leave such "
                          "configs out")
    if warn is not None:
        warn.append(msg + "; config left out (--skip-missing)")
    return False


def _run_spec(path: Path, ovs: list[str], sweep: dict[str, Any], solver: str | None, preset: str | None) -> RunSpec:
    """One run: the config with the overrides, then the solver and preset, resolved and keyed."""
    if solver is not None:
        ovs.append(f"solver.name={solver.upper()}")
    if preset is not None:
        ovs.append(f"solver.tolerance={preset}")
    cfg = load_config(path, overrides=ovs)
    resolved = config_dict(cfg)
    slabel = (cfg.solver.name or AUTO)
    slabel = slabel.upper() if slabel != AUTO else AUTO
    pname = cfg.solver.tolerance
    key = run_key(resolved, slabel, pname)
    name = cfg.name or cfg.app
    return RunSpec(key=key, problem=problem_key(resolved), config=str(path.resolve()), name=name,
                   app=cfg.app, overrides=tuple(ovs), sweep=sweep, solver=slabel, preset=pname,
                   folder=_folder_name(name, sweep, slabel, pname, key), resolved=resolved)


def plan_batch(
    configs: Sequence[str | Path],
    *,
    solvers: Sequence[str] = (),
    presets: Sequence[str] = (),
    sweeps: Sequence[Sweep | str] = (),
    overrides: Sequence[str] = (),
    skip_missing: bool = False,
    warn: list[str] | None = None,
) -> list[RunSpec]:
    """The cartesian product configs × sweep values × solvers × presets, each resolved and keyed.

    Parameters
    ----------
    configs : paths
        YAML configs.
    solvers : names
        Empty: each config's own ``solver.name`` (``auto`` when null). Names are not checked here.
    presets : names
        ``low``/``default``/``high``; empty: each config's ``solver.tolerance``.
    sweeps : Sweep or str
        ``key=v1,v2,...``; several sweeps multiply.
    overrides : str
        ``--set`` values applied to every config before the sweeps.
    skip_missing : bool
        Leave out (with a note in ``warn``) the configs that lack a sweep key instead of failing.
    warn : list, optional
        Receives notes for the user.

    Returns
    -------
    list of RunSpec
        In the order config, sweep values (first sweep slowest), solver, preset; duplicate keys
        (e.g. the same config given twice) appear once.

    Raises
    ------
    ConfigError
        A config or override that does not validate, a sweep key the config lacks (naming both),
        an unknown preset, a key swept twice.
    """
    parsed = _checked_sweeps(sweeps, presets)
    if not configs:
        raise ConfigError("no config given")
    out: list[RunSpec] = []
    seen: set[str] = set()
    solver_list: list[str | None] = list(solvers) or [None]
    preset_list: list[str | None] = list(presets) or [None]
    for path in map(Path, configs):
        if not _has_sweep_keys(path, parsed, overrides, skip_missing, warn):
            continue
        combos = list(itertools.product(*[s.values for s in parsed])) if parsed else [()]
        for values in combos:
            sweep = {s.key: v for s, v in zip(parsed, values, strict=False)}
            sweep_ov = [s.override(v) for s, v in zip(parsed, values, strict=False)]
            for solver in solver_list:
                for preset in preset_list:
                    spec = _run_spec(path, list(overrides) + sweep_ov, sweep, solver, preset)
                    if spec.key not in seen:
                        seen.add(spec.key)
                        out.append(spec)
    return out


def check_solvers(specs: Sequence[RunSpec]) -> None:
    """Every requested solver is usable here.

    Raises
    ------
    ConfigError
        Naming the unknown solver and listing the usable ones.
    """
    from singval.solvers import usable_solvers

    usable = usable_solvers()
    for s in specs:
        if s.solver != AUTO and s.solver.upper() not in usable:
            from singval.solvers.registry import unusable_solvers

            why = unusable_solvers().get(s.solver.upper())
            extra = f" (installed but not usable here: {why})" if why else ""
            raise ConfigError(f"unknown solver {s.solver!r}{extra} (requested for {s.name}); installed and usable "
                              f"here: {', '.join(usable) or 'none'}")
