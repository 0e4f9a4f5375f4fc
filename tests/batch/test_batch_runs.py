"""Real batches on the tiniest bar: rows, folders, resuming, report, compare, failures, the Dask path."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from matplotlib import image as mpimg

from singval.runs.batch.plan import plan_batch

from .conftest import BAR, TINY, cli, fault_env, rows
from .stops import interrupt_mid_run, kill_9_mid_batch

SWEEP = ["--sweep", "constraints.0.k=2,3"]
SOLVERS = ["--solvers", "SCS,CLARABEL"]


@pytest.fixture(scope="module")
def local_batch(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    args = ["batch", BAR, *SOLVERS, *SWEEP, *TINY, "--out", d / "runs", "--db", d / "r.sqlite", "--workers", "2"]
    first = cli(*args)
    return d, args, first, None


def test_batch_writes_one_row_and_folder_per_run(local_batch):
    d, _, first, _ = local_batch
    assert first.exit_code == 0, first.output
    rs = rows(d / "r.sqlite")
    assert len(rs) == 4
    specs = plan_batch([BAR], solvers=["SCS", "CLARABEL"], sweeps=["constraints.0.k=2,3"],
                       overrides=["mesh.counts=[5,2,2]", "loop.max_iters=3"])
    assert {r["run_key"] for r in rs} == {s.key for s in specs}
    for r in rs:
        assert r["status"] == "certified", r["error"]
        assert r["solver"] in ("SCS", "CLARABEL") and r["solver_version"] and r["preset"] == "default"
        assert r["objective"] > 0 and r["iterations"] >= 1 and r["total_time"] > 0 and r["compile_time"] >= 0
        assert r["n_elements"] == 24 and r["certified"] == 1 and r["flips"] == 0
        assert r["max_distortion"] <= json.loads(r["config_json"])["constraints"][0]["k"] * (1 + 1e-4)
        folder = Path(r["output_path"])
        assert folder.parent == d / "runs" and r["run_key"][:10] in folder.name
        assert {"result.json", "run.log", "render.png", "mesh.vtu"} <= {p.name for p in folder.iterdir()}
        assert json.loads(r["settings"])  # the preset's solver options
        assert len(json.loads(r["distortion_percentiles"])) == 101
    assert not [p for p in (d / "runs").iterdir() if ".partial-" in p.name]
    assert "4 run (4 certified)" in first.output


def test_rerun_skips_everything(local_batch):
    d, args, _, _ = local_batch
    before = rows(d / "r.sqlite")
    logs = {p: p.stat().st_mtime_ns for p in (d / "runs" / "_logs").iterdir()}
    again = cli(*args)
    assert again.exit_code == 0, again.output
    assert "4 skipped" in again.output and "0 run" in again.output
    assert rows(d / "r.sqlite") == before
    assert {p: p.stat().st_mtime_ns for p in (d / "runs" / "_logs").iterdir()} == logs  # no run process started


def test_dry_run_lists_the_plan(local_batch):
    _, args, _, _ = local_batch
    r = cli(*args, "--dry-run", "--sweep", "loop.tol=1.0e-4")
    assert r.exit_code == 0, r.output
    assert r.output.count("skip") == 0 and r.output.count("run:new") == 4  # another sweep: other runs


def test_report(local_batch, tmp_path):
    d, _, _, _ = local_batch
    r = cli("report", "--db", d / "r.sqlite", "--out", tmp_path / "rep")
    assert r.exit_code == 0, r.output
    md = (tmp_path / "rep" / "report.md").read_text()
    page = (tmp_path / "rep" / "report.html").read_text()
    assert "shifted geo. mean time (shift 10 s)" in md and "| SCS |" in md and "| CLARABEL |" in md
    assert "100% (2/2)" in md and "<table>" in page and "performance_profile.png" in page
    links = re.findall(r"\]\(([^)]+render\.png)\)", md)
    assert len(links) == 4 and all(not Path(p).is_absolute() and (tmp_path / "rep" / p).is_file() for p in links)
    for png in ("time_vs_size.png", "performance_profile.png", "distortion.png"):
        img = mpimg.imread(tmp_path / "rep" / png)
        assert img.shape[0] > 300 and img.shape[1] > 500 and img[..., :3].std() > 0.05  # a picture, not blank


def test_compare_reuses_the_store(local_batch):
    d, _, _, _ = local_batch
    r = cli("compare", BAR, *SOLVERS, *TINY, "--set", "constraints.0.k=2", "--db", d / "r.sqlite",
            "--out", d / "runs")
    assert r.exit_code == 0, r.output
    assert "2 run(s) planned, 2 already in the results" in r.output
    assert "SCS" in r.output and "CLARABEL" in r.output and "best" in r.output and "certified" in r.output
    assert len(rows(d / "r.sqlite")) == 4


def test_kill_9_mid_batch_leaves_no_half_row_and_rerun_completes(tmp_path, monkeypatch):
    kill_9_mid_batch(tmp_path, monkeypatch, [])


@pytest.mark.parametrize("how", ["ctrl-c", "sigterm"])
def test_ctrl_c_records_nothing_and_cleans_up(tmp_path, monkeypatch, how):
    """Ctrl-C or ``kill PID`` of a local batch mid-run (:func:`.stops.interrupt_mid_run`)."""
    interrupt_mid_run(tmp_path, monkeypatch, how, [])


def test_crash_recorded_and_batch_goes_on(tmp_path, monkeypatch):
    fault_env(monkeypatch, "segv", "2")  # the k=2 run dies of SIGSEGV inside the app
    db, out = tmp_path / "r.sqlite", tmp_path / "runs"
    args = ["batch", BAR, "--solvers", "CLARABEL", "--sweep", "constraints.0.k=1.5,2", *TINY, "--out", out,
            "--db", db, "--workers", "2"]
    r = cli(*args)
    assert r.exit_code == 1, r.output
    by_k = {json.loads(x["sweep"])["constraints.0.k"]: x for x in rows(db)}
    assert set(by_k) == {1.5, 2}
    assert by_k[2]["status"] == "crashed" and "SIGSEGV" in by_k[2]["error"] and by_k[2]["exit_code"] == -11
    assert by_k[2]["output_path"] is None
    assert by_k[1.5]["status"] == "infeasible" and "Phase-I" in by_k[1.5]["error"]  # a failing run, recorded
    assert Path(by_k[1.5]["output_path"], "result.json").is_file()
    assert [p for p in out.iterdir() if ".partial-" in p.name]  # what a segfault leaves behind
    # recorded failures are kept on rerun, and run again with --retry-failed (the crash's staging is cleaned)
    again = cli(*args)
    assert again.exit_code == 0 and "2 skipped" in again.output, again.output
    monkeypatch.delenv("SINGVAL_BATCH_CHILD")
    retry = cli(*args, "--retry-failed")
    assert retry.exit_code == 0, retry.output
    assert "1 skipped" in retry.output and "1 run (1 certified)" in retry.output
    assert len(rows(db)) == 2
    assert not [p for p in out.iterdir() if ".partial-" in p.name]


def test_dask_joined_local_cluster_same_rows(local_batch, tmp_path, dask_available):
    """A real LocalCluster of 2 workers, joined with --scheduler: the same rows as the local executor."""
    if not dask_available:
        pytest.skip("dask.distributed not installed (pip install 'singval[dask]')")
    from distributed import LocalCluster

    d, _, _, _ = local_batch
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        args = ["batch", BAR, *SOLVERS, "--sweep", "constraints.0.k=2", *TINY, "--out", tmp_path / "runs",
                "--db", tmp_path / "r.sqlite", "--scheduler", cluster.scheduler_address]
        r = cli(*args)
    assert r.exit_code == 0, r.output
    assert f"scheduler {cluster.scheduler_address} (2 workers)" in r.output
    local = {x["run_key"]: x for x in rows(d / "r.sqlite")}
    dask = {x["run_key"]: x for x in rows(tmp_path / "r.sqlite")}
    assert len(dask) == 2 and set(dask) <= set(local)
    for k in dask:  # seeded and deterministic: the same numbers in another process on another executor
        for col in ("status", "objective", "max_distortion", "iterations", "solver_iterations", "n_elements"):
            assert local[k][col] == dask[k][col], (col, local[k][col], dask[k][col])
        assert Path(dask[k]["output_path"]).parent == tmp_path / "runs"


def test_dask_own_local_cluster_starts_and_stops(local_batch, dask_available):
    """--executor dask without --scheduler starts (and closes) a LocalCluster; nothing new to run here."""
    if not dask_available:
        pytest.skip("dask.distributed not installed (pip install 'singval[dask]')")
    _, args, _, _ = local_batch
    r = cli(*args, "--executor", "dask", "--workers", "2")
    assert r.exit_code == 0, r.output
    assert "LocalCluster of 2 single-threaded workers" in r.output and "4 skipped" in r.output
