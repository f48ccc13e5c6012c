"""Running the real firmware in simavr: :class:`SimulatedArduino` starts
``hardware/firmware/build/simavr_harness`` on the built ELF and reads the harness's model
state (steering angle, drive duty, switches) as it reports it every 20 ms of simulated time.

``make -C hardware/firmware firmware harness`` builds both (``.ci/run`` does). The harness
runs in real time, so the firmware's watchdog and the host's timeouts share a clock.
"""

from __future__ import annotations

import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FIRMWARE_DIR", "HarnessState", "SimulatedArduino", "firmware_built"]

FIRMWARE_DIR = Path(__file__).resolve().parents[1] / "firmware"
HARNESS = FIRMWARE_DIR / "build" / "simavr_harness"
ELF = FIRMWARE_DIR / "build" / "reflex_base.elf"


def firmware_built() -> bool:
    """Are the firmware ELF and the harness built?"""
    return HARNESS.is_file() and ELF.is_file()


@dataclass(frozen=True)
class HarnessState:
    """One ``STATE`` report: simulated time (s), drive duty (-1..1), steering angle (deg,
    positive = left), steering motor (-1/0/1), switches and the IR mark."""

    t_s: float
    drive: float
    steer_deg: float
    steer_motor: int
    left: bool
    right: bool
    centre: bool


class SimulatedArduino:
    """The firmware in simavr, as a context manager; ``pty`` is the UART's device path.

    Args:
        ir_broken: the IR centre sensor never sees the mark (tests the homing timeout).
        start_angle_deg: where the steering stands at power-on.
    """

    def __init__(self, *, ir_broken: bool = False, start_angle_deg: float = 0.0) -> None:
        if not firmware_built():
            raise FileNotFoundError(
                f"the firmware is not built ({HARNESS} or {ELF} is missing): run `make firmware` "
                "in the repository (or `make -C hardware/firmware firmware harness`; it needs "
                "the Debian packages arduino-mk gcc-avr avr-libc arduino-core-avr "
                "libsimavr-dev libsimavrparts1 libelf-dev)"
            )
        args = [str(HARNESS), str(ELF), "--start-angle", str(start_angle_deg)]
        if ir_broken:
            args.append("--ir-broken")
        self.proc = subprocess.Popen(
            args, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True
        )
        self.pty = ""
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            if line.startswith("PTY "):
                self.pty = line.split(" ", 1)[1].strip()
                break
        if not self.pty:
            self.close()
            raise ConnectionError("the simavr harness did not report its pty")
        self.state: HarnessState | None = None
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            if not line.startswith("STATE "):
                continue
            f = dict(kv.split("=", 1) for kv in line.split()[1:] if "=" in kv)
            with self._lock:
                self.state = HarnessState(
                    float(f["t"]),
                    float(f["drive"]),
                    float(f["steer_deg"]),
                    int(f["steer_motor"]),
                    f["left"] == "1",
                    f["right"] == "1",
                    f["centre"] == "1",
                )

    def wait_state(self, predicate, timeout_s: float = 5.0) -> HarnessState:
        """Wait until a report satisfies ``predicate``; return it (TimeoutError otherwise)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                s = self.state
            if s is not None and predicate(s):
                return s
            time.sleep(0.005)
        raise TimeoutError(f"harness state never satisfied the condition; last {self.state}")

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=3)
            except subprocess.TimeoutExpired:
                self.proc.kill()

    def __enter__(self) -> SimulatedArduino:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
