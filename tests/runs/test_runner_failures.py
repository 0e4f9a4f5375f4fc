"""Two latent bugs of ``run_config`` (issue 14): a runner returning no result, a certificate without a worst
violation."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from singval.runs import runner as runner_mod
from singval.runs.runner import _success_message

TINY = """\
app: deformation
mesh: {generate: bar, counts: [3, 2, 2]}
handles:
  - {name: fixed, box: {max: [1, null, null]}}
energy: arap
constraints: [{type: bcd, k: 1.3}]
loop: {max_iters: 2}
"""


def test_a_runner_that_returns_nothing_is_a_clear_error_and_leaves_no_folder(tmp_path, monkeypatch):
    """It used to fail with UnboundLocalError on ``extra_err`` (only the except branches set it)."""
    real = runner_mod.get_runner

    def no_result(app):
        return dataclasses.replace(real(app), run=lambda cfg, inputs, progress: None)

    monkeypatch.setattr(runner_mod, "get_runner", no_result)
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="deformation runner returned no result"):
        runner_mod.run_config(cfg, out=out, quiet=True)
    assert not out.exists() and [p.name for p in Path(tmp_path).iterdir()] == ["tiny.yaml"]


def test_bound_violated_message_without_a_worst_violation():
    """It used to raise TypeError formatting ``None`` with ``:.3g``."""
    cert = {"max_distortion": 2.5, "flips": 0, "min_sigma_min": 0.4, "max_sigma_max": 1.0, "rtol": 1e-4}
    msg = _success_message("bound_violated", {"certificate": cert, "iterations": 3})
    assert msg.startswith("BOUND VIOLATED: max distortion 2.5, flips 0") and "worst violation n/a" in msg
    msg = _success_message("bound_violated", {"certificate": {**cert, "worst_violation": 0.01234}, "iterations": 3})
    assert "worst violation 0.0123 (rtol 0.0001)" in msg
