"""The simulated SICK S300: exact ray casting against a world, with a seeded noise model.

Noise model (all per beam, independent, drawn from the sensor's own ``numpy`` Generator):

====================  =========  ==============================================================
parameter             default    effect
====================  =========  ==============================================================
range_sigma_m         0.01       Gaussian range noise added to the exact range, before the range
                                 is rounded to whole centimetres as the S300 reports it
dropout_probability   0.0        a beam returns nothing (range ``inf``, no reflector bit); off by
                                 default because a no-return beam clears free space out to the
                                 max range (thesis rule), drawing streaks through walls; set it
                                 (e.g. 0.005) to test robustness
reflector_miss_prob.  0.0        a beam on a reflector returns its range without the bit
max_range_m           29.96      echoes beyond this are "no return" (``inf``)
====================  =========  ==============================================================

Beams are ideal rays (no divergence): a reflector of diameter d at distance D is hit by about
``2*asin(d/2D) / 0.5 deg`` beams, so an 8 cm reflector is hit by at least one beam out to
9.17 m (:func:`reflector_detection_range_m`). Shiny surfaces (``World.shiny``) set the
reflector bit like a reflector does.

The sensor may be mounted off the robot centre: ``mount`` is the sensor pose in the robot
(base) frame. Time advances by the 40 ms scan period per scan.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.scan import (
    S300_ANGLE_MIN_RAD,
    S300_ANGLE_STEP_RAD,
    S300_MAX_RANGE_M,
    S300_NUM_BEAMS,
    S300_SCAN_PERIOD_S,
    Scan,
    reflector_detection_range_m,
)
from reflex_gym.world.model import World
from reflex_gym.world.raycast import HIT_REFLECTOR, HIT_SHINY, FanCaster

__all__ = ["S300NoiseModel", "SimulatedS300", "reflector_detection_range_m"]


@dataclass(frozen=True)
class S300NoiseModel:
    """Parameters of the simulated scanner's noise (see module docstring)."""

    range_sigma_m: float = 0.01
    dropout_probability: float = 0.0
    reflector_miss_probability: float = 0.0
    max_range_m: float = S300_MAX_RANGE_M

    def __post_init__(self) -> None:
        if not (self.range_sigma_m >= 0 and math.isfinite(self.range_sigma_m)):
            raise ValueError(f"range_sigma_m must be >= 0, got {self.range_sigma_m}")
        for name in ("dropout_probability", "reflector_miss_probability"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {p}")
        if not 0 < self.max_range_m <= 81.9:
            raise ValueError(f"max_range_m must be in (0, 81.9], got {self.max_range_m}")

    @classmethod
    def noiseless(cls) -> S300NoiseModel:
        """Exact ranges (still rounded to cm), no dropouts."""
        return cls(range_sigma_m=0.0, dropout_probability=0.0)


_ZEROS = np.zeros(S300_NUM_BEAMS)
_ONES = np.ones(S300_NUM_BEAMS)


@numba.njit(cache=True, nogil=True)
def _apply_noise(exact, kind, gauss, miss, drop, sigma, max_range, miss_p, drop_p, ranges, flags):
    """Range noise, rounding to cm, max range, reflector misses and dropouts, per beam."""
    for k in range(exact.shape[0]):
        if kind[k] < 0 or drop[k] < drop_p:
            ranges[k] = np.inf
            flags[k] = False
            continue
        r = max(np.rint((exact[k] + sigma * gauss[k]) * 100.0), 0.0) / 100.0
        if r > max_range:
            ranges[k] = np.inf
            flags[k] = False
            continue
        ranges[k] = r
        flags[k] = (kind[k] == HIT_REFLECTOR or kind[k] == HIT_SHINY) and miss[k] >= miss_p


class SimulatedS300:
    """A simulated S300 looking at ``world``; implements :class:`reflex_gym.backend.Lidar`.

    Args:
        world: ground truth.
        noise: the noise model (default :class:`S300NoiseModel`).
        mount: sensor pose in the robot frame (default: at the robot centre, facing forward).
        seed: seed of the noise generator; the same seed gives the same scans.
    """

    scan_period_s: float = S300_SCAN_PERIOD_S

    def __init__(
        self,
        world: World,
        noise: S300NoiseModel | None = None,
        mount: Pose2D | None = None,
        seed: int | None = None,
    ) -> None:
        self.world = world
        self.noise = noise or S300NoiseModel()
        self.mount = mount or Pose2D(0.0, 0.0, 0.0)
        self.rng = np.random.default_rng(seed)
        self.time_s = 0.0
        self.scan_number = 0
        self.robot_pose = world.start_pose
        self._caster = FanCaster(
            world.segments,
            world.segment_kinds,
            world.reflector_circles,
            world.segment_one_sided,
            pixels=world.pixel_walls,
        )

    def sensor_pose(self, robot_pose: Pose2D | None = None) -> Pose2D:
        """World-frame pose of the sensor for ``robot_pose`` (default: the current pose)."""
        return (robot_pose or self.robot_pose).compose(self.mount)

    def _cast(self, sensor: Pose2D) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ray cast the S300's fan from ``sensor`` (world frame): ranges, hit kinds, indices."""
        return self._caster.cast(
            sensor.x_m,
            sensor.y_m,
            sensor.heading_rad,
            S300_ANGLE_MIN_RAD,
            S300_ANGLE_STEP_RAD,
            S300_NUM_BEAMS,
            self.noise.max_range_m,
        )

    def exact_ranges(self, sensor_pose: Pose2D) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free ranges (m, ``inf`` beyond max range) and hit kinds for a sensor pose."""
        rng, kind, _ = self._cast(sensor_pose)
        rng = np.where(kind < 0, np.inf, rng)
        return rng, kind

    def visible_reflectors(self, robot_pose: Pose2D) -> np.ndarray:
        """Indices of the world's reflectors that at least one beam hits from ``robot_pose``
        (noise-free geometry): the ground truth of what the scan can show."""
        sensor = self.sensor_pose(robot_pose)
        _, kind, idx = self._cast(sensor)
        return np.unique(idx[kind == HIT_REFLECTOR])

    def scan_at(self, robot_pose: Pose2D, timestamp_s: float | None = None) -> Scan:
        """One noisy scan with the robot at ``robot_pose`` (world frame); advances the counter."""
        sensor = self.sensor_pose(robot_pose)
        rng, kind, _ = self._cast(sensor)
        nm = self.noise
        gauss = self.rng.standard_normal(S300_NUM_BEAMS) if nm.range_sigma_m > 0 else _ZEROS
        miss = self.rng.random(S300_NUM_BEAMS) if nm.reflector_miss_probability > 0 else _ONES
        drop = self.rng.random(S300_NUM_BEAMS) if nm.dropout_probability > 0 else _ONES
        ranges = np.empty(S300_NUM_BEAMS)
        flags = np.empty(S300_NUM_BEAMS, dtype=np.bool_)
        _apply_noise(
            rng,
            kind,
            gauss,
            miss,
            drop,
            nm.range_sigma_m,
            nm.max_range_m,
            nm.reflector_miss_probability,
            nm.dropout_probability,
            ranges,
            flags,
        )
        if timestamp_s is None:
            timestamp_s = self.time_s
        scan = Scan.trusted(ranges, flags, timestamp_s, self.scan_number)
        self.scan_number += 1
        return scan

    def read_scan(self) -> Scan:
        """The next scan at the current ``robot_pose``; simulated time advances 40 ms."""
        scan = self.scan_at(self.robot_pose, self.time_s)
        self.time_s += self.scan_period_s
        return scan
