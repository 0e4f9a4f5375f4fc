"""A destination whose name holds glob characters (``--out 'k[12]'``) finds its own staging folders only.

Before ``folder.staging_folders`` the folder module globbed ``.<name>.partial-*`` unescaped: for ``k[12]`` that
pattern matches ``.k1.partial-*`` (another run's folder) and not ``.k[12].partial-*`` (its own).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from singval.runs import folder as folder_mod
from singval.runs.batch import engine


def _names(paths: list[Path]) -> list[str]:
    return sorted(p.name for p in paths)


def test_staging_folders_match_the_name_literally(tmp_path):
    for name in (".k[12].partial-a", ".k1.partial-b", ".k[12].old-c", ".k[12]x.partial-d", ".k*.partial-e"):
        (tmp_path / name).mkdir()
    # the unescaped pattern the module used: it takes the sibling run's folder and misses its own
    assert _names(list(tmp_path.glob(".k[12].partial-*"))) == [".k1.partial-b"]
    assert _names(folder_mod.staging_folders(tmp_path / "k[12]")) == [".k[12].partial-a"]
    assert _names(folder_mod.staging_folders(tmp_path / "k[12]", folder_mod.STAGING_KINDS)) == [
        ".k[12].old-c", ".k[12].partial-a"]
    assert _names(folder_mod.staging_folders(tmp_path / "k*")) == [".k*.partial-e"]
    with pytest.raises(ValueError, match="staging kind"):
        folder_mod.staging_folders(tmp_path / "k1", ("tmp",))


def test_discarding_own_staging_leaves_a_sibling_run_alone(tmp_path):
    mine = folder_mod.StagedFolder(tmp_path / "k[12]")
    sibling = folder_mod.StagedFolder(tmp_path / "k1")  # also this process's: only the name tells them apart
    assert mine.path.name.startswith(".k[12].partial-") and mine.path.is_dir()
    removed = folder_mod.discard_own_staging(tmp_path / "k[12]")
    assert removed == [mine.path]
    assert not mine.path.exists() and sibling.path.is_dir()


def test_batch_cleanup_of_a_run_leaves_a_sibling_run_alone(tmp_path):
    for name in (".r[1].partial-a", ".r[1].old-b", ".r1.partial-c", ".r1.old-d"):
        (tmp_path / name).mkdir()
    engine._clean_stale(tmp_path, "r[1]")
    assert _names(list(tmp_path.iterdir())) == [".r1.old-d", ".r1.partial-c"]
