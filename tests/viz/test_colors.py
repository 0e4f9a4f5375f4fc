"""The colour range covers the data and shows the bound only when it is near the data."""

from __future__ import annotations

import numpy as np
import pytest

from singval.viz.colors import BOUND_SLACK, bound_annotation, color_range


def test_range_covers_the_data_when_the_bound_is_far_above():
    d = 1.0 + 0.5 * np.random.default_rng(0).random(1000)  # ICP-like distortions 1-1.5 under k_max = 5
    lo, hi = color_range(d, 5.0, floor=1.0)
    assert lo == 1.0 and hi == pytest.approx(d.max())
    assert np.all((d >= lo) & (d <= hi))
    assert bound_annotation(5.0, (lo, hi)) == {}


def test_range_reaches_a_bound_close_above_the_data():
    d = np.linspace(1.0, 1.9, 50)
    lo, hi = color_range(d, 2.0, floor=1.0)
    assert hi == 2.0 and BOUND_SLACK * d.max() >= 2.0
    assert bound_annotation(2.0, (lo, hi)) == {2.0: "bound 2"}


def test_a_violated_bound_stays_inside_the_range():
    d = np.array([1.0, 1.5, 2.4, np.nan, np.inf])
    lo, hi = color_range(d, 2.0, floor=1.0)
    assert (lo, hi) == (1.0, 2.4)
    assert 2.0 in bound_annotation(2.0, (lo, hi))


def test_several_arrays_and_degenerate_inputs():
    lo, hi = color_range([np.array([3.0, 4.0]), None, np.array([5.0])])
    assert (lo, hi) == (3.0, 5.0)
    lo, hi = color_range(np.full(4, 2.0))
    assert lo == 2.0 and hi > lo
    assert color_range(np.array([np.nan]), 3.0, floor=1.0) == (1.0, 3.0)


def test_a_written_picture_uses_the_data_range(tmp_path):
    """The ICP case from the issue: a panel of distortions 1-1.5 under k_max = 5 is no longer uniformly dark."""
    from singval.mesh import rectangle
    from singval.viz import render_mesh, rendering_available

    if not rendering_available():
        pytest.skip("no off-screen rendering here")
    import matplotlib.image as mpimg
    from matplotlib import colormaps

    mesh = rectangle(12, 4)  # planar: drawn without lighting, so pixels carry the colour map's colours
    V, T = mesh
    d = np.linspace(1.0, 1.5, len(T))
    path = render_mesh(V, T, tmp_path / "r.png", cell_scalars=d, bound=5.0, floor=1.0, show_edges=False)
    img = mpimg.imread(path)[:, :-200, :3]  # the mesh panel, without the colour-bar column
    viridis = colormaps["viridis"](np.linspace(0, 1, 256))[:, :3]
    # colours of the mesh pixels, matched to their nearest viridis entry
    px = img.reshape(-1, 3)
    px = px[np.abs(px - 1.0).max(axis=1) > 0.05]  # not the white background
    idx = np.argmin(((px[:, None, :] - viridis[None, ::8, :]) ** 2).sum(-1), axis=1) * 8
    # with the old range (1 .. 5) every mesh colour sat in the bottom eighth of the map
    assert np.percentile(idx, 90) > 128
