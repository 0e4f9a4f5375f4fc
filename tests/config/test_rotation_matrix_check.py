"""The config's plain-Python rotation-matrix check gives the numbers of ``singval.rotations.rotation_defects``
(numpy), so a ``matrix:`` is accepted exactly when the rotation apps accept it as input."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from singval.config.rotations import ROTATION_MATRIX_TOL, _defects
from singval.options import ROTATION_ATOL
from singval.rotations import rotation_defects


def test_plain_python_defects_equal_numpys():
    rng = np.random.default_rng(3)
    R = Rotation.random(20, random_state=4).as_matrix()
    mats = np.concatenate([R, R + 1e-5 * rng.standard_normal(R.shape), rng.standard_normal((20, 3, 3)),
                           R * np.array([1.0, 1.0, -1.0])])  # rotations, near ones, anything, reflections
    orth, det = rotation_defects(mats)
    for i, m in enumerate(mats):
        o, d = _defects(m.tolist())
        np.testing.assert_allclose([o, d], [orth[i], det[i]], rtol=1e-12, atol=1e-14)
    # independent: a reflection has det -1, a rotation max|RᵀR - I| ~ 1e-16
    assert np.allclose(det[-20:], -1) and orth[:20].max() < 1e-14
    assert ROTATION_MATRIX_TOL == ROTATION_ATOL
