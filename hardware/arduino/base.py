"""``ArduinoBase``: the host driver of the reflex-base firmware; implements
:class:`reflex_gym.backend.Base`.

The pyserial port is injected (``ArduinoBase(port)``) or opened once at the top with
``ArduinoBase.open(url)`` (``serial.serial_for_url``: ``/dev/ttyACM0``, a simavr pty,
``socket://``...). A reader thread parses every line; commands wait for their ``OK``/``ERR``
with a timeout and are retried (all commands are idempotent); a keep-alive ``P`` goes out
whenever nothing else was sent for 150 ms, so the firmware's 500 ms watchdog stops the motors
only when the host is gone. When the port fails the driver raises
:class:`ArduinoConnectionError` on every call (the motors stop by the watchdog within 0.5 s;
``close()`` sends ``X`` first when it still can); :meth:`reconnect` opens it again.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import serial

from reflex_gym.backend import BaseStatus
from reflex_gym.hardware.arduino.protocol import (
    FIRMWARE_NAME,
    ProtocolError,
    Reply,
    drive_command,
    parse_line,
    parse_status,
    steer_command,
)

__all__ = ["ArduinoBase", "ArduinoConnectionError", "ArduinoError", "ArduinoTimeoutError"]

DEFAULT_BAUDRATE = 115_200
KEEPALIVE_S = 0.15


class ArduinoError(RuntimeError):
    """The base refused a command (an ``ERR`` reply); the message holds its reason."""


class ArduinoTimeoutError(TimeoutError):
    """No reply within the timeout after every retry."""


class ArduinoConnectionError(ConnectionError):
    """The serial port failed or was closed."""


class _Pending:
    __slots__ = ("event", "letter", "reply")

    def __init__(self, letter: str) -> None:
        self.letter = letter
        self.event = threading.Event()
        self.reply: Reply | None = None


class ArduinoBase:
    """The robot base over a serial port (module docstring).

    Args:
        port: an open pyserial port (115200 baud).
        timeout_s: how long one try of a command waits for its reply.
        retries: further tries after a timeout.
        boot_timeout_s: how long the handshake waits for the firmware (an UNO resets when
            its port opens and boots in about 1.5 s).
        reopen: makes a new port for :meth:`reconnect` (``open`` sets it).
    """

    def __init__(
        self,
        port: serial.SerialBase,
        *,
        timeout_s: float = 0.3,
        retries: int = 2,
        boot_timeout_s: float = 3.0,
        reopen: Callable[[], serial.SerialBase] | None = None,
    ) -> None:
        self.timeout_s = timeout_s
        self.retries = retries
        self.boot_timeout_s = boot_timeout_s
        self._reopen = reopen
        self._lock = threading.Lock()
        self._write_lock = threading.Lock()
        self._pending: list[_Pending] = []
        self._homing = False
        self._homed = False
        self._last_error = ""
        self._drive = 0.0
        self._steer = 0
        self.protocol_errors = 0  #: lines that were not in the protocol
        self.events: list[Reply] = []  #: DONE and asynchronous ERR lines, oldest first
        self.version = ""
        self._start(port)

    @classmethod
    def open(cls, url: str, baudrate: int = DEFAULT_BAUDRATE, **kwargs) -> ArduinoBase:
        """Open ``url`` with ``serial.serial_for_url`` and hand-shake."""

        def make() -> serial.SerialBase:
            return serial.serial_for_url(url, baudrate=baudrate, timeout=0.05)

        try:
            port = make()
        except (serial.SerialException, OSError) as exc:
            raise ArduinoConnectionError(f"{url}: cannot open: {exc}") from exc
        return cls(port, reopen=make, **kwargs)

    # -- connection --------------------------------------------------------------------------
    def _start(self, port: serial.SerialBase) -> None:
        self.port = port
        self._lost: BaseException | None = None
        self._closing = False
        self._last_write = 0.0
        self._reader = threading.Thread(target=self._read_loop, name="arduino-reader", daemon=True)
        self._reader.start()
        self._handshake()
        self._keepalive = threading.Thread(
            target=self._keepalive_loop, name="arduino-keepalive", daemon=True
        )
        self._keepalive.start()

    def _handshake(self) -> None:
        deadline = time.monotonic() + self.boot_timeout_s
        while True:
            try:
                r = self._request(b"V\n", "V", timeout_s=0.25, retries=0)
                break
            except ArduinoTimeoutError:
                if time.monotonic() > deadline:
                    self._shutdown()
                    raise ArduinoTimeoutError(
                        f"{self._name()}: no reply to V (version) within {self.boot_timeout_s:.1f} s: "
                        "is the reflex-base firmware flashed and the baud rate 115200?"
                    ) from None
        if not r.text.startswith(FIRMWARE_NAME + " "):
            self._shutdown()
            raise ArduinoError(f"{self._name()}: not the reflex-base firmware: {r.text!r}")
        self.version = r.text.split(" ", 1)[1]
        if not self.version.startswith("1."):
            self._shutdown()
            raise ArduinoError(
                f"{self._name()}: firmware version {self.version} unsupported (need 1.x)"
            )

    def _name(self) -> str:
        return str(getattr(self.port, "port", None) or getattr(self.port, "name", "port"))

    def reconnect(self) -> None:
        """Close and open the port again (``open`` made it), and hand-shake."""
        if self._reopen is None:
            raise ArduinoConnectionError("reconnect needs a base made with ArduinoBase.open(url)")
        self._shutdown()
        try:
            port = self._reopen()
        except (serial.SerialException, OSError) as exc:
            raise ArduinoConnectionError(f"reconnect: cannot open the port: {exc}") from exc
        self._start(port)

    def _shutdown(self) -> None:
        self._closing = True
        try:
            self.port.close()
        except Exception:  # closing a failed port may fail again
            pass
        for t in (getattr(self, "_reader", None), getattr(self, "_keepalive", None)):
            if t is not None and t is not threading.current_thread():
                t.join(timeout=1.0)
        with self._lock:
            for p in self._pending:
                p.event.set()
            self._pending.clear()

    def close(self) -> None:
        """Stop both motors (when the port still works) and close the port."""
        if self._lost is None and not self._closing:
            try:
                self.stop()
            except (ArduinoError, ArduinoTimeoutError, ArduinoConnectionError):
                pass
        self._shutdown()

    def __enter__(self) -> ArduinoBase:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- threads ------------------------------------------------------------------------------
    def _read_loop(self) -> None:
        buf = b""
        while not self._closing:
            try:
                # whatever is there, or block for the first byte: read(256) would wait for
                # the port's timeout whenever a reply is shorter (50 ms per command)
                chunk = self.port.read(max(1, getattr(self.port, "in_waiting", 0) or 0))
            except Exception as exc:  # any failure of the port ends the link
                if not self._closing:
                    self._fail(exc)
                return
            if not chunk:
                continue
            buf += chunk
            while b"\n" in buf:
                raw, buf = buf.split(b"\n", 1)
                if raw.strip():
                    self._on_line(raw)
            if len(buf) > 4096:  # no newline in 4 KB: not our firmware talking
                self.protocol_errors += 1
                buf = b""

    def _keepalive_loop(self) -> None:
        while not self._closing and self._lost is None:
            time.sleep(KEEPALIVE_S / 3)
            if time.monotonic() - self._last_write >= KEEPALIVE_S:
                try:
                    self._write(b"P\n")
                except ArduinoConnectionError:
                    return

    def _fail(self, exc: BaseException) -> None:
        self._lost = exc
        with self._lock:
            for p in self._pending:
                p.event.set()

    def _on_line(self, raw: bytes) -> None:
        try:
            r = parse_line(raw)
        except ProtocolError:
            self.protocol_errors += 1
            return
        if r.kind == "STATUS":
            r = Reply("OK", "Q", r.text)  # the reply to Q
        if r.kind in ("OK", "ERR"):
            with self._lock:
                match = next((p for p in self._pending if p.letter == r.command), None)
                if match is None and r.command == "?":
                    match = self._pending[0] if self._pending else None
                if match is not None:
                    self._pending.remove(match)
                    match.reply = r
                    match.event.set()
                    return
        # asynchronous: steering moves ending, the watchdog, or a reply nobody waits for
        if r.kind == "DONE" and r.command == "H":
            self._homing, self._homed = False, True
        elif r.kind == "ERR" and r.command == "H":
            self._homing, self._last_error = False, "homing " + r.text
        elif r.kind == "ERR" and r.command == "W":
            self._last_error, self._drive, self._steer, self._homing = "watchdog", 0.0, 0, False
        elif r.kind == "DONE" and r.command == "S":
            self._steer = 0
        if r.kind in ("DONE", "ERR"):
            self.events.append(r)

    def _write(self, data: bytes) -> None:
        if self._lost is not None:
            raise ArduinoConnectionError(f"{self._name()}: port lost: {self._lost}")
        with self._write_lock:
            try:
                self.port.write(data)
                self.port.flush()
            except Exception as exc:  # any write failure ends the link
                self._fail(exc)
                raise ArduinoConnectionError(f"{self._name()}: write failed: {exc}") from exc
            self._last_write = time.monotonic()

    def _request(
        self, data: bytes, letter: str, timeout_s: float | None = None, retries: int | None = None
    ) -> Reply:
        tries = 1 + (self.retries if retries is None else retries)
        for _ in range(tries):
            p = _Pending(letter)
            with self._lock:
                self._pending.append(p)
            self._write(data)
            p.event.wait(self.timeout_s if timeout_s is None else timeout_s)
            if self._lost is not None:
                raise ArduinoConnectionError(f"{self._name()}: port lost: {self._lost}")
            if p.reply is not None:
                if p.reply.kind == "ERR":
                    raise ArduinoError(f"{data.decode().strip()!r} refused: {p.reply.text}")
                return p.reply
            with self._lock:
                if p in self._pending:
                    self._pending.remove(p)
        raise ArduinoTimeoutError(
            f"{self._name()}: no reply to {data.decode().strip()!r} after {tries} tries"
        )

    @property
    def last_error(self) -> str:
        """The last error the firmware reported ("" when none): "watchdog", "homing timeout"."""
        return self._last_error

    # -- Base protocol ---------------------------------------------------------------------------
    def home_steering(self) -> None:
        """Start homing; ``status().homing`` until the firmware reports ``DONE H``."""
        self._homing = True
        self._request(b"H\n", "H")

    def set_drive(self, command: float) -> None:
        """Drive command -1 .. 1 (fraction of full PWM)."""
        self._request(drive_command(command), "D")
        self._drive = float(command)
        if command != 0.0 and self._last_error == "watchdog":
            self._last_error = ""

    def set_steer(self, direction: int) -> None:
        """+1 towards the left lock, -1 towards the right lock, 0 stop."""
        self._request(steer_command(direction), "S")
        self._steer = int(direction)
        self._homing = False

    def stop(self) -> None:
        """Stop both motors."""
        self._request(b"X\n", "X")
        self._drive, self._steer, self._homing = 0.0, 0, False

    def status(self) -> BaseStatus:
        """Ask the firmware (``Q``): switches, homing, motor commands, last error."""
        r = self._request(b"Q\n", "Q")
        st = parse_status(r.text)
        if st.error not in ("none", "") and not self._last_error:
            self._last_error = st.error
        self._homing = st.homing
        return BaseStatus(
            left_limit=st.left,
            right_limit=st.right,
            centred=st.centre,
            homing=st.homing,
            drive=st.drive_pwm / 255.0,
            steering=st.steer,
            last_error=self._last_error,
        )

    def send_raw(self, line: str) -> Reply:
        """Send one line as it is (for bring-up and tests) and return the reply."""
        letter = line.strip()[:1] or "?"
        return self._request((line.rstrip("\n") + "\n").encode("ascii"), letter)
