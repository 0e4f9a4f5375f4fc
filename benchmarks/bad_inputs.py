"""Bad inputs and the message each gets: YAML configs, meshes, the CLI and the Python API.

    .venv/bin/python benchmarks/bad_inputs.py        # writes benchmarks/results/bad_inputs.md

Every case runs in this process (CLI cases through typer's CliRunner). A case is *clear* when the CLI
exits 2 with one ``error:`` line and no traceback, or the API raises a ``singval.errors`` exception
with a one-line message. The table lists input -> exit code / exception -> message -> time of the call
(the bound the user waits for the answer; process start-up and imports not included).
"""

from __future__ import annotations

import argparse
import errno
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from typer.testing import CliRunner  # noqa: E402

from singval.cli import app  # noqa: E402
from singval.errors import SingvalError  # noqa: E402

BAR = ROOT / "configs" / "bar_arap_bcd.yaml"
TINY = ["--set", "mesh.counts=[5,2,2]", "--set", "loop.max_iters=3"]


def bomb(levels: int = 9) -> str:
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines + ["app: deformation"]) + "\n"


class Cases:
    def __init__(self, work: Path) -> None:
        self.work = work
        self.rows: list[dict] = []

    def file(self, name: str, content: str | bytes) -> Path:
        p = self.work / name
        p.parent.mkdir(parents=True, exist_ok=True)
        (p.write_bytes if isinstance(content, bytes) else p.write_text)(content)
        return p

    def cli(self, area: str, what: str, *args: object) -> None:
        t0 = time.perf_counter()
        r = CliRunner().invoke(app, [str(a) for a in args])
        dt = time.perf_counter() - t0
        lines = [ln for ln in r.output.splitlines() if ln.strip()]
        err = [ln for ln in lines if ln.startswith("error:")]
        usage = [ln.strip(" │") for ln in lines if "Invalid value" in ln]  # click's own option checks
        msg = err[-1] if err else (usage[0] if usage else (lines[-1] if lines else repr(r.exception)))
        err = err or usage
        clear = r.exit_code == 2 and "Traceback" not in r.output and (
            r.exception is None or isinstance(r.exception, SystemExit))
        self.rows.append({"area": area, "input": what, "outcome": f"exit {r.exit_code}", "message": msg,
                          "clear": bool(clear and err), "seconds": dt})

    def api(self, area: str, what: str, fn: Callable[[], object]) -> None:
        t0 = time.perf_counter()
        try:
            fn()
        except Exception as exc:
            dt = time.perf_counter() - t0
            msg = str(exc)
            self.rows.append({"area": area, "input": what, "outcome": type(exc).__name__,
                              "message": msg.splitlines()[0] if msg else "", "seconds": dt,
                              "clear": isinstance(exc, SingvalError) and "\n" not in msg.strip()})
            return
        self.rows.append({"area": area, "input": what, "outcome": "no error", "message": "", "clear": False,
                          "seconds": time.perf_counter() - t0})


def yaml_cases(c: Cases) -> None:
    out = c.work / "o"
    good = BAR.read_text()
    for what, text in [
        ("9-level alias bomb (billion laughs)", bomb()),
        ("list nested 200 deep", "app: deformation\nx: " + "[" * 200 + "]" * 200 + "\n"),
        ("1500 aliases to one value", "app: deformation\na: &a 1\nb: [" + ", ".join(["*a"] * 1500) + "]\n"),
        ("recursive alias", "app: deformation\nx: &a [*a]\n"),
        ("2 MB config", good + "#" * (2 << 20) + "\n"),
        ("empty file", ""),
        ("only a comment", "# nothing\n"),
        ("a list at the top level", "- app: deformation\n"),
        ("a scalar at the top level", "deformation\n"),
        ("unclosed bracket", "app: deformation\nmesh: {generate: bar, counts: [5, 2, 2}\n"),
        ("tab indentation", "app: deformation\nmesh:\n\tgenerate: bar\n"),
        ("duplicate key", good + "energy: arap\n"),
        ("unknown key (typo)", good.replace("energy:", "energyy:")),
        ("missing app:", good.replace("app: deformation", "")),
        ("unknown app", good.replace("app: deformation", "app: deformatoin")),
        ("k below 1", good.replace("k: 2", "k: 0.5")),
        ("k not a number", good.replace("k: 2", "k: two")),
        ("k = .nan", good.replace("k: 2", "k: .nan")),
        ("unknown energy", good.replace("energy: arap", "energy: arapp")),
        ("mesh counts of the wrong length", good.replace("counts: [15, 3, 3]", "counts: [15, 3]")),
        ("a mapping used as a key", "app: deformation\n? {a: 1}\n: 2\n"),
        ("python object tag", "app: !!python/object/apply:os.system [ls]\n"),
        ("run name with a path in it", good.replace("name: bar_arap_bcd", "name: ../../etc")),
    ]:
        c.cli("YAML", what, "validate", c.file(f"y/{len(c.rows)}.yaml", text))
    c.cli("YAML", "binary file (PNG bytes)", "validate",
          c.file("y/bin.yaml", b"\x89PNG\r\n\x1a\n" + os.urandom(64)))
    c.cli("YAML", "not UTF-8 (Latin-1 text)", "validate",
          c.file("y/latin1.yaml", "app: d\xe9formation\n".encode("latin-1")))
    c.cli("YAML", "config is a folder", "validate", c.work)
    c.cli("YAML", "config file missing", "validate", c.work / "nope.yaml")
    fifo = c.work / "y" / "pipe.yaml"
    os.mkfifo(fifo)
    c.cli("YAML", "config is a named pipe", "validate", fifo)
    c.cli("YAML", "alias bomb given to run", "run", c.file("y/bomb.yaml", bomb()), "--out", out)
    c.cli("YAML", "alias bomb given to batch", "batch", c.work / "y" / "bomb.yaml", "--out", out)
    c.cli("YAML", "alias bomb given to compare", "compare", c.work / "y" / "bomb.yaml", "--out", out)


def mesh_cases(c: Cases) -> None:
    from singval.mesh import load, validate

    good = BAR.read_text()
    block = "mesh:\n  generate: bar\n  counts: [15, 3, 3]"
    assert block in good

    def with_file(name: str, content: str | bytes | None) -> Path:
        m = c.work / "m" / name if content is None else c.file(f"m/{name}", content)
        text = good.replace(block, f"mesh:\n  file: {m}").replace("  extent: [[1, 1, 1], [30, 5, 5]]\n", "")
        return c.file(f"m/{name}.yaml", text)

    c.cli("mesh", "mesh file missing", "validate", "--inputs", with_file("nope.vtu", None))
    c.cli("mesh", "truncated .obj (face with a missing vertex)", "validate", "--inputs",
          with_file("trunc.obj", "v 0 0 0\nv 1 0 0\nf 1 2 3\n"))
    c.cli("mesh", "text that is not a mesh (.msh)", "validate", "--inputs", with_file("junk.msh", "not a mesh\n"))
    c.cli("mesh", "random bytes as .vtu", "validate", "--inputs", with_file("rand.vtu", os.urandom(2048)))
    c.cli("mesh", "a surface where a volume mesh is needed", "validate", "--inputs",
          with_file("surf.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n"))
    c.cli("mesh", "generator counts of 1", "validate", "--inputs",
          c.file("m/c1.yaml", good.replace("counts: [15, 3, 3]", "counts: [1, 3, 3]")))
    c.cli("mesh", "handle box selecting no vertex", "validate", "--inputs",
          c.file("m/nobox.yaml", good.replace("max: [2, null, null]", "max: [-100, null, null]")))
    V = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]])
    c.api("mesh", "validate: NaN coordinate", lambda: validate(np.where(np.eye(4, 3) == 1, np.nan, V), [[0, 1, 2, 3]]))
    c.api("mesh", "validate: index out of range", lambda: validate(V, [[0, 1, 2, 9]]))
    c.api("mesh", "validate: repeated vertex in a tet", lambda: validate(V, [[0, 1, 2, 2]]))
    c.api("mesh", "validate: flat (degenerate) tet", lambda: validate(V * [1, 1, 0], [[0, 1, 2, 3]]))
    c.api("mesh", "validate: inverted tet", lambda: validate(V, [[1, 0, 2, 3]]))
    c.api("mesh", "validate: 5 indices per element", lambda: validate(V, [[0, 1, 2, 3, 0]]))
    c.api("mesh", "load: a folder", lambda: load(c.work))


def cli_cases(c: Cases) -> None:
    out = c.work / "c"
    c.cli("CLI", "--set without '='", "validate", BAR, "--set", "loop.max_iters")
    c.cli("CLI", "--set empty key part", "validate", BAR, "--set", "loop..max_iters=3")
    c.cli("CLI", "--set value that is not YAML", "validate", BAR, "--set", "mesh.counts=[1,2")
    c.cli("CLI", "--set list index out of range", "validate", BAR, "--set", "constraints.5.k=3")
    c.cli("CLI", "--set key below a scalar", "validate", BAR, "--set", "energy.x=1")
    c.cli("CLI", "--set unknown key", "validate", BAR, "--set", "loop.max_iter=3")
    c.cli("CLI", "--set an alias bomb as the value", "validate", BAR, "--set",
          "mesh.counts={" + bomb().replace("\n", ", ").rstrip(", ") + "}")
    c.cli("CLI", "--sweep without '='", "batch", BAR, "--sweep", "constraints.0.k", "--out", out)
    c.cli("CLI", "--sweep key the config lacks", "batch", BAR, "--sweep", "mesh.colour=1,2", "--out", out)
    c.cli("CLI", "--sweep repeated value", "batch", BAR, "--sweep", "constraints.0.k=2,2", "--out", out)
    c.cli("CLI", "unknown solver", "batch", BAR, "--solvers", "NOPE", "--out", out)
    c.cli("CLI", "unknown preset", "batch", BAR, "--presets", "fast", "--out", out)
    c.cli("CLI", "unknown executor", "batch", BAR, *TINY, "--executor", "slurm", "--out", out)
    c.cli("CLI", "--workers 0", "batch", BAR, *TINY, "--workers", "0", "--out", out)
    c.cli("CLI", "--scheduler where nothing listens", "batch", BAR, *TINY, "--scheduler", "tcp://127.0.0.1:1",
          "--connect-timeout", "1", "--out", out)
    c.cli("CLI", "--db is a folder", "batch", BAR, *TINY, "--db", c.work, "--out", out)
    junk = c.file("c/junk.sqlite", b"SQLite format 3\0" + os.urandom(4096))
    c.cli("CLI", "--db corrupt", "batch", BAR, *TINY, "--db", junk, "--out", out)
    import sqlite3

    from singval.runs.batch.store import ResultStore

    newer = c.work / "c" / "newer.sqlite"
    ResultStore(newer).close()
    con = sqlite3.connect(newer)
    con.execute("UPDATE meta SET value = '9' WHERE key = 'schema_version'")
    con.commit()
    con.close()
    c.cli("CLI", "--db from a newer singval", "batch", BAR, *TINY, "--db", newer, "--out", out)
    locked = c.work / "c" / "locked.sqlite"
    ResultStore(locked).close()
    holder = sqlite3.connect(locked, isolation_level=None)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        c.cli("CLI", "--db locked by another process", "batch", BAR, *TINY, "--db", locked, "--db-timeout", "0.5",
              "--out", out)
    finally:
        holder.execute("ROLLBACK")
        holder.close()
    c.cli("CLI", "report of a missing database", "report", "--db", c.work / "none.sqlite")
    existing = c.work / "c" / "exists"
    existing.mkdir(parents=True)
    (existing / "keep.txt").write_text("mine")
    c.cli("CLI", "run --out an existing folder", "run", BAR, *TINY, "--out", existing)
    c.cli("CLI", "run --out an existing non-run folder with --force", "run", BAR, *TINY, "--out", existing, "--force")
    c.cli("CLI", "run --out a file", "run", BAR, *TINY, "--out", c.file("c/afile", "x"))
    c.cli("CLI", "run --solver unknown", "run", BAR, *TINY, "--solver", "NOPE", "--out", out / "r")
    import singval.runs.folder as folder_mod

    real = folder_mod.tempfile.mkdtemp

    def ro(*a, **kw):
        raise OSError(errno.EROFS, os.strerror(errno.EROFS))

    folder_mod.tempfile.mkdtemp = ro
    try:
        c.cli("CLI", "run --out on a read-only file system (injected EROFS)", "run", BAR, *TINY, "--out", out / "ro")
    finally:
        folder_mod.tempfile.mkdtemp = real
    import singval.runs.batch.engine as engine

    real_mkstemp = engine.tempfile.mkstemp

    def full(*a, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    engine.tempfile.mkstemp = full
    try:
        c.cli("CLI", "batch --out on a full file system (injected ENOSPC)", "batch", BAR, *TINY, "--out", out / "f",
              "--db", c.work / "c" / "f.sqlite")
    finally:
        engine.tempfile.mkstemp = real_mkstemp


def api_cases(c: Cases) -> None:
    import cvxpy as cp

    import singval as sv
    from singval.config import load_config, parse_config

    X = cp.Variable((3, 2))
    S = cp.Variable((2, 2))
    c.api("API", "sigma_max of a non-square matrix", lambda: sv.sigma_max(X))
    c.api("API", "sigma_min of a non-square matrix", lambda: sv.sigma_min(X))
    c.api("API", "sigma_max(A) <= -1", lambda: sv.sigma_max(S) <= -1)
    c.api("API", "sigma_min(A) >= nan", lambda: sv.sigma_min(S) >= float("nan"))
    c.api("API", "anchor of the wrong shape", lambda: sv.sigma_min(S, anchor=np.eye(3)))
    c.api("API", "certify a stack of non-square matrices", lambda: sv.certify(np.zeros((2, 3, 4)), sigma_max=1))
    c.api("API", "certify with a negative bound", lambda: sv.certify(np.eye(3), sigma_max=-1))
    c.api("API", "sigma_min with a NaN anchor", lambda: sv.sigma_min(S, anchor=np.full((2, 2), np.nan)))
    c.api("API", "load_config of a missing file", lambda: load_config(c.work / "nope.yaml"))
    c.api("API", "parse_config of an alias bomb", lambda: parse_config(bomb(), source="bomb.yaml"))
    c.api("API", "project_to_rotations of a 2x3 matrix", lambda: sv.project_to_rotations(np.ones((2, 3))))
    c.api("API", "polar of a matrix with NaN", lambda: sv.polar(np.full((3, 3), np.nan)))


def process_times(work: Path) -> list[tuple[str, float, int]]:
    """Wall time of whole ``singval`` processes on the alias bomb, and of ``singval --help`` (start-up only)."""
    b = work / "bomb-process.yaml"
    b.write_text(bomb())
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = []
    for args in (["--help"], ["validate", str(b)], ["run", str(b), "--out", str(work / "p")],
                 ["batch", str(b), "--out", str(work / "p")], ["compare", str(b), "--out", str(work / "p")]):
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "singval.cli", *args], env=env, capture_output=True)
        out.append(("singval " + " ".join(a if a != str(b) else "bomb.yaml" for a in args[:2]),
                    time.perf_counter() - t0, r.returncode))
    return out


def write(rows: list[dict], path: Path, load0: str, load1: str, procs: list[tuple[str, float, int]]) -> None:
    n_clear = sum(r["clear"] for r in rows)
    lines = ["# Bad inputs and their messages", "",
             "Command: `.venv/bin/python benchmarks/bad_inputs.py` (each case in-process: CLI via typer's "
             "CliRunner, API calls directly; seconds = the call, not process start-up).", "",
             f"Load at start: `{load0}`  ", f"Load at end: `{load1}`", "",
             f"**{len(rows)} distinct bad inputs, {n_clear} with a clear message** (CLI: exit 2 and one `error:` "
             "line, no traceback; API: a `singval.errors` exception with a one-line message).", "",
             "| # | area | input | outcome | s | clear | message |", "|---|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        msg = r["message"].replace("|", "\\|").replace(str(Path(tempfile.gettempdir())), "/tmp")
        lines.append(f"| {i} | {r['area']} | {r['input']} | {r['outcome']} | {r['seconds']:.2f} | "
                     f"{'yes' if r['clear'] else '**no**'} | {msg[:400]} |")
    lines += ["", "Whole processes on the 9-level alias bomb (wall time, Python start-up and `import singval` "
              "included: since decision 32 the CLI does not import CVXPY before it needs it; `--help` is the "
              f"start-up alone; load {os.getloadavg()[0]:.1f}):", "",
              "| command | s | exit |", "|---|---|---|"]
    lines += [f"| `{cmd}` | {dt:.2f} | {rc} |" for cmd, dt, rc in procs]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "bad_inputs.md")
    args = ap.parse_args(argv)
    os.environ.setdefault("MPLBACKEND", "Agg")
    load0 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    with tempfile.TemporaryDirectory(prefix="singval-bad-") as tmp:
        c = Cases(Path(tmp))
        for cmd in (["validate", str(BAR)], ["batch", str(BAR), "--dry-run", "--db", f"{tmp}/warm.sqlite"]):
            CliRunner().invoke(app, cmd)  # warm-up: first-use imports are not charged to the first case
        for group in (yaml_cases, mesh_cases, cli_cases, api_cases):
            group(c)
        procs = process_times(Path(tmp))
        load1 = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
        write(c.rows, args.out, load0, load1, procs)
    bad = [r for r in c.rows if not r["clear"]]
    print(f"{len(c.rows)} cases, {len(c.rows) - len(bad)} clear; wrote {args.out}")
    for r in bad:
        print(f"  NOT CLEAR: {r['area']}: {r['input']}: {r['outcome']}: {r['message'][:200]}")
    return 0 if not bad else 1


if __name__ == "__main__":
    raise SystemExit(main())
