import math

import numpy as np
import pytest

from reflex_gym.robot import OUTLINE_SPACING_M, RobotParameters, body_outline

P = RobotParameters()


def test_robot_parameters_derived_values():
    assert P.max_speed_m_s == pytest.approx(math.pi * 0.10 * 160 / 60)
    assert P.min_turn_radius_m == pytest.approx(0.35 / math.tan(math.radians(30)))
    assert P.lock_to_lock_s == pytest.approx(1.5)
    with pytest.raises(ValueError, match="drive_speed_m_s"):
        RobotParameters(drive_speed_m_s=2.0)
    with pytest.raises(ValueError, match="width_m"):
        RobotParameters(width_m=float("nan"))


def test_the_body_outline_leaves_no_gap_an_obstacle_corner_could_hide_in():
    # every point of the body's rectangle lies within half the spacing of an outline point,
    # so a corner touching the body is at most 1.25 cm from one (before: 16 points, 12.5 cm
    # apart: a table corner between two of them read 6 cm of clearance while touching, and a
    # K-turn with 3 cm margins hit a wall corner on gen-rooms-5006)
    p = RobotParameters()
    pts = body_outline(p)
    hl, hw = p.length_m / 2, p.width_m / 2
    edge = [(x, s * hw) for x in np.linspace(-hl, hl, 401) for s in (-1, 1)]
    edge += [(s * hl, y) for y in np.linspace(-hw, hw, 321) for s in (-1, 1)]
    d = np.min(np.hypot(*(np.array(edge)[:, None, :] - pts[None]).transpose(2, 0, 1)), axis=1)
    assert d.max() <= OUTLINE_SPACING_M / 2 + 1e-9
    for corner in [(-hl, -hw), (-hl, hw), (hl, -hw), (hl, hw)]:
        assert np.min(np.hypot(*(pts - corner).T)) < 1e-12
