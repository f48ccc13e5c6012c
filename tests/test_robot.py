import math

import pytest

from reflex_gym.robot import RobotParameters

P = RobotParameters()


def test_robot_parameters_derived_values():
    assert P.max_speed_m_s == pytest.approx(math.pi * 0.10 * 160 / 60)
    assert P.min_turn_radius_m == pytest.approx(0.35 / math.tan(math.radians(30)))
    assert P.lock_to_lock_s == pytest.approx(1.5)
    with pytest.raises(ValueError, match="drive_speed_m_s"):
        RobotParameters(drive_speed_m_s=2.0)
    with pytest.raises(ValueError, match="width_m"):
        RobotParameters(width_m=float("nan"))
