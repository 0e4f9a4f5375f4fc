"""Progress bars: tqdm in Jupyter (or when asked), nothing on a terminal by default."""

from __future__ import annotations

import pytest

from singval.progressbar import ProgressBar, in_notebook, progress_enabled


def test_resolution_order(monkeypatch):
    monkeypatch.delenv("SINGVAL_PROGRESS", raising=False)
    assert not in_notebook()  # pytest is not a Jupyter kernel
    assert progress_enabled() is False
    assert progress_enabled(True) is True
    monkeypatch.setenv("SINGVAL_PROGRESS", "1")
    assert progress_enabled() is True and progress_enabled(False) is False
    monkeypatch.setenv("SINGVAL_PROGRESS", "off")
    assert progress_enabled() is False


def test_a_bar_counts_and_shows_its_facts(capsys):
    with ProgressBar(3, "solve", progress=True) as bar:
        assert bar.active
        for i in range(3):
            bar.update(objective=1.0 / (i + 1), phase="main")
    err = capsys.readouterr().err
    assert "3/3" in err and "solve" in err and "objective=0.333333" in err
    assert not bar.active  # closed by the context manager


def test_a_disabled_bar_prints_nothing(capsys):
    bar = ProgressBar(3, "solve", progress=False)
    bar.update(objective=1.0)
    bar.close()
    assert not bar.active and capsys.readouterr().err == ""


def test_notebook_batch_progress_counts_runs(capsys):
    from singval.runs.batch.progress import NotebookBatchProgress

    p = NotebookBatchProgress()
    p.start(2, skipped=1, executor="local")
    p.started("a")
    p.finished("a", {"status": "certified"}, failed=False)
    p.finished("b", {"status": "crashed"}, failed=True)
    p.close()
    assert (p.done, p.failed) == (1, 1)
    err = capsys.readouterr().err
    assert "2/2" in err and "b: crashed" in err


@pytest.mark.parametrize("value", ["yes", "true", "ON"])
def test_env_spellings(monkeypatch, value):
    monkeypatch.setenv("SINGVAL_PROGRESS", value)
    assert progress_enabled()


def test_solve_advances_a_bar_once_per_solve(capsys):
    """sv.solve(progress=True): one bar step per recorded solve, with the objective beside it."""
    import cvxpy as cp
    import numpy as np

    import singval as sv

    T = np.random.default_rng(2).standard_normal((10, 3, 3))
    X = cp.Variable((10, 3, 3))
    prob = cp.Problem(cp.Minimize(cp.sum_squares(X - T)), [sv.sigma_max(X) <= 1.5, sv.sigma_min(X) >= 0.5])
    res = sv.solve(prob, solver="CLARABEL", progress=True)
    err = capsys.readouterr().err
    n = len(res.iterations)
    assert f"{n}/50" in err and "singval CLARABEL" in err and f"{res.iterations[-1].objective:.6g}" in err
    sv.solve(prob, solver="CLARABEL", progress=False)
    assert capsys.readouterr().err == ""
