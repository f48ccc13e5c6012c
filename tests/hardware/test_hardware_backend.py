"""The hardware backend against the real firmware in simavr, and a rehearsal of
``reflex deploy`` (firmware in simavr + emulated S300 + a simulated robot)."""

import time

import numpy as np
import pytest

from reflex_gym.hardware.arduino.base import ArduinoBase
from reflex_gym.hardware.arduino.simavr import SimulatedArduino
from reflex_gym.hardware.backend import HardwareBase, HardwareLidar
from reflex_gym.scan import S300_ANGLES_RAD, Scan

from ..helpers import needs_firmware


class FakeS300:
    """Hands out a given scan."""

    def __init__(self, scan):
        self.scan = scan

    def read_scan(self, timeout_s=None):
        return self.scan


def scan_with_obstacle_ahead(range_m):
    r = np.full(541, 10.0)
    r[np.abs(S300_ANGLES_RAD) < np.radians(5)] = range_m
    return Scan(r, np.zeros(541, bool))


@needs_firmware
def test_protective_field_stops_the_real_firmware_and_counts_a_collision():
    with SimulatedArduino() as sim, ArduinoBase.open(sim.pty) as arduino:
        base = HardwareBase(arduino)
        lidar = HardwareLidar(
            FakeS300(scan_with_obstacle_ahead(2.0)), base, protective_distance_m=0.35
        )
        base.set_drive(0.5)
        sim.wait_state(lambda s: s.drive > 0.4, timeout_s=1.0)
        lidar.read_scan()  # 2 m ahead: nothing happens
        assert base.collisions == 0 and base.drive_command == 0.5
        lidar.s300 = FakeS300(scan_with_obstacle_ahead(0.25))
        lidar.read_scan()
        assert base.collisions == 1 and base.last_error == "collision"
        assert "nearest 0.25 m" in base.protective_stop_reason
        sim.wait_state(lambda s: s.drive == 0.0, timeout_s=1.0)
        # odometry advanced while driving, the clock is real time
        base.wait(0.0)  # time since the previous call counts: start a fresh interval
        t0 = base.time_s
        base.wait(0.1)
        assert base.time_s - t0 >= 0.099 and base.distance_m > 0.0


@needs_firmware
def test_steering_estimate_follows_the_switches():
    with SimulatedArduino() as sim, ArduinoBase.open(sim.pty) as arduino:
        base = HardwareBase(arduino)
        base.set_steer(-1)
        sim.wait_state(lambda s: s.right, timeout_s=3.0)
        time.sleep(0.05)
        assert base.status().right_limit
        assert base.steer_angle_rad == pytest.approx(-base.params.max_steer_rad)
