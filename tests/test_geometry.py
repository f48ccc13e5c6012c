import math

import numpy as np
import pytest

from reflex_gym.geometry import gdop, thesis_to_pose


def test_thesis_frame_conversion():
    p = thesis_to_pose(-452.4, 273.2, 41.5)
    assert (p.x_m, p.y_m) == pytest.approx((2.732, 4.524))
    assert math.degrees(p.heading_rad) == pytest.approx(-41.5)


def test_gdop_values():
    # three reflectors 120 degrees apart around the robot: 2/sqrt(3)
    ang = np.deg2rad([0, 120, 240])
    refl = np.column_stack([np.cos(ang), np.sin(ang)]) * 4.0
    assert gdop(np.zeros(2), refl) == pytest.approx(2 / math.sqrt(3))
    assert gdop(np.zeros(2), refl[:1]) == math.inf
    assert gdop(np.zeros(2), np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]])) == math.inf


def test_wrap_angle_range_and_paths_agree():
    from reflex_gym.geometry import wrap_angle

    cases = [
        0.0,
        math.pi,
        -math.pi,
        3 * math.pi,
        -3 * math.pi,
        2 * math.pi,
        7.0,
        -7.0,
        1e-12,
        -1e-12,
    ]
    scalars = [wrap_angle(c) for c in cases]
    arrays = wrap_angle(np.array(cases))
    assert all(-math.pi < v <= math.pi for v in scalars)
    assert wrap_angle(-math.pi) == math.pi and wrap_angle(math.pi) == math.pi
    np.testing.assert_allclose(scalars, arrays, atol=1e-12)
    assert isinstance(wrap_angle(1.0), float) and isinstance(wrap_angle(np.float64(1.0)), float)
