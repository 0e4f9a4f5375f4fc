"""Pieces that test folders share (imported by putting ``tests/`` on ``sys.path``, like ``importgraph``).

* :func:`tiny_deformation`: the YAML of a tiny bent bar (a deformation run of a few seconds);
* :func:`write_config`, :func:`config_error`, :func:`check_error_at`, :func:`check_invalid_run`: a config
  file, the one-line error it gives, where it points, and the run it refuses;
* :func:`check_certified_folder`: a run that certified and wrote its complete folder;
* :func:`rx`, :func:`ry`: rotations about x and y, written out (independent of singval);
* :func:`db_rows`, :func:`exclusive_lock`: a results database read with plain ``sqlite3`` (independent of
  singval's own store), and held locked by another connection.
"""

from __future__ import annotations

import sqlite3
import textwrap
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from singval.config import load_config
from singval.errors import ConfigError
from singval.runs import run_config


def tiny_deformation(counts: str = "4, 2, 2", moved_from: int = 4, angle: int = 45, k: float = 1.3,
                     max_iters: int = 8) -> str:
    """A deformation config: bar of ``counts`` vertices, x <= 1 fixed, x >= ``moved_from`` turned by ``angle``
    degrees about x, ARAP under bcd(``k``) from the AAAP map, at most ``max_iters`` loop iterations."""
    return f"""\
app: deformation
mesh: {{generate: bar, counts: [{counts}]}}
handles:
  - {{name: fixed, box: {{max: [1, null, null]}}}}
  - name: moved
    box: {{min: [{moved_from}, null, null]}}
    transform: {{rotate: [[x, {angle}]]}}
energy: arap
constraints: [{{type: bcd, k: {k:g}}}]
init: aaap
loop: {{max_iters: {max_iters}}}
"""


def db_rows(db: Path) -> list[dict]:
    """Every row of the ``runs`` table of ``db``, ordered by run key (plain sqlite3)."""
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    try:
        return [dict(r) for r in con.execute("SELECT * FROM runs ORDER BY run_key")]
    finally:
        con.close()


@contextmanager
def exclusive_lock(db: Path) -> Iterator[None]:
    """Hold an exclusive lock on the SQLite database ``db`` from another connection while inside."""
    holder = sqlite3.connect(db, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        yield
    finally:
        holder.execute("ROLLBACK")
        holder.close()


def write_config(folder: Path, text: str, name: str = "cfg.yaml") -> Path:
    """``text`` (dedented) written to ``folder / name``."""
    p = folder / name
    p.write_text(textwrap.dedent(text))
    return p


def config_error(path: Path, overrides: Sequence[str] = ()) -> str:
    """The :class:`~singval.errors.ConfigError` message of loading ``path``; checks it is one plain line."""
    with pytest.raises(ConfigError) as info:
        load_config(path, overrides=overrides)
    msg = str(info.value)
    assert "\n" not in msg, "config errors are one line"
    assert "Traceback" not in msg
    return msg


def check_error_at(path: Path, msg: str, line: int, key: str, words: Sequence[str] = ()) -> None:
    """``msg`` points at ``path``'s ``line`` and ``key`` (``path:line: key: ...``) and holds every word."""
    assert msg.startswith(f"{path}:{line}: {key}: "), msg
    for w in words:
        assert w in msg, msg


def check_invalid_run(config: Path, where: int, expected: str) -> None:
    """``run_config(config)`` refuses it: exit 2, status invalid, a message ``config:where: ...expected...``
    and nothing written beside the config."""
    folder = config.parent
    o = run_config(config, out=folder / "o", quiet=True)
    assert o.exit_code == 2 and o.status == "invalid" and o.out_dir is None
    assert o.message.startswith(f"{config}:{where}: ") and expected in o.message, o.message
    assert sorted(q.name for q in folder.iterdir()) == [config.name]


def check_certified_folder(outcome: Any, result: dict, app: str, files: set[str]) -> None:
    """The run of ``app`` certified (exit 0) and left its folder with at least ``files``, no staging left."""
    assert outcome.status == "certified" and outcome.exit_code == 0, outcome.message
    assert {p.name for p in outcome.out_dir.iterdir()} >= files
    assert not [p for p in outcome.out_dir.parent.iterdir() if ".partial-" in p.name]
    assert result["status"] == "certified" and result["app"] == app and result["exit_code"] == 0


def rx(degrees: float) -> np.ndarray:
    """Rotation by ``degrees`` about x, shape (3, 3)."""
    a = np.radians(degrees)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def ry(degrees: float) -> np.ndarray:
    """Rotation by ``degrees`` about y, shape (3, 3)."""
    b = np.radians(degrees)
    return np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
