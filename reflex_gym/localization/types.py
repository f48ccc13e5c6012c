"""Value types of the localization system: observations, the result and its status."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import Enum
from typing import overload

import numpy as np

from reflex_gym.geometry import Pose2D

__all__ = ["LocalizationResult", "LocalizationStatus", "ObservationTable", "ReflectorObservation"]


@dataclass(frozen=True)
class ReflectorObservation:
    """One reflector seen in one scan, in the sensor frame.

    Attributes:
        range_m: distance from the sensor to the reflector's centre, metres.
        bearing_rad: direction of the centre, sensor frame (CCW positive).
        first_beam, last_beam: the flagged beams (inclusive) it was made from.
        range_sigma_m, bearing_sigma_rad: one-sigma uncertainty of the two.
    """

    range_m: float
    bearing_rad: float
    first_beam: int
    last_beam: int
    range_sigma_m: float
    bearing_sigma_rad: float

    @property
    def num_beams(self) -> int:
        """How many flagged beams the observation spans."""
        return self.last_beam - self.first_beam + 1

    @property
    def xy(self) -> tuple[float, float]:
        """Centre in the sensor frame, metres."""
        return (
            self.range_m * math.cos(self.bearing_rad),
            self.range_m * math.sin(self.bearing_rad),
        )


class ObservationTable(Sequence[ReflectorObservation]):
    """The observations of one scan as columns (cheap to pass around) and as a sequence.

    ``table`` is (K, 6): range_m, bearing_rad, first_beam, last_beam, range_sigma_m,
    bearing_sigma_rad. Indexing and iteration give :class:`ReflectorObservation` values.
    """

    __slots__ = ("_xy", "table")

    def __init__(self, table: np.ndarray | None = None) -> None:
        self.table = (
            np.zeros((0, 6))
            if table is None
            else np.ascontiguousarray(table, dtype=float).reshape(-1, 6)
        )
        self.table.setflags(write=False)
        self._xy: np.ndarray | None = None

    def __len__(self) -> int:
        return self.table.shape[0]

    @overload
    def __getitem__(self, index: int) -> ReflectorObservation: ...
    @overload
    def __getitem__(self, index: slice) -> tuple[ReflectorObservation, ...]: ...
    def __getitem__(self, index):
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(len(self))))
        r = self.table[index]
        return ReflectorObservation(
            float(r[0]), float(r[1]), int(r[2]), int(r[3]), float(r[4]), float(r[5])
        )

    def __repr__(self) -> str:
        return f"ObservationTable({len(self)} observations)"

    @property
    def range_m(self) -> np.ndarray:
        """(K,) centre ranges, metres."""
        return self.table[:, 0]

    @property
    def bearing_rad(self) -> np.ndarray:
        """(K,) centre bearings, sensor frame."""
        return self.table[:, 1]

    @property
    def range_sigma_m(self) -> np.ndarray:
        """(K,) one-sigma range uncertainty."""
        return self.table[:, 4]

    @property
    def bearing_sigma_rad(self) -> np.ndarray:
        """(K,) one-sigma bearing uncertainty."""
        return self.table[:, 5]

    @property
    def xy(self) -> np.ndarray:
        """(K, 2) centres in the sensor frame, metres."""
        if self._xy is None:
            r, b = self.table[:, 0], self.table[:, 1]
            self._xy = np.column_stack([r * np.cos(b), r * np.sin(b)])
        return self._xy

    @property
    def position_var_m2(self) -> np.ndarray:
        """(K,) variance of each centre's position (range and cross-range), m^2."""
        return self.table[:, 4] ** 2 + (self.table[:, 0] * self.table[:, 5]) ** 2


class LocalizationStatus(str, Enum):
    """How much a pose can be trusted.

    * ``OK``: at least three reflectors matched and the fit is consistent.
    * ``DEGRADED``: a pose is available (predicted from motion, or from fewer than three
      reflectors) but not confirmed by three.
    * ``LOST``: no pose: nothing matched and no usable prior.
    * ``AMBIGUOUS``: several poses explain the observations equally well (symmetric layout);
      none is guessed.
    """

    OK = "ok"
    DEGRADED = "degraded"
    LOST = "lost"
    AMBIGUOUS = "ambiguous"


@dataclass(frozen=True)
class LocalizationResult:
    """The outcome of localizing one scan.

    Attributes:
        status: see :class:`LocalizationStatus`.
        pose: sensor pose in the map frame (``None`` when lost or ambiguous).
        covariance: 3x3 covariance of ``(x_m, y_m, heading_rad)`` (``None`` with no pose).
        matches: ``(observation index, map reflector index)`` pairs used in the fit.
        observations: every reflector observation extracted from the scan (a sequence of
            :class:`ReflectorObservation`, also available as columns).
        residual_rms: RMS of the normalised residuals (range and bearing, in sigmas) of the
            matched observations; about 1 for a consistent fit.
        message: a short human-readable reason, e.g. why the status is not ok.
        alternatives: for ``AMBIGUOUS``, the equally good poses.
    """

    status: LocalizationStatus
    pose: Pose2D | None
    covariance: np.ndarray | None
    matches: tuple[tuple[int, int], ...] = ()
    observations: ObservationTable = field(default_factory=ObservationTable)
    residual_rms: float = math.nan
    message: str = ""
    timestamp_s: float = 0.0
    alternatives: tuple[Pose2D, ...] = field(default=())

    @property
    def ok(self) -> bool:
        """True when the status is ``OK``."""
        return self.status is LocalizationStatus.OK

    @property
    def num_matched(self) -> int:
        """How many map reflectors were matched."""
        return len(self.matches)

    def position_sigma_m(self) -> float:
        """sqrt of the largest eigenvalue of the position covariance, metres (inf with none)."""
        if self.covariance is None:
            return math.inf
        return float(math.sqrt(max(np.linalg.eigvalsh(self.covariance[:2, :2]).max(), 0.0)))
