"""Backend protocols: what the robot system needs from a scanner and from a base.

The simulator implements them (``SimulatedS300``; the simulated base comes with the env), and
the hardware backend implements the same protocols over serial ports.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from .scan import Scan

__all__ = ["Lidar"]


@runtime_checkable
class Lidar(Protocol):
    """A source of S300 scans in the sensor frame."""

    #: Seconds between two scans (0.04 s for the S300).
    scan_period_s: float

    def read_scan(self) -> Scan:
        """Return the newest complete scan (blocking until one is available)."""
        ...
