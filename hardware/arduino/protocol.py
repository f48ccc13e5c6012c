"""The reflex-base line protocol (hardware/firmware/README.md), as pure functions.

Host -> base, one command per line: ``V`` version, ``P`` ping, ``Q`` status, ``X`` stop,
``D <pwm>`` drive (-255..255), ``S <dir>`` steer (-1 right, 0 stop, 1 left), ``H`` home.
Base -> host: ``OK <cmd> [text]`` or ``ERR <cmd> <reason>`` at once for each command;
``DONE S L|R``, ``DONE H``, ``ERR H timeout`` when a steering move ends; ``ERR W watchdog``
when no command came for 500 ms; ``STATUS k=v ...`` for ``Q``; ``READY reflex-base V`` at
start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "FIRMWARE_NAME",
    "ProtocolError",
    "Reply",
    "StatusReport",
    "drive_command",
    "parse_line",
    "parse_status",
    "steer_command",
]

FIRMWARE_NAME = "reflex-base"
_KINDS = ("OK", "ERR", "DONE", "READY", "STATUS")


class ProtocolError(ValueError):
    """A line from the base that is not in the protocol; the message quotes it."""


@dataclass(frozen=True)
class Reply:
    """One line from the base: ``kind`` (OK, ERR, DONE, READY, STATUS), ``command`` (the
    command letter it answers, "" for READY/STATUS), ``text`` (the rest)."""

    kind: str
    command: str
    text: str = ""


@dataclass(frozen=True)
class StatusReport:
    """The ``STATUS`` line: switches, homing, motor commands (PWM -255..255, steering
    direction), last error."""

    left: bool
    right: bool
    centre: bool
    homing: bool
    homed: bool
    drive_pwm: int
    steer: int
    error: str


def drive_command(fraction: float) -> bytes:
    """``D <pwm>`` for a drive command in -1 .. 1 (rounded to the nearest PWM step)."""
    f = float(fraction)
    if not math.isfinite(f) or abs(f) > 1.0:
        raise ValueError(f"drive command must be in [-1, 1], got {fraction!r}")
    return f"D {round(f * 255)}\n".encode("ascii")


def steer_command(direction: int) -> bytes:
    """``S <dir>`` for -1, 0 or 1."""
    if direction not in (-1, 0, 1) or isinstance(direction, bool):
        raise ValueError(f"steering direction must be -1, 0 or 1, got {direction!r}")
    return f"S {int(direction)}\n".encode("ascii")


def parse_line(line: bytes | str) -> Reply:
    """One line (without or with its newline) -> :class:`Reply`; :class:`ProtocolError`
    for anything else."""
    text = line.decode("ascii", "replace") if isinstance(line, bytes) else line
    text = text.strip("\r\n")
    parts = text.split(" ", 2)
    kind = parts[0]
    if kind not in _KINDS:
        raise ProtocolError(f"not a reflex-base line: {text!r}")
    if kind in ("READY", "STATUS"):
        return Reply(kind, "", text[len(kind) :].strip())
    if len(parts) < 2 or len(parts[1]) != 1:
        raise ProtocolError(f"{kind} without a command letter: {text!r}")
    return Reply(kind, parts[1], parts[2] if len(parts) > 2 else "")


def parse_status(text: str) -> StatusReport:
    """The text of a ``STATUS`` line -> :class:`StatusReport`."""
    fields = {}
    head, sep, err = text.partition(" err=")  # the error is the rest of the line
    if sep:
        fields["err"] = err.strip()
    for item in head.split():
        if "=" not in item:
            raise ProtocolError(f"STATUS field without '=': {item!r} in {text!r}")
        k, v = item.split("=", 1)
        fields[k] = v
    try:
        return StatusReport(
            left=fields["left"] == "1",
            right=fields["right"] == "1",
            centre=fields["centre"] == "1",
            homing=fields["homing"] == "1",
            homed=fields["homed"] == "1",
            drive_pwm=int(fields["drive"]),
            steer=int(fields["steer"]),
            error=fields["err"],
        )
    except (KeyError, ValueError) as exc:
        raise ProtocolError(f"bad STATUS line {text!r}: {exc}") from exc
