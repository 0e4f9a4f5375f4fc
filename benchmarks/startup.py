"""Start-up of whole ``singval`` processes: ``--help``, ``import singval``, ``validate`` of a config, and the
9-level YAML alias bomb (issue 18) given to ``run`` / ``validate`` / ``batch`` / ``compare``.

    .venv/bin/python benchmarks/startup.py [--repeats 5] [--baseline DIR]   # writes benchmarks/results/startup.md

Each command is a fresh ``python -m singval.cli ...`` (or ``python -c "import singval"``) with ``PYTHONPATH``
at this checkout; ``--baseline DIR`` times a second checkout (e.g. ``git archive`` of an older commit) the same
way, interleaved with this one, so the two columns share the machine's load and their ratio is meaningful.
Wall time per process (median of the repeats), exit code, and whether CVXPY was imported by the end.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "configs" / "bar_arap_bcd.yaml"

#: runs the CLI like the console script, then says on stderr whether CVXPY got imported
_CLI = ("import sys, atexit; atexit.register(lambda: sys.stderr.write('\\nCVXPY=%d\\n' % ('cvxpy' in sys.modules)));"
        "from singval.cli import main; sys.argv[0] = 'singval'; raise SystemExit(main(sys.argv[1:]))")


_IMPORT = "import sys, singval; sys.stderr.write('\\nCVXPY=%d\\n' % ('cvxpy' in sys.modules))"


def bomb(levels: int = 9) -> str:
    """Nine aliases to the previous level, ``levels`` times, then ``app: deformation``."""
    lines = ['a0: &a0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, levels)]
    return "\n".join(lines + ["app: deformation"]) + "\n"


def commands(work: Path) -> list[tuple[str, list[str]]]:
    b = work / "bomb.yaml"
    b.write_text(bomb())
    out = str(work / "out")
    return [
        ("import singval", ["-c", _IMPORT]),
        ("singval --help", ["-c", _CLI, "--help"]),
        ("singval validate configs/bar_arap_bcd.yaml", ["-c", _CLI, "validate", str(CONFIG)]),
        ("singval validate bomb.yaml", ["-c", _CLI, "validate", str(b)]),
        ("singval run bomb.yaml", ["-c", _CLI, "run", str(b), "--out", out]),
        ("singval batch bomb.yaml", ["-c", _CLI, "batch", str(b), "--out", out]),
        ("singval compare bomb.yaml", ["-c", _CLI, "compare", str(b), "--out", out]),
    ]


def time_one(tree: Path, args: list[str]) -> tuple[float, int, bool]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, cwd=tree)
    dt = time.perf_counter() - t0
    return dt, r.returncode, "CVXPY=1" in r.stderr


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--baseline", type=Path, help="another checkout to time the same way (its label: --label)")
    ap.add_argument("--label", default="baseline", help="name of the --baseline column")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "startup.md")
    args = ap.parse_args(argv)
    trees = [("this checkout", ROOT)] + ([(args.label, args.baseline.resolve())] if args.baseline else [])
    load0 = uptime()
    times: dict[tuple[str, str], list[float]] = {}
    facts: dict[tuple[str, str], tuple[int, bool]] = {}
    with tempfile.TemporaryDirectory(prefix="singval-startup-") as tmp:
        cmds = commands(Path(tmp))
        for _cmd, a in cmds:  # warm the file cache once per tree
            for _, tree in trees:
                time_one(tree, a)
        for _ in range(args.repeats):
            for cmd, a in cmds:
                for name, tree in trees:
                    dt, rc, cvx = time_one(tree, a)
                    times.setdefault((name, cmd), []).append(dt)
                    facts[(name, cmd)] = (rc, cvx)
    load1 = uptime()
    head = "| command | " + " | ".join(f"{n}: s (exit, CVXPY imported)" for n, _ in trees)
    head += " | ratio |" if len(trees) == 2 else " |"
    lines = ["# Start-up of whole singval processes", "",
             f"Command: `.venv/bin/python benchmarks/startup.py --repeats {args.repeats}"
             + (f" --baseline {args.baseline} --label {args.label}" if args.baseline else "") + "`", "",
             f"Median wall time of {args.repeats} fresh processes per cell, interleaved; Python start-up included.", "",
             f"Load at start: `{load0}`  ", f"Load at end: `{load1}`", "", head,
             "|---|" + "---|" * (len(trees) + (1 if len(trees) == 2 else 0))]
    for cmd, _ in cmds:
        cells, med = [], []
        for name, _ in trees:
            m = statistics.median(times[(name, cmd)])
            rc, cvx = facts[(name, cmd)]
            med.append(m)
            cells.append(f"{m:.2f} ({rc}, {'yes' if cvx else 'no'})")
        ratio = f" {med[1] / med[0]:.1f}x |" if len(trees) == 2 else ""
        lines.append(f"| `{cmd}` | " + " | ".join(cells) + " |" + ratio)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
