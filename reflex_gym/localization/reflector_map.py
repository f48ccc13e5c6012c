"""The reflector map: landmark positions in the map frame and their pairwise distances.

The thesis stores, from the first scan, every reflector's position with the sensor at the
origin, and every distance between two reflectors (thesis 3.4). This map also grows: a
reflector first seen later is added once it has been seen consistently, and every position
is refined as a weighted mean of its sightings (the localizer fuses them into
``positions_m`` and ``weights``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from reflex_gym.world.model import World

__all__ = ["ReflectorMap", "ReflectorMapError"]


class ReflectorMapError(ValueError):
    """A reflector map is unusable (e.g. two reflectors at the same spot)."""


@dataclass
class ReflectorMap:
    """Reflector positions (map frame, metres) with an information weight per reflector.

    Attributes:
        positions_m: (M, 2) float64 positions.
        weights: (M,) float64 information (1 / variance, 1/m^2) of each position.
        sightings: (M,) int, how often each was seen.
        min_separation_m: two reflectors closer than this are refused.
    """

    positions_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    weights: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sightings: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    min_separation_m: float = 0.15

    def __post_init__(self) -> None:
        self.positions_m = np.asarray(self.positions_m, dtype=float).reshape(-1, 2).copy()
        m = len(self.positions_m)
        self.weights = (
            np.full(m, 1e4) if len(self.weights) != m else np.asarray(self.weights, float).copy()
        )
        self.sightings = (
            np.ones(m, dtype=np.int64)
            if len(self.sightings) != m
            else np.asarray(self.sightings, dtype=np.int64).copy()
        )
        if not np.isfinite(self.positions_m).all():
            raise ReflectorMapError("reflector positions must be finite")
        d = self.pairwise_distances()
        np.fill_diagonal(d, np.inf)
        if m >= 2 and d.min() < self.min_separation_m:
            i, j = np.unravel_index(int(np.argmin(d)), d.shape)
            raise ReflectorMapError(
                f"reflectors {i} and {j} are {d[i, j] * 100:.1f} cm apart (less than "
                f"{self.min_separation_m * 100:.0f} cm): the scanner cannot tell them apart"
            )

    @classmethod
    def from_world(cls, world: World, frame_pose=None) -> ReflectorMap:
        """The surveyed map of ``world``'s reflectors, in the frame ``frame_pose`` (default: world)."""
        pts = world.reflector_circles[:, :2]
        if frame_pose is not None:
            pts = frame_pose.inverse().transform_points(pts)
        return cls(pts)

    def __len__(self) -> int:
        return len(self.positions_m)

    def pairwise_distances(self) -> np.ndarray:
        """(M, M) distances between reflectors, metres."""
        p = self.positions_m
        return np.linalg.norm(p[:, None, :] - p[None, :, :], axis=2)

    def add(self, xy: np.ndarray, weight: float) -> int:
        """Append a reflector at ``xy`` with information ``weight``; returns its index."""
        xy = np.asarray(xy, dtype=float).reshape(2)
        if (
            len(self)
            and np.min(np.linalg.norm(self.positions_m - xy, axis=1)) < self.min_separation_m
        ):
            raise ReflectorMapError(
                f"a reflector already stands within {self.min_separation_m} m of {xy}"
            )
        self.positions_m = np.vstack([self.positions_m, xy])
        self.weights = np.append(self.weights, weight)
        self.sightings = np.append(self.sightings, 1)
        return len(self) - 1

    def save(self, path: str | Path) -> Path:
        """Write the map as JSON (format ``reflex_reflector_map: 1``), map-frame metres."""
        path = Path(path)
        doc = {
            "reflex_reflector_map": 1,
            "min_separation_m": self.min_separation_m,
            "reflectors": [
                {
                    "x_m": float(x),
                    "y_m": float(y),
                    "sigma_m": float(1.0 / math.sqrt(w)),
                    "sightings": int(n),
                }
                for (x, y), w, n in zip(self.positions_m, self.weights, self.sightings, strict=True)
            ],
        }
        path.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
        return path

    @classmethod
    def load(cls, path: str | Path) -> ReflectorMap:
        """Read a map written by :meth:`save`; errors name the file and the field."""
        path = Path(path)
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError) as exc:
            raise ReflectorMapError(f"{path}: cannot read: {exc}") from exc
        except json.JSONDecodeError as exc:
            raise ReflectorMapError(f"{path}:{exc.lineno}: invalid JSON: {exc.msg}") from exc
        if not isinstance(doc, dict) or doc.get("reflex_reflector_map") != 1:
            raise ReflectorMapError(f"{path}: reflex_reflector_map: expected format version 1")
        items = doc.get("reflectors")
        if not isinstance(items, list):
            raise ReflectorMapError(f"{path}: reflectors: expected a list")
        pos, w, n = [], [], []
        for i, r in enumerate(items):
            try:
                x, y, sig = float(r["x_m"]), float(r["y_m"]), float(r.get("sigma_m", 0.01))
                cnt = int(r.get("sightings", 1))
            except (KeyError, TypeError, ValueError) as exc:
                raise ReflectorMapError(
                    f"{path}: reflectors[{i}]: needs numeric x_m and y_m ({exc})"
                ) from exc
            if not (math.isfinite(x) and math.isfinite(y) and sig > 0 and math.isfinite(sig)):
                raise ReflectorMapError(
                    f"{path}: reflectors[{i}]: x_m, y_m must be finite and sigma_m > 0"
                )
            pos.append((x, y))
            w.append(1.0 / sig**2)
            n.append(cnt)
        try:
            return cls(
                np.array(pos).reshape(-1, 2),
                np.array(w),
                np.array(n, dtype=np.int64),
                float(doc.get("min_separation_m", 0.15)),
            )
        except ReflectorMapError as exc:
            raise ReflectorMapError(f"{path}: {exc}") from exc

    def position_sigma_m(self, index: int) -> float:
        """One-sigma position uncertainty of reflector ``index``, metres."""
        return 1.0 / math.sqrt(self.weights[index])
