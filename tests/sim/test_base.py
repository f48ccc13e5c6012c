import dataclasses
import math

import numpy as np
import pytest

from reflex_gym.backend import Base
from reflex_gym.geometry import Pose2D
from reflex_gym.robot import RobotParameters
from reflex_gym.sim.backend import SimBackend, StartPoseError
from reflex_gym.sim.base import SimulatedBase

from ..helpers import square_room

P = RobotParameters()


def test_base_drives_straight_and_turns_on_the_kinematic_circle():
    base = SimulatedBase(square_room(half_m=5.0), pose=Pose2D(0, 0, 0))
    assert isinstance(base, Base)
    base.set_drive(0.5)
    base.advance(2.0)
    assert base.pose.x_m == pytest.approx(0.5 * P.max_speed_m_s * 2.0, abs=1e-6)
    assert base.pose.y_m == pytest.approx(0.0, abs=1e-9) and base.collisions == 0
    # full left lock: the front axle runs on a circle of the minimum radius; one lap returns
    base.reset(Pose2D(0, 0, 0))
    base.set_steer(1)
    base.advance(2.0)
    st = base.status()
    assert st.left_limit and not st.right_limit and not st.centred and st.steering == 0
    base.set_drive(0.3)
    base.advance(2 * math.pi * P.min_turn_radius_m / (0.3 * P.max_speed_m_s))
    assert (base.pose.x_m, base.pose.y_m) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert base.pose.heading_rad == pytest.approx(0.0, abs=1e-6)


def test_steering_motor_timing_and_homing():
    base = SimulatedBase(square_room(), pose=Pose2D(0, 0, 0))
    base.set_steer(-1)
    base.advance(0.5)  # 40 deg/s for 0.5 s: 20 degrees, not yet at the lock
    assert math.degrees(base.steer_angle_rad) == pytest.approx(-20.0)
    assert not base.status().right_limit
    base.advance(1.0)
    assert base.status().right_limit and math.degrees(base.steer_angle_rad) == pytest.approx(-30.0)
    base.home_steering()
    assert base.status().homing
    base.advance(1.0)  # 30 degrees at 40 deg/s: 0.75 s
    st = base.status()
    assert not st.homing and st.centred
    assert abs(base.steer_angle_rad) <= P.home_tolerance_rad / 2 + 1e-12
    with pytest.raises(ValueError):
        base.set_steer(2)
    with pytest.raises(ValueError):
        base.set_drive(float("nan"))


def test_collision_is_counted_and_stops_the_drive():
    base = SimulatedBase(square_room(half_m=2.0), pose=Pose2D(0, 0, 0))
    base.set_drive(0.5)
    base.advance(5.0)
    assert base.collisions >= 1
    assert base.status().last_error == "collision" and base.status().drive == 0.0
    # the body stopped at the wall: its front at x = 2 m
    assert base.pose.x_m + P.length_m / 2 == pytest.approx(2.0, abs=0.02)


def test_a_start_pose_inside_an_obstacle_is_refused_with_its_coordinates():
    box = np.array([[1.5, -0.5], [2.5, -0.5], [2.5, 0.5], [1.5, 0.5]])
    world = dataclasses.replace(
        square_room(half_m=4.0), obstacles=(box,), start_pose=Pose2D(2.0, 0.0, 0.0)
    )
    with pytest.raises(StartPoseError, match=r"x 2\.00 m, y 0\.00 m"):
        SimBackend(world)
