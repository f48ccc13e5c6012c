"""Backend protocols: what the robot system needs from a scanner and from a base.

The simulator implements them (``SimulatedS300``; the simulated base comes with the env), and
the hardware backend implements the same protocols over serial ports.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from reflex_gym.scan import Scan

__all__ = ["Base", "BaseStatus", "Lidar"]


@runtime_checkable
class Lidar(Protocol):
    """A source of S300 scans in the sensor frame."""

    #: Seconds between two scans (0.04 s for the S300).
    scan_period_s: float

    def read_scan(self) -> Scan:
        """Return the newest complete scan (blocking until one is available)."""
        ...


@dataclass(frozen=True)
class BaseStatus:
    """What the base reports (the Arduino's status reply; the simulator reports the same).

    Attributes:
        left_limit, right_limit: the steering limit switches (full lock turning left / right).
        centred: the infrared centre mark sees the steering.
        homing: a homing run is in progress.
        drive: the drive command, -1 (full reverse) .. 1 (full forward).
        steering: the steering motor: +1 moving towards the left lock, -1 towards the right
            lock, 0 stopped.
        last_error: the last error ("" when none), e.g. "homing timeout".
    """

    left_limit: bool
    right_limit: bool
    centred: bool
    homing: bool
    drive: float
    steering: int
    last_error: str = ""


@runtime_checkable
class Base(Protocol):
    """The robot base's low-level command set (the Arduino firmware takes the same)."""

    def home_steering(self) -> None:
        """Start moving the steering to the centre mark; ``status().homing`` until done."""
        ...

    def set_drive(self, command: float) -> None:
        """Drive motor command in -1 .. 1 (fraction of full PWM; negative = reverse)."""
        ...

    def set_steer(self, direction: int) -> None:
        """Steering motor: +1 towards the left lock (the robot turns left, REP-103 positive),
        -1 towards the right lock, 0 stop. The limit switches stop it at full lock."""
        ...

    def stop(self) -> None:
        """Stop both motors now."""
        ...

    def status(self) -> BaseStatus:
        """The switches, homing state, motor commands and last error."""
        ...
