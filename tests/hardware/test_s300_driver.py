import warnings

import numpy as np
import pytest
import serial

from reflex_gym.backend import Lidar
from reflex_gym.hardware.s300 import encode_telegram
from reflex_gym.hardware.s300.driver import (
    S300,
    S300ConnectionError,
    S300TimeoutError,
    check_baudrate,
)
from reflex_gym.hardware.s300.emulator import S300Emulator
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.load import load_world


def test_driver_reads_emulated_scans_over_loop_url():
    world = load_world("thesis-room")
    sim = SimulatedS300(world, noise=S300NoiseModel.noiseless(), seed=0)
    expected = SimulatedS300(world, noise=S300NoiseModel.noiseless(), seed=0).scan_at(
        world.start_pose
    )
    port = serial.serial_for_url("loop://", timeout=0.05)
    emu = S300Emulator(sim)
    dev = S300(port, timeout_s=2.0)
    assert isinstance(dev, Lidar)
    emu.start(port)
    try:
        with dev:
            first = dev.read_scan()
            second = dev.read_scan()
    finally:
        emu.stop()
    assert np.array_equal(first.ranges_m, expected.ranges_m)
    assert np.array_equal(first.reflector, expected.reflector)
    assert second.scan_number > first.scan_number
    assert dev.stats.crc_failures == 0 and dev.stats.telegrams >= 2


def test_timeout_names_what_arrived():
    port = serial.serial_for_url("loop://", timeout=0.05)
    port.write(b"\x13\x37" * 50)
    with (
        S300(port, timeout_s=0.3) as dev,
        pytest.raises(S300TimeoutError, match=r"received 100 bytes, 0 telegrams"),
    ):
        dev.read_scan()


class DyingPort:
    """A port that delivers one telegram and then fails like an unplugged USB adapter."""

    baudrate = 500_000
    port = "/dev/ttyUSB-test"

    def __init__(self) -> None:
        self.calls = 0
        self.tel = encode_telegram(np.full(541, 300, np.uint16), scan_number=1)

    def read(self, n: int) -> bytes:
        self.calls += 1
        if self.calls == 1:
            return self.tel
        raise serial.SerialException("device reports readiness to read but returned no data")

    def close(self) -> None:
        """Nothing to release."""


def test_lost_port_raises_a_connection_error_after_the_last_scan():
    dev = S300(DyingPort(), timeout_s=1.0)
    with dev:
        assert dev.read_scan().scan_number == 1
        with pytest.raises(S300ConnectionError, match="serial port failed"):
            dev.read_scan()


def test_baud_rate_warning():
    with pytest.warns(RuntimeWarning, match="115200 baud carries 10.4 telegrams/s"):
        assert check_baudrate(115_200) == pytest.approx(115_200 / 11_080)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_baudrate(500_000) > 25


def test_open_bad_port_is_a_clear_error():
    with pytest.raises(S300ConnectionError, match="cannot open /dev/does-not-exist"):
        S300.open("/dev/does-not-exist")
