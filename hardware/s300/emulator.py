"""An S300 emulator: the byte stream a real scanner sends, from simulated scans."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import serial

from reflex_gym.geometry import Pose2D
from reflex_gym.hardware.s300.protocol import PROTOCOL_1_03, encode_telegram
from reflex_gym.scan import S300_SCAN_PERIOD_S
from reflex_gym.sim.s300 import SimulatedS300

__all__ = ["S300Emulator"]


class S300Emulator:
    """Encodes scans of ``sensor`` as telegrams; can stream them into a serial port at 25 Hz.

    Args:
        sensor: the simulated scanner.
        pose: a callable giving the robot pose (world frame) for each scan.
        protocol, size_convention: the telegram format to emulate.
    """

    def __init__(
        self,
        sensor: SimulatedS300,
        pose: Callable[[], Pose2D] | None = None,
        *,
        protocol: str = PROTOCOL_1_03,
        size_convention: str | None = None,
    ) -> None:
        self.sensor = sensor
        self.pose = pose or (lambda: sensor.world.start_pose)
        self.protocol = protocol
        self.size_convention = size_convention
        self.telegram_number = 0
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def next_telegram(self) -> bytes:
        """The next scan as a telegram (scan and telegram numbers advance)."""
        scan = self.sensor.scan_at(self.pose())
        tel = encode_telegram(
            scan,
            protocol=self.protocol,
            size_convention=self.size_convention,
            telegram_number=self.telegram_number & 0xFFFF,
        )
        self.telegram_number += 1
        return tel

    def run(
        self,
        port: serial.SerialBase,
        duration_s: float | None = None,
        period_s: float = S300_SCAN_PERIOD_S,
    ) -> None:
        """Write telegrams to ``port`` every ``period_s`` until stopped (or ``duration_s``)."""
        start = time.monotonic()
        k = 0
        while not self._stop.is_set():
            if duration_s is not None and time.monotonic() - start >= duration_s:
                return
            port.write(self.next_telegram())
            k += 1
            delay = start + k * period_s - time.monotonic()
            if delay > 0:
                self._stop.wait(delay)

    def start(self, port: serial.SerialBase, **kwargs) -> None:
        """:meth:`run` in a background thread."""
        self._thread = threading.Thread(target=self.run, args=(port,), kwargs=kwargs, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the background thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
