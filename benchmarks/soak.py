"""Soak test of ``singval batch`` (not part of ``make test``): a batch of tiny runs under random ``kill -9``
of run processes and of the batch itself, resumed until complete; then every count is checked.

    .venv/bin/python benchmarks/soak.py                     # 200 runs, kills every 2-8 s, 2 workers
    .venv/bin/python benchmarks/soak.py --runs 40 --chaos 300

Each round starts ``singval batch ... --retry-failed`` (its own session, default signal dispositions)
and, every few seconds until ``--chaos`` seconds have passed, ``kill -9``s one of its run processes or
(with probability ``--batch-kill``) the batch process, only while runs are in flight. After a killed
batch, its process group must be empty within the bound (the run processes notice their batch went
away); processes still there are orphans. Rounds go on until a batch exits 0 with every run recorded.

Checked at the end: planned runs, rows, distinct run keys, rows not in the plan, statuses, run folders
(each complete: ``result.json`` readable, every file it lists present), folders without a row
(duplicates), staging / backup leftovers, orphans. The table goes to benchmarks/results/soak.md with
the command and the load (``uptime``) at start and end.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import random
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAR = ROOT / "configs" / "bar_arap_bcd.yaml"
TINY = ["--set", "mesh.counts=[5,2,2]", "--set", "loop.max_iters=2"]
#: Seconds after a batch's death within which its run processes must be gone (child ORPHAN_GRACE is 5 s).
ORPHAN_BOUND = 60.0


def uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def default_signals() -> None:
    for sig in (signal.SIGINT, signal.SIGQUIT, signal.SIGHUP, signal.SIGTERM):
        signal.signal(sig, signal.SIG_DFL)


def procs() -> dict[int, tuple[int, int, str]]:
    """pid -> (ppid, pgid, state) of every process."""
    out = {}
    for st in Path("/proc").glob("[0-9]*/stat"):
        try:
            f = st.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[int(st.parent.name)] = (int(f[1]), int(f[2]), f[0])
    return out


def group_alive(pgid: int) -> list[int]:
    return [p for p, (_, g, s) in procs().items() if g == pgid and s not in ("Z", "X")]


def run_children(pid: int) -> list[int]:
    return [p for p, (pp, _, s) in procs().items() if pp == pid and s not in ("Z", "X")]


def batch_cmd(ks: list[float], out: Path, db: Path, workers: int, solver: str) -> list[str]:
    return [sys.executable, "-m", "singval.cli", "batch", str(BAR), "--solvers", solver, *TINY,
            "--sweep", "constraints.0.k=" + ",".join(f"{k:g}" for k in ks), "--out", str(out), "--db", str(db),
            "--workers", str(workers), "--retry-failed", "--quiet"]


def one_round(cmd: list[str], env: dict, chaos_until: float, rng: random.Random, gap: tuple[float, float],
              batch_kill: float, log) -> dict:
    """One batch, killed at random until ``chaos_until``; returns what happened."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True, preexec_fn=default_signals)
    ev = {"run_kills": 0, "batch_killed": False, "orphans": 0, "rc": None}
    while proc.poll() is None:
        if time.monotonic() >= chaos_until:
            proc.wait()
            break
        try:
            proc.wait(rng.uniform(*gap))
            break
        except subprocess.TimeoutExpired:
            pass
        kids = run_children(proc.pid)
        while not kids and proc.poll() is None and time.monotonic() < chaos_until:
            time.sleep(0.2)  # kill mid-run only: wait until the batch has runs in flight
            kids = run_children(proc.pid)
        if not kids:
            continue
        if rng.random() < batch_kill:
            os.kill(proc.pid, signal.SIGKILL)
            proc.wait()
            ev["batch_killed"] = True
            ev["runs_in_flight"] = len(kids)
            break
        try:
            os.kill(rng.choice(kids), signal.SIGKILL)
            ev["run_kills"] += 1
        except ProcessLookupError:
            pass
    ev["rc"] = proc.returncode
    out = proc.stdout.read().decode(errors="replace") if proc.stdout else ""
    deadline = time.monotonic() + ORPHAN_BOUND
    while group_alive(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    left = group_alive(proc.pid)
    ev["orphans"] = len(left)
    ev["orphan_wait"] = 0.0 if not ev["batch_killed"] else round(time.monotonic() - (deadline - ORPHAN_BOUND), 1)
    for p in left:  # do not leave them on a shared machine
        with contextlib.suppress(ProcessLookupError):
            os.kill(p, signal.SIGKILL)
    ev["seconds"] = round(time.monotonic() - t0, 1)
    ev["tail"] = out.strip().splitlines()[-1:] if out.strip() else []
    log(json.dumps(ev))
    return ev


def check(out: Path, db: Path, n_planned: int) -> dict:
    con = sqlite3.connect(db)
    con.row_factory = sqlite3.Row
    rows = [dict(r) for r in con.execute("SELECT run_key, status, output_path, sweep FROM runs")]
    claims = con.execute("SELECT COUNT(*) FROM claims").fetchone()[0]
    con.close()
    keys = [r["run_key"] for r in rows]
    ks = [json.loads(r["sweep"])["constraints.0.k"] for r in rows]
    folders = [p for p in out.iterdir() if p.is_dir() and not p.name.startswith(("_", "."))]
    referenced = {Path(r["output_path"]).name for r in rows if r["output_path"]}
    complete = 0
    for f in folders:
        try:
            rec = json.loads((f / "result.json").read_text())
            complete += all((f / name).is_file() for name in rec.get("files", []))
        except (OSError, ValueError):
            pass
    statuses: dict[str, int] = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return {"planned": n_planned, "rows": len(rows), "distinct_keys": len(set(keys)), "distinct_k": len(set(ks)),
            "statuses": statuses, "folders": len(folders), "complete_folders": complete,
            "folders_without_row": len({f.name for f in folders} - referenced),
            "rows_without_folder": len(referenced - {f.name for f in folders}),
            "leftovers": len([p for p in out.iterdir() if p.name.startswith(".")]), "claims_left": claims}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--solver", default="CLARABEL")
    ap.add_argument("--chaos", type=float, default=900.0, help="seconds of random kills (then rounds run clean)")
    ap.add_argument("--gap", type=float, nargs=2, default=(2.0, 8.0), help="seconds between kills (uniform)")
    ap.add_argument("--batch-kill", type=float, default=0.3, help="probability that a kill hits the batch")
    ap.add_argument("--seed", type=int, default=18)
    ap.add_argument("--max-rounds", type=int, default=500)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "soak.md")
    ap.add_argument("--keep", action="store_true", help="keep the work folder")
    ap.add_argument("--snapshot", type=Path, metavar="WORK", help="write the table of a soak still running in WORK "
                    "(its rounds so far, the store and folders as they are now) and exit")
    ap.add_argument("--started-as", default=None, help="with --snapshot: the command line the soak was started with")
    args = ap.parse_args(argv)
    if args.snapshot is not None:
        return snapshot(args, argv)
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="singval-soak-"))
    out, db = work / "runs", work / "results.sqlite"
    ks = [round(2.0 + 0.01 * i, 2) for i in range(args.runs)]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.pop("SINGVAL_BATCH_CHILD", None)
    cmd = batch_cmd(ks, out, db, args.workers, args.solver)
    logf = open(work / "soak.log", "w")  # noqa: SIM115

    def log(text: str) -> None:
        print(text, flush=True)
        logf.write(text + "\n")
        logf.flush()

    load0 = uptime()
    log(f"work folder {work}; {load0}")
    t0 = time.monotonic()
    chaos_until = t0 + args.chaos
    rounds: list[dict] = []
    while len(rounds) < args.max_rounds:
        ev = one_round(cmd, env, chaos_until, rng, tuple(args.gap), args.batch_kill, log)
        rounds.append(ev)
        if ev["rc"] == 0 and not ev["batch_killed"]:
            break
    wall = time.monotonic() - t0
    load1 = uptime()
    res = check(out, db, len(ks))
    res.update(rounds=len(rounds), batch_kills=sum(r["batch_killed"] for r in rounds),
               run_kills=sum(r["run_kills"] for r in rounds), orphans=sum(r["orphans"] for r in rounds),
               max_orphan_wait=max([r["orphan_wait"] for r in rounds] or [0]), wall_s=round(wall),
               final_rc=rounds[-1]["rc"] if rounds else None)
    stray = [p for p in procs() if p != os.getpid() and str(work) in _cmdline(p)]
    res["stray_processes_at_end"] = len(stray)
    log(json.dumps(res))
    ok = (res["rows"] == res["distinct_keys"] == res["distinct_k"] == res["planned"] == res["folders"]
          == res["complete_folders"] and not res["folders_without_row"] and not res["rows_without_folder"]
          and not res["leftovers"] and not res["orphans"] and not res["stray_processes_at_end"]
          and res["final_rc"] == 0)
    write_table(args, res, load0, load1, ok, argv)
    logf.close()
    if not args.keep and ok:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if ok else 1


def snapshot(args, argv: list[str] | None) -> int:
    """The table of a soak still running (``--snapshot WORK``): its finished rounds and the store now."""
    work = args.snapshot
    lines = (work / "soak.log").read_text().splitlines()
    load0 = lines[0].split("; ", 1)[1] if lines else "?"
    rounds = [json.loads(ln) for ln in lines[1:] if ln.startswith('{"run_kills"')]
    res = check(work / "runs", work / "results.sqlite", args.runs)
    res.update(rounds=f"{len(rounds)} finished + 1 running", batch_kills=sum(r["batch_killed"] for r in rounds),
               run_kills=sum(r["run_kills"] for r in rounds), orphans=sum(r["orphans"] for r in rounds),
               max_orphan_wait=max([r["orphan_wait"] for r in rounds] or [0]), final_rc="(still running)",
               wall_s="(still running)", stray_processes_at_end="(still running)")
    ok = (res["rows"] == res["distinct_keys"] == res["distinct_k"] and res["folders"] == res["complete_folders"]
          and not res["folders_without_row"] and not res["orphans"])
    args.out = args.out if args.out.name != "soak.md" else args.out
    write_table(args, res, load0, uptime(), ok, argv, partial=True)
    return 0


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def write_table(args, res: dict, load0: str, load1: str, ok: bool, argv: list[str] | None,
                partial: bool = False) -> None:
    cmd = "python benchmarks/soak.py " + " ".join(argv if argv is not None else sys.argv[1:])
    if partial and args.started_as:
        cmd = f"{args.started_as}` (snapshot: `{cmd.strip()}"
    lines = [
        "# Soak: a batch under random kill -9, resumed until complete", "",
        f"Command: `{cmd.strip()}` — {args.runs} runs (bar_arap_bcd, mesh 5x2x2, 2 iterations, "
        f"{args.solver}, one constraints.0.k value per run), {args.workers} workers, a kill every "
        f"{args.gap[0]:g}-{args.gap[1]:g} s for the first {args.chaos:g} s ({args.batch_kill:.0%} of kills hit the "
        "batch, the rest a run process), each round `singval batch ... --retry-failed`.", "",
        f"Load at start: `{load0}`  ", f"Load at {'the snapshot' if partial else 'end'}: `{load1}`", "",
        (f"Snapshot of a soak still running: **{'no invariant broken so far' if ok else 'FAIL'}** (rows, keys, "
         "complete folders, duplicates and orphans as they are now; the remaining runs have no row yet)"
         if partial else f"Result: **{'PASS' if ok else 'FAIL'}**"), "",
        "| quantity | value |", "|---|---|",
    ]
    names = {"planned": "runs planned", "rows": "rows in the store", "distinct_keys": "distinct run keys",
             "distinct_k": "distinct sweep values among the rows", "statuses": "statuses",
             "folders": "run folders", "complete_folders": "complete folders (result.json + every listed file)",
             "folders_without_row": "folders without a row (duplicates)",
             "rows_without_folder": "rows without a folder",
             "leftovers": "staging / backup leftovers", "claims_left": "claims left in the store",
             "rounds": "batch rounds", "batch_kills": "kill -9 of the batch", "run_kills": "kill -9 of a run process",
             "orphans": f"orphan processes (alive {ORPHAN_BOUND:g} s after their batch died)",
             "max_orphan_wait": "longest wait for a killed batch's processes to go (s)",
             "stray_processes_at_end": "processes left at the end", "final_rc": "exit code of the last round",
             "wall_s": "wall time (s)"}
    for k, label in names.items():
        v = res.get(k)
        lines.append(f"| {label} | {json.dumps(v) if isinstance(v, dict) else v} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    raise SystemExit(main())
