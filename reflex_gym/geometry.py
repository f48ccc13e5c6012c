"""Planar geometry helpers shared by worlds, sensors and maps.

Conventions (docs/architecture.md, "Frames and units"): SI units, ROS REP-103 frames (x forward, y left, heading
counter-clockwise positive), angles wrapped to (-pi, pi].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "GridFrame",
    "Pose2D",
    "gdop",
    "gdop_from_information",
    "polygon_area_m2",
    "polygon_to_segments",
    "polyline_to_segments",
    "self_crossing",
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


@dataclass(frozen=True)
class GridFrame:
    """Where a grid of square cells lies in a plane frame: the one conversion between metres
    and cells that the occupancy grid, the ground-truth raster and the agents' view share.

    Cell ``(iy, ix)`` covers ``[origin_x_m + ix * resolution_m, origin_x_m + (ix + 1) *
    resolution_m)`` in x and likewise in y: rows grow with y (row 0 is the lowest y), columns
    with x. Indices are ``(iy, ix)``, the order of ``cells[iy, ix]``.

    Attributes:
        height_cells, width_cells: the grid's size (rows, columns).
        resolution_m: the side of a cell, metres.
        origin_x_m, origin_y_m: the frame's coordinates of the lower-left corner of cell
            ``(0, 0)``, metres.
    """

    height_cells: int
    width_cells: int
    resolution_m: float
    origin_x_m: float
    origin_y_m: float

    @classmethod
    def centred(cls, height_cells: int, width_cells: int, resolution_m: float) -> GridFrame:
        """A grid with the frame's origin at its centre (the map frame's convention)."""
        return cls(
            height_cells,
            width_cells,
            resolution_m,
            -width_cells * resolution_m / 2,
            -height_cells * resolution_m / 2,
        )

    @property
    def shape(self) -> tuple[int, int]:
        """``(height_cells, width_cells)``."""
        return (self.height_cells, self.width_cells)

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell holding the point ``(x_m, y_m)`` (may lie outside)."""
        return (
            int(math.floor((y_m - self.origin_y_m) / self.resolution_m)),
            int(math.floor((x_m - self.origin_x_m) / self.resolution_m)),
        )

    def cells_of(self, points_xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(iy, ix)`` int64 arrays of the cells holding (N, 2) points, metres."""
        pts = np.asarray(points_xy, dtype=float)
        return (
            np.floor((pts[..., 1] - self.origin_y_m) / self.resolution_m).astype(np.int64),
            np.floor((pts[..., 0] - self.origin_x_m) / self.resolution_m).astype(np.int64),
        )

    def centre_of(self, iy: float | np.ndarray, ix: float | np.ndarray) -> tuple:
        """``(x_m, y_m)`` of the centre of cell ``(iy, ix)``; scalars or arrays of indices."""
        return (
            self.origin_x_m + (ix + 0.5) * self.resolution_m,
            self.origin_y_m + (iy + 0.5) * self.resolution_m,
        )

    def contains(self, iy: int, ix: int) -> bool:
        """Is cell ``(iy, ix)`` inside the grid?"""
        return 0 <= iy < self.height_cells and 0 <= ix < self.width_cells

    def window(self, rows: slice, cols: slice) -> GridFrame:
        """The frame of the cells ``[rows, cols]`` (steps of 1) of this grid: cell
        ``(iy, ix)`` of the window is cell ``(iy + rows.start, ix + cols.start)`` here."""
        r0, r1, _ = rows.indices(self.height_cells)
        c0, c1, _ = cols.indices(self.width_cells)
        return GridFrame(
            max(r1 - r0, 0),
            max(c1 - c0, 0),
            self.resolution_m,
            self.origin_x_m + c0 * self.resolution_m,
            self.origin_y_m + r0 * self.resolution_m,
        )


def thesis_to_pose(x_cm: float, y_cm: float, heading_deg_cw: float) -> Pose2D:
    """Convert a thesis position (X right, Y forward, cm; heading clockwise, degrees).

    (docs/architecture.md, "Frames and units"): ``x = Y_t/100``, ``y = -X_t/100``, ``theta = -radians(theta_t)``.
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


def self_crossing(vertices_xy: np.ndarray, closed: bool) -> tuple[int, int, float, float] | None:
    """Where a polyline (``closed``: a polygon, last vertex joined to the first) meets itself:
    ``(i, j, x_m, y_m)`` for edges ``i < j`` that are not neighbours and touch or cross (or
    neighbours that fold back along each other), at a point they share; ``None`` when it is
    simple. Edge ``k`` runs from vertex ``k`` to the next. A polyline whose last vertex is
    its first is a closed loop: its first and last edges are neighbours."""
    v = np.asarray(vertices_xy, dtype=float)
    if closed and len(v) > 3 and np.array_equal(v[0], v[-1]):
        v = v[:-1]
    if closed:
        a, b = v, np.roll(v, -1, axis=0)
    else:
        a, b = v[:-1], v[1:]
    n = len(a)
    if n < 2:
        return None
    loop = closed or (len(v) > 3 and np.array_equal(v[0], v[-1]))
    d = b - a
    scale = max(float(np.abs(v).max()), 1.0)
    eps = 1e-12 * scale * scale
    for i in range(n - 1):
        j = np.arange(i + 1, n)
        di, dj = d[i], d[j]
        # fold-back of neighbours: parallel and pointing against each other
        denom = di[0] * dj[:, 1] - di[1] * dj[:, 0]
        rel = a[j] - a[i]
        neighbour = (j == i + 1) | ((i == 0) & (j == n - 1) & loop)
        t = (rel[:, 0] * dj[:, 1] - rel[:, 1] * dj[:, 0]) / np.where(denom == 0, 1, denom)
        u = (rel[:, 0] * di[1] - rel[:, 1] * di[0]) / np.where(denom == 0, 1, denom)
        proper = (np.abs(denom) > eps) & (t >= 0) & (t <= 1) & (u >= 0) & (u <= 1) & ~neighbour
        # collinear edges that overlap (or touch end to end, when not neighbours)
        collinear = (np.abs(denom) <= eps) & (np.abs(rel[:, 0] * di[1] - rel[:, 1] * di[0]) <= eps)
        li = float(di @ di)
        if li > 0:
            s0 = (rel @ di) / li
            s1 = ((rel + dj) @ di) / li
            lo, hi = np.minimum(s0, s1), np.maximum(s0, s1)
            overlap = collinear & np.where(
                neighbour, (lo < 1 - 1e-12) & (hi > 1e-12), (hi >= 0) & (lo <= 1)
            )
        else:
            overlap = np.zeros(len(j), bool)
        hit = proper | overlap
        if hit.any():
            k = int(np.flatnonzero(hit)[0])
            if proper[k]:
                x, y = a[i] + t[k] * di
            else:
                x, y = a[i] + min(max(lo[k], 0.0), 1.0) * di
            return i, int(j[k]), float(x), float(y)
    return None


def gdop(robot_xy: np.ndarray, reflectors_xy: np.ndarray) -> float:
    """Geometric dilution of precision of a range-only 2-D fix at ``robot_xy`` (metres) from
    (K, 2) ``reflectors_xy``: ``sqrt(trace((H^T H)^-1))`` with ``H`` the unit vectors reflector
    -> robot; three reflectors 120 degrees apart give 1.15, fewer than two or collinear ones
    ``inf``."""
    d = np.asarray(robot_xy, float)[None, :] - np.asarray(reflectors_xy, float).reshape(-1, 2)
    n = np.linalg.norm(d, axis=1)
    if len(n) < 2 or np.any(n == 0):
        return math.inf
    u = d / n[:, None]
    return gdop_from_information(
        float((u[:, 0] ** 2).sum()), float((u[:, 0] * u[:, 1]).sum()), float((u[:, 1] ** 2).sum())
    )


def gdop_from_information(
    a: float | np.ndarray, b: float | np.ndarray, c: float | np.ndarray
) -> float | np.ndarray:
    """GDOP from the entries of the 2 x 2 information matrix ``[[a, b], [b, c]]`` of unit
    vectors (scalars or arrays of them); ``inf`` where it is singular."""
    det = np.asarray(a) * c - np.asarray(b) ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.sqrt((np.asarray(a) + c) / det)
    out = np.where(det > 1e-9, out, np.inf)
    return float(out) if np.ndim(out) == 0 else out
