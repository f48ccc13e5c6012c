"""The backend contract (reflex_gym.backend): the tests every backend passes.

Parametrised over the backends: the simulator (:class:`SimBackend`) and the robot's
(:class:`HardwareBackend`) against the real firmware in simavr moving a simulated robot, with
an emulated S300 scanning from where it moved (the rehearsal rig). The hardware runs in real
time, so its tolerances allow for the host's timing; it skips only where the AVR toolchain is
absent (and fails instead in CI, which builds it).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterator

import numpy as np
import pytest

from reflex_gym.backend import Backend, Base, Clock, Lidar, Odometry
from reflex_gym.geometry import Pose2D
from reflex_gym.hardware.backend import HardwareBackend
from reflex_gym.hardware.rehearsal import RehearsalRig
from reflex_gym.robot import RobotParameters, body_displacement
from reflex_gym.scan import S300_ANGLES_RAD, S300_NUM_BEAMS, S300_SCAN_PERIOD_S, Scan
from reflex_gym.sim.backend import SimBackend
from reflex_gym.world.model import Reflector

from .helpers import needs_firmware, square_room

#: the test world: a 4 x 4 m room, the robot's centre 1 m from the wall it faces (x = 2 m)
WALL_X_M = 2.0
START = Pose2D(1.0, 0.0, 0.0)


def contract_world():
    reflectors = tuple(
        Reflector(x, y) for x, y in ((-1.8, -1.8), (1.8, -1.8), (1.8, 1.8), (-1.8, 1.8))
    )
    return dataclasses.replace(square_room(2.0, reflectors), start_pose=START)


@pytest.fixture(params=["sim", pytest.param("hardware", marks=needs_firmware)])
def backend(request) -> Iterator[Backend]:
    world = contract_world()
    if request.param == "sim":
        b = SimBackend(world, physics_dt_s=0.04, seed=0)
        try:
            yield b
        finally:
            b.close()
        return
    with RehearsalRig(world) as rig:
        b = HardwareBackend.open(rig.lidar_port, rig.base_port)
        try:
            yield b
        finally:
            b.close()


def _until(backend: Backend, done, timeout_s: float, step_s: float = 0.04) -> bool:
    """Let time pass on the backend's clock until ``done()``; False after ``timeout_s``."""
    t_end = backend.clock.time_s + timeout_s
    while not done():
        if backend.clock.time_s >= t_end:
            return False
        backend.clock.wait(step_s)
    return True


def _tolerance(backend: Backend, sim: float, hardware: float) -> float:
    return sim if backend.odometry.exact else hardware


def test_backend_implements_the_contract(backend):
    assert isinstance(backend, Backend)
    assert isinstance(backend.clock, Clock) and isinstance(backend.odometry, Odometry)
    assert isinstance(backend.base, Base) and isinstance(backend.lidar, Lidar)
    assert isinstance(backend.params, RobotParameters)
    assert backend.odometry.exact is isinstance(backend, SimBackend)
    assert backend.odometry.collisions == 0 and backend.odometry.last_error == ""
    assert backend.odometry.drive_command == 0.0


def test_the_clock_waits_as_asked_and_refuses_bad_durations(backend):
    backend.clock.wait(0.0)  # the hardware counts from the previous call: start fresh
    t0 = backend.clock.time_s
    backend.clock.wait(0.2)
    dt = backend.clock.time_s - t0
    assert 0.2 - 1e-9 <= dt <= 0.2 + _tolerance(backend, 1e-9, 0.1)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="duration_s"):
            backend.clock.wait(bad)


def test_the_lidar_scans_the_world_from_where_the_robot_stands(backend):
    assert backend.lidar.scan_period_s == S300_SCAN_PERIOD_S
    scan = backend.lidar.read_scan()
    assert isinstance(scan, Scan) and scan.ranges_m.shape == (S300_NUM_BEAMS,)
    ahead = scan.ranges_m[np.abs(S300_ANGLES_RAD) < math.radians(1)]
    # the wall straight ahead, 1 m from the sensor (1 cm noise, whole centimetres)
    assert np.all(np.abs(ahead - (WALL_X_M - START.x_m)) < 0.05)
    assert scan.reflector.any()  # the reflectors in the corners ahead


def test_steering_goes_to_the_limit_switches_and_homes_to_the_centre_mark(backend):
    base, odo, p = backend.base, backend.odometry, backend.params
    base.set_steer(1)
    assert _until(backend, lambda: base.status().left_limit, timeout_s=3.0)
    assert odo.steer_angle_rad == pytest.approx(p.max_steer_rad, abs=1e-9)
    base.set_steer(-1)
    assert _until(backend, lambda: base.status().right_limit, timeout_s=3.0)
    assert odo.steer_angle_rad == pytest.approx(-p.max_steer_rad, abs=1e-9)
    base.home_steering()
    assert _until(backend, lambda: not base.status().homing, timeout_s=3.0)
    st = base.status()
    assert st.centred and st.steering == 0 and st.last_error == ""
    assert abs(odo.steer_angle_rad) <= p.home_tolerance_rad


def test_bad_commands_are_refused_and_change_nothing(backend):
    for bad in (math.nan, 1.5, -2.0):
        with pytest.raises(ValueError, match="drive command"):
            backend.base.set_drive(bad)
    for bad in (2, -3):
        with pytest.raises(ValueError, match="steering direction"):
            backend.base.set_steer(bad)
    assert backend.odometry.drive_command == 0.0 and backend.base.status().steering == 0


def test_driving_straight_moves_the_odometry_by_the_commanded_motion(backend):
    base, odo, p = backend.base, backend.odometry, backend.params
    base.home_steering()
    assert _until(backend, lambda: not base.status().homing, timeout_s=3.0)
    command = p.drive_speed_m_s / p.max_speed_m_s
    p0, d0 = odo.pose, odo.distance_m
    base.set_drive(command)
    expected = body_displacement(p, p.drive_speed_m_s, odo.steer_angle_rad, 0.5)
    assert odo.commanded_motion(0.5).as_array() == pytest.approx(expected, abs=1e-12)
    backend.clock.wait(1.0)
    base.stop()
    moved = p0.inverse().compose(odo.pose)
    tol = _tolerance(backend, 0.01, 0.06)
    assert moved.x_m == pytest.approx(p.drive_speed_m_s * 1.0, abs=tol)
    assert abs(moved.y_m) < tol and abs(moved.heading_rad) < math.radians(1)
    assert odo.distance_m - d0 == pytest.approx(moved.x_m, abs=tol)
    assert odo.drive_command == 0.0
    assert odo.commanded_motion(1.0).as_array() == pytest.approx([0.0, 0.0, 0.0])
    d1 = odo.distance_m
    backend.clock.wait(0.3)  # stopped: nothing moves
    assert odo.distance_m == d1
    # the scanner moved with the robot: the wall ahead is nearer by what it drove
    backend.lidar.read_scan()  # the hardware's newest scan may predate the stop
    ahead = backend.lidar.read_scan().ranges_m[np.abs(S300_ANGLES_RAD) < math.radians(1)]
    assert np.median(ahead) == pytest.approx(WALL_X_M - START.x_m - moved.x_m, abs=tol + 0.02)


def test_driving_at_a_wall_ends_in_one_contact_that_stops_the_drive(backend):
    """The simulator's bumper contact and the robot's protective stop look the same."""
    base, odo = backend.base, backend.odometry
    p0 = odo.pose
    base.set_drive(0.6)
    t_end = time.monotonic() + 10.0

    def stopped() -> bool:
        backend.lidar.read_scan()  # the robot's protective field is checked per scan
        return odo.collisions > 0 or time.monotonic() > t_end

    assert _until(backend, stopped, timeout_s=6.0)
    assert odo.collisions == 1 and odo.last_error == "collision"
    assert odo.drive_command == 0.0
    x = START.x_m + p0.inverse().compose(odo.pose).x_m  # where the odometry says it is
    assert 1.3 < x < WALL_X_M  # it drove, and stopped before the wall
    base.set_drive(-0.2)  # a new drive command clears the error
    assert odo.last_error == ""
    base.stop()


def test_close_stops_the_motors(backend):
    backend.base.set_drive(0.4)
    backend.clock.wait(0.1)
    backend.close()
    assert backend.odometry.drive_command == 0.0
