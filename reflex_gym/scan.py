"""The ``Scan`` value type shared by the simulated and the real SICK S300.

A scan holds 541 beams, beam 0 at -135 degrees and beam 540 at +135 degrees in the sensor
frame (x forward, y left, counter-clockwise positive), 0.5 degree apart: the thesis's
"-45 .. 225 degrees" numbering shifted by 90 degrees (docs/architecture.md, "Frames and units").

Ranges are metres in whole centimetres. A beam with no return has range ``inf``. The S300
measurement word (16 bit, little-endian on the wire) packs each beam:

===========  ======  =====================================================
bits         mask    meaning
===========  ======  =====================================================
0-12         0x1FFF  distance in cm
13           0x2000  reflector detected
14           0x4000  protective field infringed
15           0x8000  warning field infringed
===========  ======  =====================================================

No return is written as the largest distance code, 0x1FFF (81.91 m, beyond the scanner's
29.96 m): ``Scan.from_words(words).to_words()`` returns the same 541 words for every
possible word, so scans round-trip losslessly through the telegram encoding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "S300_ANGLES_RAD",
    "S300_ANGLE_MIN_RAD",
    "S300_ANGLE_STEP_RAD",
    "S300_MAX_RANGE_M",
    "S300_NUM_BEAMS",
    "S300_SCAN_PERIOD_S",
    "STANDBY_WORD",
    "Scan",
    "ScanFormatError",
    "reflector_detection_range_m",
]

S300_NUM_BEAMS = 541
S300_ANGLE_STEP_RAD = float(np.deg2rad(0.5))
S300_ANGLE_MIN_RAD = float(np.deg2rad(-135.0))
S300_ANGLES_RAD = S300_ANGLE_MIN_RAD + S300_ANGLE_STEP_RAD * np.arange(S300_NUM_BEAMS)
S300_ANGLES_RAD.setflags(write=False)
#: Largest range the S300 reports (docs/architecture.md, section 5); longer or missing echoes are "no return".
S300_MAX_RANGE_M = 29.96
#: One scan every 40 ms (25 Hz).
S300_SCAN_PERIOD_S = 0.040
#: Every word of a standby scan has this value.
STANDBY_WORD = 0x4004

DISTANCE_MASK = 0x1FFF
REFLECTOR_BIT = 0x2000
PROTECTIVE_BIT = 0x4000
WARNING_BIT = 0x8000
NO_RETURN_CODE = DISTANCE_MASK


_NO_FLAGS = np.zeros(541, dtype=bool)
_NO_FLAGS.setflags(write=False)


class ScanFormatError(ValueError):
    """Raised when arrays or words do not form a valid S300 scan."""


def _bool_field(values: np.ndarray | None, name: str) -> np.ndarray:
    if values is None:
        out = np.zeros(S300_NUM_BEAMS, dtype=bool)
    else:
        out = np.asarray(values, dtype=bool).copy()
        if out.shape != (S300_NUM_BEAMS,):
            raise ScanFormatError(f"Scan.{name}: expected shape (541,), got {out.shape}")
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Scan:
    """One S300 scan in the sensor frame.

    Attributes:
        ranges_m: (541,) float64 ranges in metres (whole centimetres); ``inf`` = no return.
        reflector: (541,) bool, the reflector bit of each beam.
        timestamp_s: time the scan was taken, seconds (simulated or host clock).
        scan_number: the scanner's scan counter (+1 per scan).
        protective_field, warning_field: (541,) bool field-infringement bits.
    """

    ranges_m: np.ndarray
    reflector: np.ndarray
    timestamp_s: float = 0.0
    scan_number: int = 0
    protective_field: np.ndarray | None = field(default=None)
    warning_field: np.ndarray | None = field(default=None)

    def __post_init__(self) -> None:
        ranges = np.asarray(self.ranges_m, dtype=np.float64).copy()
        if ranges.shape != (S300_NUM_BEAMS,):
            raise ScanFormatError(f"Scan.ranges_m: expected shape (541,), got {ranges.shape}")
        if np.isnan(ranges).any():
            raise ScanFormatError(
                f"Scan.ranges_m: NaN at beam {int(np.flatnonzero(np.isnan(ranges))[0])}"
            )
        if (ranges < 0).any():
            raise ScanFormatError(
                f"Scan.ranges_m: negative range at beam {int(np.flatnonzero(ranges < 0)[0])}"
            )
        finite = np.isfinite(ranges)
        too_far = finite & (ranges * 100.0 >= NO_RETURN_CODE - 0.5)
        if too_far.any():
            raise ScanFormatError(
                f"Scan.ranges_m: range {ranges[too_far][0]} m at beam "
                f"{int(np.flatnonzero(too_far)[0])} does not fit 13 bits of centimetres"
            )
        ranges.setflags(write=False)
        object.__setattr__(self, "ranges_m", ranges)
        object.__setattr__(self, "reflector", _bool_field(self.reflector, "reflector"))
        object.__setattr__(
            self, "protective_field", _bool_field(self.protective_field, "protective_field")
        )
        object.__setattr__(self, "warning_field", _bool_field(self.warning_field, "warning_field"))
        object.__setattr__(self, "timestamp_s", float(self.timestamp_s))
        object.__setattr__(self, "scan_number", int(self.scan_number))

    @classmethod
    def trusted(
        cls, ranges_m: np.ndarray, reflector: np.ndarray, timestamp_s: float, scan_number: int
    ) -> Scan:
        """A scan from arrays a producer guarantees valid (float64 and bool, shape (541,),
        whole centimetres or inf): skips the checks. For the simulator's hot path."""
        obj = object.__new__(cls)
        ranges_m.setflags(write=False)
        reflector.setflags(write=False)
        object.__setattr__(obj, "ranges_m", ranges_m)
        object.__setattr__(obj, "reflector", reflector)
        object.__setattr__(obj, "timestamp_s", float(timestamp_s))
        object.__setattr__(obj, "scan_number", int(scan_number))
        object.__setattr__(obj, "protective_field", _NO_FLAGS)
        object.__setattr__(obj, "warning_field", _NO_FLAGS)
        return obj

    @property
    def angles_rad(self) -> np.ndarray:
        """(541,) beam angles in the sensor frame, radians (-135 .. +135 degrees)."""
        return S300_ANGLES_RAD

    def valid(self, max_range_m: float = S300_MAX_RANGE_M) -> np.ndarray:
        """(541,) bool: beams with a return at or inside ``max_range_m``."""
        return np.isfinite(self.ranges_m) & (self.ranges_m <= max_range_m)

    def points_xy(self, max_range_m: float = S300_MAX_RANGE_M) -> np.ndarray:
        """(K, 2) hit points of the valid beams in the sensor frame, metres."""
        ok = self.valid(max_range_m)
        r, a = self.ranges_m[ok], S300_ANGLES_RAD[ok]
        return np.column_stack([r * np.cos(a), r * np.sin(a)])

    @property
    def is_standby(self) -> bool:
        """True when every word equals the standby pattern 0x4004."""
        return bool(np.all(self.to_words() == STANDBY_WORD))

    # -- measurement words -------------------------------------------------------------
    def to_words(self) -> np.ndarray:
        """Encode as the 541 S300 measurement words (uint16, host values)."""
        ranges = self.ranges_m
        cm = np.full(S300_NUM_BEAMS, NO_RETURN_CODE, dtype=np.uint32)
        finite = np.isfinite(ranges)
        cm[finite] = np.rint(ranges[finite] * 100.0).astype(np.uint32)
        words = cm & DISTANCE_MASK
        words |= self.reflector.astype(np.uint32) * REFLECTOR_BIT
        words |= self.protective_field.astype(np.uint32) * PROTECTIVE_BIT
        words |= self.warning_field.astype(np.uint32) * WARNING_BIT
        return words.astype(np.uint16)

    def to_bytes(self) -> bytes:
        """The 1082 bytes of measurement words as sent on the wire (little-endian)."""
        return self.to_words().astype("<u2").tobytes()

    @classmethod
    def from_words(cls, words: np.ndarray, timestamp_s: float = 0.0, scan_number: int = 0) -> Scan:
        """Decode 541 measurement words (uint16 host values)."""
        w = np.asarray(words)
        if w.shape != (S300_NUM_BEAMS,):
            raise ScanFormatError(f"expected 541 measurement words, got shape {w.shape}")
        if w.dtype.kind not in "ui" or (w < 0).any() or (w > 0xFFFF).any():
            raise ScanFormatError("measurement words must be integers in 0..0xFFFF")
        w = w.astype(np.uint32)
        cm = w & DISTANCE_MASK
        ranges = np.where(cm == NO_RETURN_CODE, np.inf, cm / 100.0)
        return cls(
            ranges_m=ranges,
            reflector=(w & REFLECTOR_BIT) != 0,
            timestamp_s=timestamp_s,
            scan_number=scan_number,
            protective_field=(w & PROTECTIVE_BIT) != 0,
            warning_field=(w & WARNING_BIT) != 0,
        )

    @classmethod
    def from_bytes(cls, data: bytes, timestamp_s: float = 0.0, scan_number: int = 0) -> Scan:
        """Decode the 1082 bytes of little-endian measurement words."""
        if len(data) != 2 * S300_NUM_BEAMS:
            raise ScanFormatError(
                f"expected {2 * S300_NUM_BEAMS} bytes of measurement words, got {len(data)}"
            )
        words = np.frombuffer(data, dtype="<u2").astype(np.uint16)
        return cls.from_words(words, timestamp_s=timestamp_s, scan_number=scan_number)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scan):
            return NotImplemented
        return (
            np.array_equal(self.to_words(), other.to_words())
            and self.timestamp_s == other.timestamp_s
            and self.scan_number == other.scan_number
        )

    __hash__ = None  # type: ignore[assignment]


def reflector_detection_range_m(
    diameter_m: float, beam_step_rad: float = S300_ANGLE_STEP_RAD
) -> float:
    """Largest distance (m) at which a cylinder of ``diameter_m`` always catches >= 1 beam.

    The cylinder subtends ``2*asin(r/D)``; it holds at least one beam while that is at least
    the beam step, i.e. ``D <= r / sin(step/2)``.
    """
    return (diameter_m / 2.0) / math.sin(beam_step_rad / 2.0)
