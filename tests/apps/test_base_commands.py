"""``reflex base``: bring-up of the Arduino base, against the real firmware in simavr."""

import time

import pytest

from reflex_gym.apps.cli import main
from reflex_gym.hardware.arduino.simavr import SimulatedArduino

from ..helpers import needs_firmware


@pytest.fixture
def sim():
    with SimulatedArduino(start_angle_deg=12.0) as s:
        yield s


def _base(sim, capsys, *action):
    code = main(["base", "--port", sim.pty, *action])
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out, out.err


@needs_firmware
def test_ping_and_status(sim, capsys):
    code, out, _ = _base(sim, capsys, "ping")
    assert code == 0 and "reflex-base firmware 1.0 answers: ping" in out
    code, out, _ = _base(sim, capsys, "status")
    assert code == 0
    assert "left limit off, right limit off, centre mark off, homing no, drive +0.00" in out


@needs_firmware
def test_steer_to_each_lock_then_home_to_the_centre(sim, capsys):
    code, out, _ = _base(sim, capsys, "steer", "left")
    assert code == 0 and "at the left lock" in out and "left limit ON" in out
    # the harness reports its state every 20 ms on a pipe another thread reads: the report
    # read last may predate the answer the command printed (a loaded CI host read 29.86
    # degrees, the motor still running, after "left limit ON")
    state = sim.wait_state(lambda s: s.left, 2.0)
    assert state.steer_deg == pytest.approx(30.0)
    assert sim.wait_state(lambda s: s.steer_motor == 0, 2.0).steer_deg == pytest.approx(30.0)
    code, out, _ = _base(sim, capsys, "steer", "right")
    assert code == 0 and "right limit ON" in out
    assert sim.wait_state(lambda s: s.right, 2.0).steer_deg == pytest.approx(-30.0)
    code, out, _ = _base(sim, capsys, "home")
    assert code == 0 and "homed: the steering stands on the centre mark" in out
    assert abs(sim.state.steer_deg) <= 0.25


@needs_firmware
def test_a_short_drive_reaches_the_pins_and_ends_stopped(sim, capsys):
    t0 = time.monotonic()
    code, out, _ = _base(sim, capsys, "drive", "-128", "--seconds", "0.6")
    assert code == 0 and "while driving: " in out and "drive -0.50 (-128 PWM)" in out
    assert time.monotonic() - t0 >= 0.6
    assert "stopped: left limit" in out and "drive +0.00" in out.split("stopped:")[1]
    sim.wait_state(lambda s: s.drive == 0.0, timeout_s=1.0)
    assert "last error none" in out  # the keep-alive held the watchdog off
    code, _, err = _base(sim, capsys, "drive", "300")
    assert code == 2 and "drive PWM must be in -255..255, got 300" in err


@needs_firmware
def test_homing_that_never_sees_the_mark_fails_clearly(capsys):
    with SimulatedArduino(ir_broken=True, start_angle_deg=5.0) as broken:
        code, out, err = _base(broken, capsys, "home")
    assert "homing the steering" in out
    assert code == 1 and "homing failed" in err and "IR sensor" in err


def test_a_port_that_does_not_answer_times_out_with_a_clear_error(capsys):
    code = main(["base", "--port", "loop://", "--boot-timeout", "0.5", "ping"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("reflex: error: ") and "Traceback" not in err
