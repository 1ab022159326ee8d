"""conftest's float tolerances: the looser value only where a scene renders in
float, the reference's own wherever it renders in double."""

import numpy as np
import pytest

import lentis as lt

from conftest import FLOAT_TOL, OFFSET_FLOAT, U_FLOAT, as_rendered, magnitude, rendered_in_float, tol

needs_float = pytest.mark.skipif("float" not in lt._native.precisions_built(), reason="no float module built")


def test_double_scenes_keep_the_reference_tolerance():
    scene = lt.Scene(precision="double")
    assert not rendered_in_float(scene)
    assert tol(1e-12, scene) == 1e-12 and tol(1e-8, scene, "offset", scale=100.0) == 1e-8
    assert as_rendered(1.33, scene) == 1.33


@needs_float
def test_float_scenes_get_the_derived_bounds():
    scene = lt.Scene(precision="float", camera=lt.Camera(position=(0, 0, -6)))
    assert rendered_in_float(scene) and magnitude(scene) == 6.0
    assert FLOAT_TOL == {"rounding": 8 * U_FLOAT, "offset": 4 * OFFSET_FLOAT}
    assert tol(1e-12, scene) == 8 * 2.0 ** -24
    assert tol(1e-12, scene, "offset", scale=magnitude(scene)) == 6 * 4 * 2.0 ** -18
    assert tol(1e-3, scene) == 1e-3  # never tighter than the reference's
    assert as_rendered(1.33, scene) == float(np.float32(1.33)) != 1.33
    np.testing.assert_array_equal(as_rendered((0.1, 1.5), scene), np.float32([0.1, 1.5]))
