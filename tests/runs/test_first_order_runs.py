"""SCS runs end to end: the margin certifies a bar SCS missed without it; a bound a capped SCS cannot reach stays
a loud bound_violated (exit 3)."""

from __future__ import annotations

import json
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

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


CONFIGS = Path(__file__).resolve().parents[2] / "configs"
#: the shipped Figure 2 bar with AAAP + bcd(2), on 15 x 2 x 2 vertices (168 tets; a few seconds per run)
SMALL_BAR = ["mesh.counts=[15,2,2]"]


def distortions_from_vtu(folder: Path) -> np.ndarray:
    """σmax/σmin of every tet's map, by numpy SVD from ``mesh.vtu`` (edge matrices solved by plain numpy)."""
    meshio = pytest.importorskip("meshio")
    m = meshio.read(folder / "mesh.vtu")
    T = m.cells_dict["tetra"]
    U = np.asarray(m.points, float)
    V = np.asarray(m.point_data["rest"], float)
    EV = V[T[:, 1:]] - V[T[:, :1]]
    EU = U[T[:, 1:]] - U[T[:, :1]]
    A = np.transpose(np.linalg.solve(EV, EU), (0, 2, 1))  # A_j (v_i - v_0) = u_i - u_0
    s = np.linalg.svd(A, compute_uv=False)
    assert np.all(np.linalg.det(A) > 0)
    return s[:, 0] / s[:, -1]


def test_scs_at_default_certifies_the_bar_it_missed_without_the_margin(tmp_path, monkeypatch):
    """bar_aaap_bcd at 15 x 2 x 2 with SCS at its default preset (eps 1e-5). Without the first-order margin
    (bounds not tightened: the code before issue 16) SCS's map broke bcd(2) by 2.6e-4 relative (2.000526) and the
    run was bound_violated; since the loop judges every first-order step by SVD (issue 15) that step is not kept:
    the run goes back to the last certified iterate and stalls there. With the margin no step is rejected and the
    run certifies (1.99849). Both by numpy SVD."""
    from singval.solvers.cvxpy_backend import CvxpyBackend

    with monkeypatch.context() as mp:
        mp.setattr(CvxpyBackend, "bound_margin", lambda self, options: 0.0)
        before = run_config(CONFIGS / "bar_aaap_bcd.yaml", out=tmp_path / "before", solver="SCS",
                            overrides=SMALL_BAR, quiet=True)
    res_before = json.loads((tmp_path / "before" / "result.json").read_text())
    assert res_before["extra"]["loop_status"] == "stalled", before.message  # a step broke the bound: rejected
    assert before.status == "certified" and distortions_from_vtu(tmp_path / "before").max() <= 2.0 * (1 + 1e-4)

    after = run_config(CONFIGS / "bar_aaap_bcd.yaml", out=tmp_path / "after", solver="SCS", overrides=SMALL_BAR,
                       quiet=True)
    assert after.status == "certified" and after.exit_code == 0, after.message
    res = json.loads((tmp_path / "after" / "result.json").read_text())
    assert res["extra"]["loop_status"] != "stalled"
    assert res["solver"]["name"] == "SCS" and res["config"]["solver"]["tolerance"] == "default"
    d_after = distortions_from_vtu(tmp_path / "after")
    assert d_after.max() <= 2.0
    assert res["certificate"]["max_distortion"] == pytest.approx(d_after.max(), rel=1e-9)
