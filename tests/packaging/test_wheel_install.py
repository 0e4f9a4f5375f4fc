"""A non-editable install from a wheel works: ``python -m build`` makes an sdist and a wheel (from that
sdist), the wheel installs into a fresh venv, and its console script copies the shipped examples and runs
one of them certified, from a folder outside the repository.

The slow test of the suite (~1 min): the fresh venv reuses this environment's installed dependencies
through a ``.pth`` file (a folder of links to them, without this checkout's editable singval), so nothing is
downloaded but the build backend (setuptools, from pip's cache or PyPI).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow
TINY_EXAMPLE = "rotation_geodesic.yaml"  # ~15 s: 8 small rotation problems


def _run(cmd: list[str], cwd: Path, env: dict[str, str] | None = None, timeout: float = 600) -> str:
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False)
    tail = f"{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    assert done.returncode == 0, f"{' '.join(cmd)} exited {done.returncode}:\n{tail}"
    return done.stdout


def _dependencies_without_singval(tmp: Path) -> Path:
    """A folder of links to this environment's installed packages, except singval's editable install."""
    site = Path(sysconfig.get_paths()["purelib"])
    deps = tmp / "deps"
    deps.mkdir()
    for entry in site.iterdir():
        name = entry.name.lower()
        if name.startswith(("singval", "__editable__", "_singval", "__pycache__")) or name.endswith(".pth"):
            continue
        (deps / entry.name).symlink_to(entry)
    return deps


def test_wheel_installs_and_runs_an_example_in_a_fresh_venv(tmp_path: Path):
    dist = tmp_path / "dist"
    _run([sys.executable, "-m", "build", "--outdir", str(dist), str(ROOT)], cwd=tmp_path)
    (wheel,) = dist.glob("singval-*.whl")
    (sdist,) = dist.glob("singval-*.tar.gz")
    shipped = sorted(p.name for p in (ROOT / "configs").glob("*.yaml"))
    with zipfile.ZipFile(wheel) as z:
        names = set(z.namelist())
    assert {f"singval/data/examples/{n}" for n in [*shipped, "run.schema.json"]} <= names
    assert "singval/py.typed" in names and sdist.stat().st_size > 0

    env_dir = tmp_path / "fresh"
    venv.EnvBuilder(with_pip=False, symlinks=True).create(env_dir)
    py = env_dir / "bin" / "python"
    purelib = "import sysconfig; print(sysconfig.get_paths()['purelib'])"
    site = Path(_run([str(py), "-c", purelib], cwd=tmp_path).strip())
    (site / "_singval_test_deps.pth").write_text(str(_dependencies_without_singval(tmp_path)) + "\n")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PATH"] = f"{env_dir / 'bin'}{os.pathsep}{env.get('PATH', '')}"
    # no index: every dependency must already be satisfied by what the .pth file makes visible
    _run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-index", "--no-cache-dir", str(wheel)],
         cwd=tmp_path, env=env)

    where = json.loads(_run([str(py), "-c", "import json, singval, importlib.metadata as m; d = m.distribution("
                             "'singval'); print(json.dumps([singval.__file__, d.read_text('direct_url.json')]))"],
                            cwd=tmp_path, env=env))
    assert Path(where[0]).is_relative_to(site), where  # imported from the fresh venv, not this checkout
    assert where[1] is None or '"editable": true' not in where[1]
    assert (Path(where[0]).parent / "py.typed").is_file()

    work = tmp_path / "work"  # outside the repository: no configs/ folder to fall back on
    work.mkdir()
    singval = str(env_dir / "bin" / "singval")
    listing = _run([singval, "examples"], cwd=work, env=env)
    assert all(Path(n).stem in listing for n in shipped) and str(site) in listing
    _run([singval, "examples", "--copy", "ex"], cwd=work, env=env)
    assert sorted(p.name for p in (work / "ex").glob("*.yaml")) == shipped
    for n in [*shipped, "run.schema.json"]:
        assert (work / "ex" / n).read_bytes() == (ROOT / "configs" / n).read_bytes(), n

    out = _run([singval, "run", f"ex/{TINY_EXAMPLE}", "--out", "out", "--quiet"], cwd=work, env=env)
    result = json.loads((work / "out" / "result.json").read_text())
    assert out.startswith("certified") and result["status"] == "certified" and result["exit_code"] == 0
    assert result["certificate"]["ok"] is True
