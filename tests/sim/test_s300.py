import math

import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.scan import S300_ANGLES_RAD
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300, reflector_detection_range_m
from reflex_gym.world.model import Reflector

from ..helpers import square_room, square_room_ranges


def test_noiseless_scan_is_closed_form_rounded_to_cm(room):
    sensor = SimulatedS300(room, noise=S300NoiseModel.noiseless())
    pose = Pose2D(0.4, -0.7, 0.9)
    scan = sensor.scan_at(pose)
    exact = square_room_ranges(0.4, -0.7, 0.9, S300_ANGLES_RAD, 2.0)
    np.testing.assert_array_equal(scan.ranges_m, np.round(exact * 100) / 100)
    assert not scan.reflector.any()


def test_noise_is_seeded_and_has_the_documented_sigma(room):
    a = SimulatedS300(room, seed=3)
    b = SimulatedS300(room, seed=3)
    c = SimulatedS300(room, seed=4)
    pose = Pose2D(0.0, 0.0, 0.0)
    sa, sb, sc = a.scan_at(pose), b.scan_at(pose), c.scan_at(pose)
    assert np.array_equal(sa.ranges_m, sb.ranges_m)
    assert not np.array_equal(sa.ranges_m, sc.ranges_m)
    exact = square_room_ranges(0, 0, 0, S300_ANGLES_RAD, 2.0)
    errors = np.concatenate([a.scan_at(pose).ranges_m - exact for _ in range(200)])
    # sigma 1 cm plus rounding to 1 cm (uniform, sigma 0.29 cm): about 1.04 cm
    assert np.std(errors) == pytest.approx(math.hypot(0.01, 0.01 / math.sqrt(12)), rel=0.05)
    assert abs(np.mean(errors)) < 0.0005


def test_mount_offset_moves_the_sensor(room):
    mount = Pose2D(0.3, 0.1, math.pi / 2)
    sensor = SimulatedS300(room, noise=S300NoiseModel.noiseless(), mount=mount)
    robot = Pose2D(-0.5, 0.2, -0.4)
    sp = sensor.sensor_pose(robot)
    scan = sensor.scan_at(robot)
    exact = square_room_ranges(sp.x_m, sp.y_m, sp.heading_rad, S300_ANGLES_RAD, 2.0)
    np.testing.assert_array_equal(scan.ranges_m, np.round(exact * 100) / 100)
    assert sp.heading_rad == pytest.approx(-0.4 + math.pi / 2)


def test_beyond_max_range_is_no_return():
    big = square_room(half_m=20.0)
    sensor = SimulatedS300(big, noise=S300NoiseModel(range_sigma_m=0.0, max_range_m=10.0))
    scan = sensor.scan_at(Pose2D(0, 0, 0))
    assert np.isinf(scan.ranges_m).all()


def test_reflector_beams_flagged_and_dropouts_counted():
    world = square_room(reflectors=(Reflector(1.5, 0.0, 0.08),))
    sensor = SimulatedS300(world, noise=S300NoiseModel.noiseless())
    scan = sensor.scan_at(Pose2D(0, 0, 0))
    flagged = np.flatnonzero(scan.reflector)
    # asin(0.04/1.5) = 1.53 deg -> beams -1.5 .. +1.5 degrees = 7 beams around index 270
    assert flagged.tolist() == list(range(267, 274))
    assert scan.ranges_m[270] == pytest.approx(1.46)
    noisy = SimulatedS300(world, noise=S300NoiseModel(dropout_probability=0.2), seed=1)
    drops = [np.isinf(noisy.scan_at(Pose2D(0, 0, 0)).ranges_m).mean() for _ in range(50)]
    assert np.mean(drops) == pytest.approx(0.2, abs=0.02)


def test_time_and_scan_number_advance(room):
    sensor = SimulatedS300(room)
    s0, s1 = sensor.read_scan(), sensor.read_scan()
    assert (s0.scan_number, s1.scan_number) == (0, 1)
    assert s1.timestamp_s - s0.timestamp_s == pytest.approx(0.040)


def test_detection_range_of_an_8cm_reflector():
    assert reflector_detection_range_m(0.08) == pytest.approx(9.167, abs=1e-3)


@pytest.mark.parametrize(
    "kwargs", [{"range_sigma_m": -1}, {"dropout_probability": 2}, {"max_range_m": 100}]
)
def test_bad_noise_parameters(kwargs):
    with pytest.raises(ValueError):
        S300NoiseModel(**kwargs)
