"""Off-screen rendering writes real PNGs showing the mesh in the colour map."""

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib import colormaps

from singval.mesh import bar, square
from singval.viz import RenderError, render_mesh, render_surfaces, rendering_available

pytestmark = pytest.mark.skipif(not rendering_available()[0],
                                reason=f"no off-screen OpenGL: {rendering_available()[1]}")


def colour_fraction(img, rgb, tol=0.06):
    return float((np.abs(img[..., :3] - np.asarray(rgb)[None, None]) < tol).all(-1).mean())


def test_render_tet_mesh(tmp_path):
    V, T = bar(8, 3, 3)
    scal = np.where(V[T].mean(1)[:, 0] < 4.5, 0.0, 1.0)  # left half low, right half high
    out = render_mesh(V, T, tmp_path / "bar.png", scal, clim=(0, 1), cmap="viridis",
                      title="test", window_size=(400, 300))
    img = mpimg.imread(out)
    assert img.shape[:2] == (300, 400)
    cmap = colormaps["viridis"]
    # lit 3D surface: allow shading, but both ends of the colour map must be visible
    assert colour_fraction(img, cmap(0.0)[:3], tol=0.15) > 0.005
    assert colour_fraction(img, cmap(1.0)[:3], tol=0.15) > 0.005
    assert colour_fraction(img, (1, 1, 1)) > 0.3  # white background
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


def test_render_planar_side_by_side(tmp_path):
    V, T = square(5)
    vals = [np.zeros(len(T)), np.ones(len(T))]
    out = render_surfaces([(V, T), (V * 2, T)], tmp_path / "two.png", vals, clim=(0, 1),
                          titles=["a", "b"], window_size=(600, 300), show_edges=False,
                          same_scale=False)
    img = mpimg.imread(out)
    cmap = colormaps["viridis"]
    left, right = img[:, :250], img[:, 250:500]
    # flat 2D shading: exact colour-map colours, one per panel
    assert colour_fraction(left, cmap(0.0)[:3]) > 0.1 and colour_fraction(left, cmap(1.0)[:3]) < 0.01
    assert colour_fraction(right, cmap(1.0)[:3]) > 0.1


def test_render_without_scalars(tmp_path):
    V, T = square(3)
    out = render_mesh(V, T, tmp_path / "plain.png", window_size=(200, 200))
    assert mpimg.imread(out).shape[:2] == (200, 200)


def test_bad_scalars():
    V, T = square(3)
    with pytest.raises(RenderError, match=r"cell_scalars has shape \(3,\); expected \(8,\)"):
        render_mesh(V, T, "/tmp/never.png", np.ones(3))


def test_same_scale_panels(tmp_path):
    V, T = square(5)
    out = render_surfaces([(V, T), (3 * V + [8.0, 0.0], T)], tmp_path / "scaled.png",
                          [np.zeros(len(T)), np.ones(len(T))], clim=(0, 1), window_size=(600, 300),
                          show_edges=False)
    img = mpimg.imread(out)
    cmap = colormaps["viridis"]
    small = colour_fraction(img[:, :235], cmap(0.0)[:3])
    large = colour_fraction(img[:, 235:470], cmap(1.0)[:3])
    # each panel is centred on its mesh at a common zoom: areas in the ratio 1 : 9
    assert small > 0.005 and large / small == pytest.approx(9, rel=0.25)
