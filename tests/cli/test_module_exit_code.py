"""``python -m singval.cli`` exits 130 after an interrupt, even one that passed through ``exec()`` of a string.

CPython 3.11 under ``-m``: a KeyboardInterrupt raised inside ``exec(str)`` (dataclasses, numba and namedtuple run
such code; a Ctrl-C can land there) sets a flag that makes the process end by SIGINT (returncode -2) at exit, even
when the interrupt was caught. Seen as ``test_run_stopped_mid_run_leaves_nothing[SIGINT]`` failing with -2.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

SITECUSTOMIZE = '''
import singval.cli.commands as commands

def interrupted_main(argv=None):
    try:
        exec("raise KeyboardInterrupt")  # the interrupt lands in exec'd code, and is caught
    except KeyboardInterrupt:
        print("caught the interrupt", flush=True)
    return 130

commands.main = interrupted_main
'''


def _run(args: list[str], hook_dir: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(hook_dir), str(ROOT)])}
    return subprocess.run([sys.executable, *args], env=env, capture_output=True, text=True, timeout=300)


def test_python_m_singval_cli_exits_130_after_an_interrupt_in_exec_code(tmp_path) -> None:
    (tmp_path / "sitecustomize.py").write_text(SITECUSTOMIZE)
    done = _run(["-m", "singval.cli"], tmp_path)
    assert "caught the interrupt" in done.stdout, done.stderr  # the hook ran instead of the real command
    assert done.returncode == 130, (done.returncode, done.stderr)

