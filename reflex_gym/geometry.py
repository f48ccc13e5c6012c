"""Planar geometry helpers shared by worlds, sensors and maps.

Conventions (SPEC.md section 2): SI units, ROS REP-103 frames (x forward, y left, heading
counter-clockwise positive), angles wrapped to (-pi, pi].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "Pose2D",
    "polygon_area_m2",
    "polygon_to_segments",
    "polyline_to_segments",
    "thesis_to_pose",
    "wrap_angle",
]


_TWO_PI = 2.0 * math.pi


def wrap_angle(angle_rad: float | np.ndarray) -> float | np.ndarray:
    """Wrap an angle (radians) to (-pi, pi]; scalars in, a float out (fast path)."""
    if isinstance(angle_rad, (float, int)) and not isinstance(angle_rad, bool):
        a = math.remainder(float(angle_rad), _TWO_PI)  # in [-pi, pi]
        return math.pi if a == -math.pi else a
    wrapped = np.pi - np.mod(np.pi - np.asarray(angle_rad, dtype=float), 2.0 * np.pi)
    if np.ndim(wrapped) == 0:
        return float(wrapped)
    return wrapped


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position in metres, heading in radians (CCW positive) in some frame."""

    x_m: float
    y_m: float
    heading_rad: float

    def compose(self, other: Pose2D) -> Pose2D:
        """Return ``self ⊕ other``: ``other`` is expressed in the frame of ``self``."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return Pose2D(
            self.x_m + c * other.x_m - s * other.y_m,
            self.y_m + s * other.x_m + c * other.y_m,
            float(wrap_angle(self.heading_rad + other.heading_rad)),
        )

    def inverse(self) -> Pose2D:
        """Return the inverse transform, so ``p.compose(p.inverse())`` is the identity."""
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        return Pose2D(
            -c * self.x_m - s * self.y_m,
            s * self.x_m - c * self.y_m,
            float(wrap_angle(-self.heading_rad)),
        )

    def transform_points(self, points_xy: np.ndarray) -> np.ndarray:
        """Map (N, 2) points from this pose's frame to the parent frame (eqs. 3.11-3.13)."""
        pts = np.asarray(points_xy, dtype=float)
        c, s = math.cos(self.heading_rad), math.sin(self.heading_rad)
        out = np.empty_like(pts)
        out[..., 0] = c * pts[..., 0] - s * pts[..., 1] + self.x_m
        out[..., 1] = s * pts[..., 0] + c * pts[..., 1] + self.y_m
        return out

    def as_array(self) -> np.ndarray:
        """``[x_m, y_m, heading_rad]`` as float64."""
        return np.array([self.x_m, self.y_m, self.heading_rad], dtype=float)


def thesis_to_pose(x_cm: float, y_cm: float, heading_deg_cw: float) -> Pose2D:
    """Convert a thesis position (X right, Y forward, cm; heading clockwise, degrees).

    SPEC.md section 2: ``x = Y_t/100``, ``y = -X_t/100``, ``theta = -radians(theta_t)``.
    """
    return Pose2D(y_cm / 100.0, -x_cm / 100.0, float(wrap_angle(-math.radians(heading_deg_cw))))


def polygon_area_m2(vertices_xy: np.ndarray) -> float:
    """Unsigned area (m^2) of a simple polygon given as (N, 2) vertices (shoelace formula)."""
    v = np.asarray(vertices_xy, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0)


def polyline_to_segments(vertices_xy: np.ndarray) -> np.ndarray:
    """(N, 2) open polyline -> (N-1, 4) segments ``[x1, y1, x2, y2]``."""
    v = np.asarray(vertices_xy, dtype=float)
    return np.hstack([v[:-1], v[1:]])


def polygon_to_segments(vertices_xy: np.ndarray) -> np.ndarray:
    """(N, 2) closed polygon -> (N, 4) segments, the last one closing the ring."""
    v = np.asarray(vertices_xy, dtype=float)
    return np.hstack([v, np.roll(v, -1, axis=0)])
