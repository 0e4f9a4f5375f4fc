"""An interrupt while the staging folder is being made, or just after, leaves no folder behind.

Seen as ``test_run_stopped_mid_run_leaves_nothing[SIGINT]`` failing (1 in ~12 under load): the test signals as soon
as ``.run.partial-*`` appears, which can be before ``StagedFolder`` has returned to the runner's ``try``.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from singval.runs import folder as folder_mod
from singval.runs import runner as runner_mod
from tests.runs.test_runner_failures import TINY


def _interrupt(*args, **kwargs):
    raise KeyboardInterrupt("SIGINT")


def test_interrupt_inside_the_constructor_leaves_nothing(tmp_path, monkeypatch):
    monkeypatch.setattr(folder_mod, "remove_dead_staging", _interrupt)  # the constructor's last step
    with pytest.raises(KeyboardInterrupt):
        folder_mod.StagedFolder(tmp_path / "run")
    assert list(tmp_path.iterdir()) == []


def test_interrupt_between_the_constructor_and_the_runner_leaves_nothing(tmp_path, monkeypatch):
    real = folder_mod.StagedFolder

    def made_then_interrupted(out):
        real(out)  # the folder exists, with this process's marker
        assert len(list(Path(out).parent.glob(".run.partial-*"))) == 1
        raise KeyboardInterrupt("SIGINT")

    monkeypatch.setattr(runner_mod, "StagedFolder", made_then_interrupted)
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(TINY)
    with pytest.raises(KeyboardInterrupt):
        runner_mod.run_config(cfg, out=tmp_path / "run", quiet=True)
    assert [p.name for p in tmp_path.iterdir()] == ["tiny.yaml"]


def test_discard_own_staging_keeps_other_processes_folders(tmp_path):
    mine = folder_mod.StagedFolder(tmp_path / "run")
    other = tmp_path / ".run.partial-other"
    other.mkdir()
    (other / folder_mod.MARKER).write_text("singval run folder\nstaged by pid 1 12345\n", encoding="utf-8")
    assert folder_mod.discard_own_staging(tmp_path / "run") == [mine.path]
    assert not mine.path.exists() and other.is_dir()
