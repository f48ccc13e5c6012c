"""The hardware backend against the real firmware in simavr, and a rehearsal of
``reflex deploy`` (firmware in simavr + emulated S300 + a simulated robot)."""

import json
import time

import numpy as np
import pytest

from reflex_gym.apps.cli import main
from reflex_gym.hardware.arduino.base import ArduinoBase
from reflex_gym.hardware.arduino.simavr import SimulatedArduino
from reflex_gym.hardware.backend import HardwareBase, HardwareLidar
from reflex_gym.scan import S300_ANGLES_RAD, Scan

from .helpers import needs_firmware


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


@needs_firmware
def test_rehearsal_of_deploy_explores_with_the_firmware_moving_the_robot(tmp_path, capsys):
    out = tmp_path / "reh"
    code = main(
        [
            "rehearse",
            "--world",
            "thesis-room",
            "--max-steps",
            "1",
            "--stop-s",
            "0.5",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 1 and summary["collisions"] == 0
    assert summary["path_length_m"] > 3.0  # the look-around and one move were driven
    # the localized pose at the end agrees with where the simulated robot really is
    last = printed.strip().splitlines()
    end_line = next(line for line in last if line.startswith("the simulated robot ended"))
    x_true = float(end_line.split("x ")[1].split(" m")[0])
    rows = (out / "steps.csv").read_text().strip().splitlines()
    x_loc = float(rows[-1].split(",")[1])
    assert abs(x_true - x_loc) < 0.5  # robot centre (true) vs localized centre, m
    assert (out / "map.png").exists() and (out / "trajectory.png").exists()


def test_deploy_with_a_missing_port_says_which(tmp_path, capsys):
    code = main(["deploy", "--lidar", str(tmp_path / "s300"), "--base", str(tmp_path / "uno"),
                 "--area", "30", "--out", str(tmp_path / "out")])  # fmt: skip
    assert code == 2
    assert "uno: cannot open" in capsys.readouterr().err
