"""Shared fixture of the run tests: run one config through ``run_config`` while keeping the app's own result."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from singval.runs import apps as run_apps
from singval.runs import run_config


def _run_capturing(app: str, config: Path, out: Path, captured: dict, env: dict[str, str] | None = None):
    """``run_config(config, out=out)`` with ``captured["result"]`` set to what the ``app`` runner returned.

    Returns the outcome and the written ``result.json`` (parsed).
    """
    real = run_apps.RUNNERS[app]

    def capture(cfg, inputs, progress):
        captured["result"] = real.run(cfg, inputs, progress)
        return captured["result"]

    with pytest.MonkeyPatch.context() as mp:
        for key, value in (env or {}).items():
            mp.setenv(key, value)
        mp.setitem(run_apps.RUNNERS, app, dataclasses.replace(real, run=capture))
        outcome = run_config(config, out=out, quiet=True)
    return outcome, json.loads((out / "result.json").read_text())


@pytest.fixture(scope="session")
def run_capturing():
    """:func:`_run_capturing`, for module-scoped fixtures that run a config once."""
    return _run_capturing
