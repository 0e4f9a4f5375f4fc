"""Config models of the rotation apps: rotation specs in scipy's forms, their checks, line-numbered errors."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from singval.config import config_dict, load_config, parse_config
from singval.config.models import (
    KarcherMeanConfig,
    RotationExploreConfig,
    RotationGeodesicConfig,
    RotationSpec,
)

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for the shared testkit
from testkit import check_error_at  # noqa: E402
from testkit import config_error as error_of  # noqa: E402
from testkit import write_config as write  # noqa: E402

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
ROTATION_CONFIGS = ["rotation_geodesic.yaml", "karcher_mean.yaml", "rotation_explore.yaml"]

GEODESIC = """\
app: rotation_geodesic
from: identity
to: {quat: [0, 0, 0.7071068, 0.7071068]}
n_segments: 4
pairs:
  - from: {axis_angle: [0, 0, 1, 10]}
    to: {matrix: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}
"""

KARCHER = """\
app: karcher_mean
rotations:
  - identity
  - {axis_angle: [1, 0, 0, 40]}
  - {rotvec: [0, 0.5, 0], degrees: false}
weights: [1, 2, 1]
n_links: 3
"""

EXPLORE = """\
app: rotation_explore
corners:
  - identity
  - {axis_angle: [0, 0, 1, 80]}
  - {axis_angle: [1, 0, 0, 70]}
  - {euler: {seq: xyz, angles: [60, 10, 70], degrees: true}}
shape: [3, 4]
"""


@pytest.mark.parametrize("name", ROTATION_CONFIGS)
def test_shipped_rotation_configs_validate(name):
    cfg = load_config(CONFIGS / name)
    assert cfg.app == name.removesuffix(".yaml") and cfg.name == cfg.app
    assert cfg.solver.name is None and cfg.certify.angle_tol_deg == 1e-3
    assert "scalar last" in (CONFIGS / name).read_text().lower()  # the quaternion convention is spelled out


def test_good_configs_resolve_defaults(tmp_path):
    g = load_config(write(tmp_path, GEODESIC))
    assert isinstance(g, RotationGeodesicConfig)
    assert g.from_.quat == [0.0, 0.0, 0.0, 1.0]  # "identity"
    assert g.to.form == "quat" and sum(x * x for x in g.to.quat) == pytest.approx(1.0, abs=1e-15)  # normalised
    assert [k for k, _, _ in g.endpoints()] == ["", "pairs.0."]
    assert g.batch == "auto" and g.loop.max_iters == 100 and g.loop.tol is None and g.certify.rtol == 1e-4
    k = load_config(write(tmp_path, KARCHER))
    assert isinstance(k, KarcherMeanConfig) and k.weights == [1.0, 2.0, 1.0] and k.n_links == 3
    e = load_config(write(tmp_path, EXPLORE))
    assert isinstance(e, RotationExploreConfig) and e.shape == [3, 4] and e.n_links == 4 and e.warm_start


def test_resolved_config_uses_from_and_round_trips(tmp_path):
    g = load_config(write(tmp_path, GEODESIC))
    data = config_dict(g)
    assert "from" in data and "from_" not in data and data["pairs"][0]["from"] == {"axis_angle": [0.0, 0.0, 1.0, 10.0]}
    assert data["to"] == {"quat": g.to.quat}  # unset flags are left out
    again = parse_config(yaml.safe_dump(data))
    assert again == g


@pytest.mark.parametrize(
    "text, old, new, key, line, words",
    [
        (GEODESIC, "to: {quat: [0, 0, 0.7071068, 0.7071068]}", "to: {quat: [0, 0, 0.5, 0.5]}", "to.quat", 3,
         ["not a unit quaternion", "norm 0.707107", "normalize: true"]),
        (GEODESIC, "[[0, -1, 0], [1, 0, 0], [0, 0, 1]]", "[[0, -1, 0], [1, 0.01, 0], [0, 0, 1]]", "pairs.0.to.matrix",
         7,
         ["not a rotation matrix", "RᵀR - I", "1e-06"]),
        (GEODESIC, "[[0, -1, 0], [1, 0, 0], [0, 0, 1]]", "[[0, -1, 0], [1, 0, 0], [0, 0, -1]]", "pairs.0.to.matrix", 7,
         ["det = -1", "reflection"]),
        (GEODESIC, "n_segments: 4", "n_segments: 0", "n_segments", 4, ["greater than or equal to 1", "(got 0)"]),
        (GEODESIC, "from: identity", "from: {rotvec: [0, 0, 1]}", "from", 2, ["'rotvec' needs 'degrees: true'"]),
        (GEODESIC, "from: identity", "from: {quat: [0, 0, 0, 1], matrix: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}", "from",
         2, ["exactly one of", "got quat, matrix"]),
        (GEODESIC, "to: {quat:", "to: {quatt:", "to.quatt", 3, ["unknown key 'quatt'", "did you mean 'quat'"]),
        (GEODESIC, "from: identity", "from: {quatt: [0, 0, 0, 1]}", "from.quatt", 2, ["unknown key 'quatt'"]),
        (GEODESIC, "from: identity", "from: identiy", "from", 2, ["is not a rotation", "axis_angle"]),
        (GEODESIC, "from: identity", "from: {axis_angle: [0, 0, 0, 30]}", "from.axis_angle", 2, ["axis", "zero"]),
        (GEODESIC, "from: identity", "from: {euler: {seq: xxy, angles: [1, 2, 3], degrees: true}}", "from.euler.seq",
         2, ["consecutive axes"]),
        (GEODESIC, "from: identity", "from: {euler: {seq: xYz, angles: [1, 2, 3], degrees: true}}", "from.euler.seq",
         2, ["not mixed"]),
        (GEODESIC, "from: identity", "from: {euler: {seq: xyz, angles: [1, 2], degrees: true}}", "from.euler", 2,
         ["needs 3 value(s)"]),
        (GEODESIC, "from: identity", "from: {euler: {seq: xyz, angles: [1, 2, 3]}}", "from.euler.degrees", 2,
         ["required key is missing"]),
        (GEODESIC, "from: identity", "from: {axis_angle: [0, 0, 1, .inf]}", "from.axis_angle.3", 2, ["finite"]),
        (GEODESIC, "    to: {matrix", "    too: {matrix", "pairs.0.to", 6, ["required key is missing"]),
        (KARCHER, "weights: [1, 2, 1]", "weights: [1, -2, 1]", "weights.1", 6, ["greater than or equal to 0"]),
        (KARCHER, "weights: [1, 2, 1]", "weights: [1, 2]", "weights", 6, ["one weight per rotation: 3; got 2"]),
        (KARCHER, "weights: [1, 2, 1]", "weights: [0, 0, 0]", "weights", 6, ["sum to 0"]),
        (KARCHER, "n_links: 3", "n_links: 0", "n_links", 7, ["greater than or equal to 1"]),
        (EXPLORE, "  - {axis_angle: [1, 0, 0, 70]}\n", "", "corners", 2,
         ["exactly 4 rotations", "top-left, top-right, bottom-left, bottom-right", "got 3"]),
        (EXPLORE, "shape: [3, 4]", "shape: [3, 1]", "shape.1", 7, ["greater than or equal to 2"]),
    ],
)
def test_bad_rotation_specs_name_key_and_line(tmp_path, text, old, new, key, line, words):
    assert old in text
    p = write(tmp_path, text.replace(old, new, 1))
    check_error_at(p, error_of(p), line, key, words)


def test_geodesic_needs_both_ends_or_pairs(tmp_path):
    msg = error_of(write(tmp_path, "app: rotation_geodesic\nfrom: identity\nn_segments: 3\n"))
    assert "'to' is missing" in msg
    msg = error_of(write(tmp_path, "app: rotation_geodesic\nn_segments: 3\n"))
    assert "no path" in msg and "pairs" in msg
    cfg = load_config(write(tmp_path, "app: rotation_geodesic\npairs: [{from: identity, to: identity}]\n"))
    assert cfg.from_ is None and len(cfg.endpoints()) == 1


def test_quaternion_rules():
    near = RotationSpec.model_validate({"quat": [0, 0.7071, 0, 0.7071]})  # 4 decimals: within 1e-3, normalised
    assert np.linalg.norm(near.quat) == pytest.approx(1.0, abs=1e-15)
    loose = RotationSpec.model_validate({"quat": [0, 0, 2, 2], "normalize": True})
    np.testing.assert_allclose(loose.quat, [0, 0, 2 ** -0.5, 2 ** -0.5])
    first = RotationSpec.model_validate({"quat": [1, 0, 0, 0], "scalar_first": True})
    assert first.scalar_first and first.quat == [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="zero quaternion"):
        RotationSpec.model_validate({"quat": [0, 0, 0, 0], "normalize": True})
    with pytest.raises(ValueError, match="only applies to quat"):
        RotationSpec.model_validate({"axis_angle": [0, 0, 1, 5], "normalize": True})


def test_scipy_rotation_objects_and_arrays_are_accepted_from_python():
    r = Rotation.from_euler("zyx", [10, 20, 30], degrees=True)
    spec = RotationSpec.model_validate(r)
    assert spec.form == "quat" and np.allclose(spec.quat, r.as_quat())
    assert RotationSpec.model_validate(r.as_matrix()).form == "matrix"
    stack = Rotation.from_rotvec([[0.1, 0, 0], [0, 0.2, 0], [0, 0, 0.3]])
    cfg = KarcherMeanConfig(app="karcher_mean", rotations=stack, n_links=2)
    assert len(cfg.rotations) == 3 and all(s.form == "quat" for s in cfg.rotations)
    corners = Rotation.from_euler("x", [[0], [30], [60], [90]], degrees=True)
    e = RotationExploreConfig(app="rotation_explore", corners=corners.as_matrix())
    assert [s.form for s in e.corners] == ["matrix"] * 4
    g = RotationGeodesicConfig.model_validate({"app": "rotation_geodesic", "from": r, "to": Rotation.identity()})
    assert g.to.quat == [0.0, 0.0, 0.0, 1.0]
    with pytest.raises(ValueError, match="not a stack"):
        RotationSpec.model_validate(stack)
    with pytest.raises(ValueError, match="3x3"):
        RotationSpec.model_validate(np.eye(4))


def test_overrides_on_rotation_keys(tmp_path):
    p = write(tmp_path, GEODESIC)
    cfg = load_config(p, ["to={axis_angle: [1, 0, 0, 45]}", "n_segments=6"])
    assert cfg.to.axis_angle == [1.0, 0.0, 0.0, 45.0] and cfg.n_segments == 6
    msg = error_of(p, ["to.quat=[0, 0, 0.5, 0.5]"])
    assert "--set to.quat=[0, 0, 0.5, 0.5]" in msg and "not a unit quaternion" in msg
