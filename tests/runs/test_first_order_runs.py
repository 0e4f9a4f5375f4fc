"""SCS runs end to end: a bound a capped SCS cannot reach stays a loud bound_violated (exit 3)."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

from singval.runs import run_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import tiny_deformation  # noqa: E402

# SCS capped at 3 iterations per solve (and 12 in its tighter redo) cannot bring the bent bar under bcd(1.3)
CAPPED_SCS = tiny_deformation() + "solver: {name: SCS, options: {max_iters: 3}}\n"


def test_an_unreachable_bound_with_scs_is_bound_violated_exit_3(tmp_path):
    cfg = tmp_path / "capped.yaml"
    cfg.write_text(textwrap.dedent(CAPPED_SCS))
    o = run_config(cfg, out=tmp_path / "out", quiet=True)
    assert o.status == "bound_violated" and o.exit_code == 3
    res = json.loads((tmp_path / "out" / "result.json").read_text())
    # the certificate is numpy's SVD of the saved map: above the bound
    assert res["certificate"]["max_distortion"] > 1.3 * (1 + 1e-4) and not res["certificate"]["ok"]
