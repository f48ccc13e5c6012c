"""The host driver against the real firmware running in simavr (hardware/firmware).

CI builds the firmware and the harness (.ci/run) and sets REFLEX_REQUIRE_FIRMWARE=1, so these
tests fail there instead of skipping when the build is missing.
"""

import shutil
import subprocess
import time

import pytest
import serial

from reflex_gym.backend import Base
from reflex_gym.hardware.arduino.base import ArduinoBase, ArduinoConnectionError, ArduinoError
from reflex_gym.hardware.arduino.protocol import (
    ProtocolError,
    drive_command,
    parse_line,
    parse_status,
    steer_command,
)
from reflex_gym.hardware.arduino.simavr import SimulatedArduino

from ..helpers import needs_firmware


def test_protocol_lines_golden():
    assert drive_command(1.0) == b"D 255\n" and drive_command(-0.5) == b"D -128\n"
    assert steer_command(-1) == b"S -1\n"
    with pytest.raises(ValueError):
        drive_command(float("nan"))
    with pytest.raises(ValueError):
        steer_command(2)
    r = parse_line(b"OK V reflex-base 1.0\r\n")
    assert (r.kind, r.command, r.text) == ("OK", "V", "reflex-base 1.0")
    assert parse_line("DONE S L").text == "L"
    st = parse_status("left=0 right=1 centre=0 homing=0 homed=1 drive=-128 steer=0 err=none")
    assert (
        parse_status(
            "left=0 right=0 centre=0 homing=0 homed=0 drive=0 steer=0 err=homing timeout"
        ).error
        == "homing timeout"
    )
    assert st.right and st.homed and st.drive_pwm == -128 and st.error == "none"
    with pytest.raises(ProtocolError, match="not a reflex-base line"):
        parse_line("hello")
    with pytest.raises(ProtocolError, match="bad STATUS"):
        parse_status("left=0")


@pytest.fixture
def rig():
    with SimulatedArduino(start_angle_deg=12.0) as sim:
        base = ArduinoBase.open(sim.pty)
        try:
            yield sim, base
        finally:
            base.close()


@needs_firmware
def test_handshake_status_and_the_base_protocol(rig):
    _sim, base = rig
    assert isinstance(base, Base) and base.version == "1.0"
    st = base.status()
    assert not st.left_limit and not st.right_limit and not st.centred and st.drive == 0.0


@needs_firmware
def test_steering_stops_at_the_limit_switches_and_homes_to_the_mark(rig):
    sim, base = rig
    base.set_steer(1)
    s = sim.wait_state(lambda s: s.left, timeout_s=3.0)
    assert s.steer_deg == pytest.approx(30.0)
    sim.wait_state(lambda s: s.steer_motor == 0, timeout_s=1.0)  # the switch stopped it
    assert base.status().left_limit
    assert any(e.kind == "DONE" and e.text == "L" for e in base.events)
    base.home_steering()
    s = sim.wait_state(lambda s: s.centre and s.steer_motor == 0, timeout_s=3.0)
    assert abs(s.steer_deg) <= 0.25
    deadline = time.monotonic() + 1.0
    while base.status().homing and time.monotonic() < deadline:
        time.sleep(0.02)
    st = base.status()
    assert st.centred and not st.homing and st.last_error == ""


@needs_firmware
def test_drive_pwm_reaches_the_pins_and_stop_clears_it(rig):
    sim, base = rig
    base.set_drive(0.5)
    s = sim.wait_state(lambda s: s.drive > 0.4, timeout_s=1.0)
    assert s.drive == pytest.approx(128 / 255, abs=0.01)
    base.set_drive(-1.0)
    sim.wait_state(lambda s: s.drive == -1.0, timeout_s=1.0)
    base.stop()
    sim.wait_state(lambda s: s.drive == 0.0 and s.steer_motor == 0, timeout_s=1.0)


@needs_firmware
def test_the_watchdog_stops_the_motors_when_the_host_goes_quiet():
    with SimulatedArduino() as sim:
        port = serial.serial_for_url(sim.pty, baudrate=115200, timeout=0.05)
        port.write(b"D 200\n")
        sim.wait_state(lambda s: s.drive > 0.7, timeout_s=1.0)
        t0 = sim.state.t_s
        s = sim.wait_state(lambda s: s.drive == 0.0, timeout_s=2.0)  # no keep-alive: stops
        assert 0.45 <= s.t_s - t0 <= 0.7
        time.sleep(0.05)
        assert b"ERR W watchdog" in port.read(200)
        port.close()


@needs_firmware
def test_malformed_commands_are_refused_and_change_nothing(rig):
    sim, base = rig
    with pytest.raises(ArduinoError, match="expected an integer"):
        base.send_raw("D fast")
    with pytest.raises(ArduinoError, match="expected an integer"):
        base.send_raw("D 300")
    with pytest.raises(ArduinoError, match="expected -1, 0 or 1"):
        base.send_raw("S 2")
    with pytest.raises(ArduinoError, match="unknown command"):
        base.send_raw("Z")
    with pytest.raises(ArduinoError, match="line too long"):
        base.send_raw("D " + "1" * 40)
    assert base.status().drive == 0.0 and sim.state.drive == 0.0


@needs_firmware
def test_homing_times_out_when_the_mark_is_never_seen():
    with SimulatedArduino(ir_broken=True, start_angle_deg=5.0) as sim:
        with ArduinoBase.open(sim.pty) as base:
            base.home_steering()
            deadline = time.monotonic() + 7.0
            while time.monotonic() < deadline and not any(
                e.kind == "ERR" and e.command == "H" for e in base.events
            ):
                time.sleep(0.05)
            st = base.status()
            assert st.last_error == "homing timeout" and not st.homing
            assert sim.state.steer_motor == 0


@needs_firmware
def test_a_lost_port_raises_and_the_firmware_stops_the_motors(rig):
    sim, base = rig
    base.set_drive(0.6)
    sim.wait_state(lambda s: s.drive > 0.5, timeout_s=1.0)
    base.port.close()  # the USB cable pulled
    with pytest.raises(ArduinoConnectionError):
        base.set_drive(0.6)
    sim.wait_state(lambda s: s.drive == 0.0, timeout_s=1.5)  # the watchdog, 500 ms
    base.reconnect()
    assert base.status().last_error == "watchdog"


@pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="no AVR toolchain")
def test_the_firmware_builds_without_compiler_warnings(tmp_path):
    from reflex_gym.hardware.arduino.simavr import FIRMWARE_DIR

    done = subprocess.run(
        ["make", "-C", str(FIRMWARE_DIR), "firmware", f"BUILD={tmp_path}/build"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "build" / "reflex_base.elf").stat().st_size > 1000
    log = done.stdout + done.stderr
    assert "warning:" not in log, [line for line in log.splitlines() if "warning:" in line]
