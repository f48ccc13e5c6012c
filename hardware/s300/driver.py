"""The S300 driver: a pyserial port read by a thread, decoded into scans.

The port is injected (``S300(port)``), or opened once at the top with
``S300.open(url, baudrate)`` through ``serial.serial_for_url``, so ``/dev/ttyUSB0``,
``loop://``, ``socket://host:port`` and ``spy://`` URLs all work. Implements
:class:`reflex_gym.backend.Lidar`.
"""

from __future__ import annotations

import threading
import time
import warnings
from collections.abc import Callable

import serial

from reflex_gym.hardware.s300.protocol import TELEGRAM_BYTES_541, MeasuredDataTelegram
from reflex_gym.hardware.s300.stream import StreamStats, TelegramStream
from reflex_gym.scan import S300_SCAN_PERIOD_S, Scan

__all__ = ["DEFAULT_BAUDRATE", "S300", "S300ConnectionError", "S300TimeoutError", "check_baudrate"]

DEFAULT_BAUDRATE = 500_000
_BITS_PER_BYTE = 10  # start + 8 data + stop


class S300TimeoutError(TimeoutError):
    """No valid telegram arrived in time; the message says what did arrive."""


class S300ConnectionError(ConnectionError):
    """The serial port failed (unplugged, closed)."""


def check_baudrate(baudrate: int) -> float:
    """Telegrams per second ``baudrate`` can carry; warns when fewer than the S300's 25.
    Raises ``ValueError`` for a baud rate that is not a positive whole number."""
    if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate < 1:
        raise ValueError(f"baud rate must be a whole number of at least 1, got {baudrate!r}")
    per_s = baudrate / (_BITS_PER_BYTE * TELEGRAM_BYTES_541)
    if per_s < 1.0 / S300_SCAN_PERIOD_S:
        warnings.warn(
            f"{baudrate} baud carries {per_s:.1f} telegrams/s ({1000 / per_s:.0f} ms each), fewer than the "
            f"S300's 25 scans/s: scans will be dropped; configure the scanner and the converter for 500000 baud",
            RuntimeWarning,
            stacklevel=3,
        )
    return per_s


class S300:
    """Reads S300 telegrams from ``port`` in a background thread.

    Args:
        port: an open pyserial port (any ``SerialBase``).
        timeout_s: how long :meth:`read_scan` waits for a new valid telegram.
        clock: the time source for scan timestamps (seconds).
    """

    scan_period_s: float = S300_SCAN_PERIOD_S

    def __init__(
        self,
        port: serial.SerialBase,
        *,
        timeout_s: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.port = port
        self.timeout_s = timeout_s
        self.clock = clock
        self.stream = TelegramStream()
        self._cond = threading.Condition()
        self._latest: tuple[MeasuredDataTelegram, float] | None = None
        self._serial_of_latest = 0
        self._delivered = 0
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        #: called with every chunk of bytes read and the clock's time (a flight recorder)
        self.on_bytes: Callable[[bytes, float], None] | None = None
        baud = getattr(port, "baudrate", None)
        if (
            isinstance(baud, int)
            and baud > 0
            and not getattr(port, "port", "").startswith(("loop://", "socket://"))
        ):
            check_baudrate(baud)

    @classmethod
    def open(cls, url: str, baudrate: int = DEFAULT_BAUDRATE, **kwargs) -> S300:
        """Open ``url`` with ``serial.serial_for_url`` and start reading."""
        check_baudrate(baudrate)
        try:
            port = serial.serial_for_url(url, baudrate=baudrate, timeout=0.05)
        except (serial.SerialException, ValueError) as exc:
            raise S300ConnectionError(f"cannot open {url}: {exc}") from exc
        dev = cls(port, **kwargs)
        dev.start()
        return dev

    # -- thread ------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the reader thread (idempotent)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="s300-reader", daemon=True)
            self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.port.read(max(1, getattr(self.port, "in_waiting", 0) or 0) or 4096)
            except Exception as exc:
                with self._cond:
                    self._error = exc
                    self._cond.notify_all()
                return
            if not data:
                continue
            now = self.clock()
            if self.on_bytes is not None:
                self.on_bytes(bytes(data), now)
            tels = self.stream.feed(data)
            if tels:
                with self._cond:
                    self._latest = (tels[-1], now)
                    self._serial_of_latest += len(tels)
                    self._cond.notify_all()

    def close(self) -> None:
        """Stop the thread and close the port."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        try:
            self.port.close()
        except Exception:
            self._error = self._error or RuntimeError("port close failed")

    def __enter__(self) -> S300:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- reading -------------------------------------------------------------------------------
    @property
    def stats(self) -> StreamStats:
        """The stream counters (telegrams, CRC failures, skipped bytes, ...)."""
        return self.stream.stats

    def read_telegram(self, timeout_s: float | None = None) -> tuple[MeasuredDataTelegram, float]:
        """The newest telegram not returned before, with its host arrival time; blocks."""
        self.start()
        limit = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + limit
        with self._cond:
            while self._serial_of_latest == self._delivered:
                if self._error is not None:
                    raise S300ConnectionError(f"serial port failed: {self._error}") from self._error
                left = deadline - time.monotonic()
                if left <= 0:
                    st = self.stats
                    raise S300TimeoutError(
                        f"no valid S300 telegram in {limit:.2f} s: received {st.bytes_received} bytes, "
                        f"{st.telegrams} telegrams, {st.crc_failures} CRC failures, {st.skipped_bytes} "
                        "skipped bytes; check the baud rate (500000), the RS-422 wiring and that the "
                        "scanner's continuous data output is configured"
                    )
                self._cond.wait(timeout=left)
            self._delivered = self._serial_of_latest
            return self._latest  # type: ignore[return-value]

    def read_scan(self, timeout_s: float | None = None) -> Scan:
        """The newest complete scan not returned before (blocks up to ``timeout_s``)."""
        tel, t = self.read_telegram(timeout_s)
        return tel.to_scan(timestamp_s=t)
