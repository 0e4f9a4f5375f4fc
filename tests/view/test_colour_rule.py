"""One colour-range rule for the run pictures and the viewer (issue 20's rule, issue 19's viewer): on the same
run, ``singval run``'s render.png and ``singval view``/``sv.show`` colour the distortion on the same range,
and that range is the rule written out here (bottom 1, top the data's maximum raised to the bound when the
bound is within 1.25x of it)."""

from __future__ import annotations

import json
from pathlib import Path

import meshio
import numpy as np
import pytest

pytest.importorskip("pyvista", reason="the viewer reads mesh.vtu with pyvista")

ROOT = Path(__file__).resolve().parents[2]
BAR = ROOT / "configs" / "bar_arap_bcd.yaml"


def _expected(d: np.ndarray, k: float) -> tuple[float, float]:
    top = float(d.max())
    return 1.0, (k if top <= k <= 1.25 * top else top)


@pytest.mark.parametrize("k", [2.0, 6.0])  # near the data (the bound is the top) and far above it (the data's max)
def test_render_png_and_viewer_colour_a_run_on_one_range(tmp_path, monkeypatch, k):
    import singval.viz
    from singval.runs import run_config
    from singval.view.runfolder import load_run
    from singval.view.scene import field_range

    seen = []
    real = singval.viz.render_mesh

    def spy(*args, **kwargs):
        seen.append(kwargs)
        return real(*args, **kwargs) if singval.viz.rendering_available() else Path(args[2])

    monkeypatch.setattr(singval.viz, "render_mesh", spy)
    out = tmp_path / "run"
    outcome = run_config(BAR, out=out, quiet=True, overrides=["mesh.counts=[6,2,2]", "loop.max_iters=3",
                                                              f"constraints.0.k={k}"])
    assert outcome.exit_code == 0, outcome.message
    d = np.concatenate(meshio.read(out / "mesh.vtu").cell_data["distortion"])
    assert json.loads((out / "result.json").read_text())["distortion_bound"]["value"] == k
    (picture,) = [kw for kw in seen if kw.get("scalar_name") == "distortion"]
    lo, hi, marked = field_range(load_run(out), "distortion")
    assert picture["clim"] == pytest.approx((lo, hi), rel=1e-12)
    assert (lo, hi) == pytest.approx(_expected(d, k), rel=1e-12)
    # the bound is marked where it lies in the range, in both
    assert (marked == k) == (lo <= k <= hi) and picture["bound"] == k
    assert (hi == k) == (k == 2.0)  # both cases happen: k = 2 is active (the top), k = 6 far above the data


def test_lower_bounds_mirror_the_rule():
    from singval.viz.colors import color_range, field_color_range

    s = np.array([0.62, 0.8, 0.95])
    # sigma_min >= 0.55: within 25 % below the data's minimum, so the range starts at the bound
    assert field_color_range("sigma_min", s, 0.55) == (0.55, 0.95)
    # det >= 0 on dets 0.62..0.95: far below, the range stays on the data
    assert field_color_range("det", s, 0.0) == (0.62, 0.95)
    # a violated lower bound lies inside the data's range
    assert field_color_range("sigma_min", s, 0.7) == (0.62, 0.95)
    # sigma_max's bound is an upper one; distortions start at 1
    assert field_color_range("sigma_max", s, 1.0) == color_range(s, 1.0) == (0.62, 1.0)
    assert field_color_range("distortion", 1 + s, 2.0)[0] == 1.0

