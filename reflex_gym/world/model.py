"""The ground-truth world a robot explores: walls, obstacles, reflectors, start pose.

All coordinates are metres in the *world frame* (REP-103: x forward of the start pose for
the built-in worlds, y left). The robot's map frame is the sensor pose of its first scan;
``World.start_pose`` relates the two.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from reflex_gym.geometry import Pose2D, polygon_area_m2, polygon_to_segments, polyline_to_segments
from reflex_gym.world.pixel_raycast import PixelWalls
from reflex_gym.world.raycast import HIT_SHINY, HIT_SURFACE

__all__ = ["DEFAULT_REFLECTOR_DIAMETER_M", "ReferencePose", "Reflector", "World"]

#: The thesis's reflectors: cylinders of 8 cm diameter.
DEFAULT_REFLECTOR_DIAMETER_M = 0.08


@dataclass(frozen=True)
class Reflector:
    """A cylindrical retro-reflector standing at ``(x_m, y_m)`` with ``diameter_m``."""

    x_m: float
    y_m: float
    diameter_m: float = DEFAULT_REFLECTOR_DIAMETER_M

    @property
    def radius_m(self) -> float:
        """Half the diameter, metres."""
        return self.diameter_m / 2.0


@dataclass(frozen=True)
class ReferencePose:
    """A labelled pose of interest in the world frame (e.g. a thesis target point)."""

    label: str
    pose: Pose2D


@dataclass(frozen=True, eq=False)
class World:
    """Ground truth for simulation.

    Attributes:
        name: short identifier (``thesis-corridor``).
        description: one paragraph for humans.
        walls: open polylines, each an (N, 2) float array of vertices, metres.
        obstacles: closed polygons, each an (N, 2) float array (the ring closes itself).
        shiny: open polylines of shiny surfaces that set the S300 reflector bit.
        reflectors: the landmarks.
        start_pose: the robot's (sensor's) pose at the first scan, world frame.
        environment_area_m2: the area of the enclosure the occupied map check compares with
            (thesis 3.5.2.5); ``None`` means "the free area reachable from the start",
            computed from the ground-truth raster.
        reference_poses: labelled poses (thesis target points and recorded robot positions).
        source: where the world came from (``builtin:NAME``, a file path, ``generated:...``).
        walls_one_sided: every wall is a 2-point segment with solid space on its left and
            free space on its right (the pixel edges of a map, :mod:`reflex_gym.world.rosmap`),
            so the ray caster skips the ones a beam would meet from behind; not written to
            world files (a file's walls are two-sided).
        pixel_walls: for a world made from a map, the solid pixels whose boundary the walls
            are, so the simulated scanner casts on the raster
            (:class:`~reflex_gym.world.raycast.FanCaster`); ``None`` for drawn worlds. Not
            written to world files.
    """

    name: str
    description: str
    walls: tuple[np.ndarray, ...]
    obstacles: tuple[np.ndarray, ...] = ()
    shiny: tuple[np.ndarray, ...] = ()
    reflectors: tuple[Reflector, ...] = ()
    start_pose: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    environment_area_m2: float | None = None
    reference_poses: tuple[ReferencePose, ...] = ()
    source: str = ""
    walls_one_sided: bool = False
    pixel_walls: PixelWalls | None = None

    def __post_init__(self) -> None:
        for group in ("walls", "obstacles", "shiny"):
            arrays = tuple(np.asarray(v, dtype=float).reshape(-1, 2) for v in getattr(self, group))
            if group == "obstacles":  # counter-clockwise, so edges can be back-face culled
                arrays = tuple(a[::-1].copy() if _signed_area(a) < 0 else a for a in arrays)
            for a in arrays:
                a.setflags(write=False)
            object.__setattr__(self, group, arrays)
        object.__setattr__(self, "reflectors", tuple(self.reflectors))
        object.__setattr__(self, "reference_poses", tuple(self.reference_poses))

    # -- derived geometry ----------------------------------------------------------------
    @cached_property
    def segments(self) -> np.ndarray:
        """(N, 4) float64 ``[x1, y1, x2, y2]``: walls, obstacle edges, shiny surfaces."""
        parts = [polyline_to_segments(w) for w in self.walls if len(w) >= 2]
        parts += [polygon_to_segments(o) for o in self.obstacles if len(o) >= 3]
        parts += [polyline_to_segments(s) for s in self.shiny if len(s) >= 2]
        if not parts:
            return np.zeros((0, 4))
        seg = np.ascontiguousarray(np.vstack(parts))
        seg.setflags(write=False)
        return seg

    @cached_property
    def segment_kinds(self) -> np.ndarray:
        """(N,) int8 per segment: ``HIT_SURFACE`` or ``HIT_SHINY``."""
        n_plain = sum(max(len(w) - 1, 0) for w in self.walls)
        n_plain += sum(len(o) for o in self.obstacles if len(o) >= 3)
        n_shiny = sum(max(len(s) - 1, 0) for s in self.shiny)
        kinds = np.concatenate(
            [np.full(n_plain, HIT_SURFACE, np.int8), np.full(n_shiny, HIT_SHINY, np.int8)]
        )
        kinds.setflags(write=False)
        return kinds

    @cached_property
    def segment_one_sided(self) -> np.ndarray:
        """(N,) bool per segment: True for obstacle edges (seen only from outside) and, with
        ``walls_one_sided``, for the walls."""
        n_walls = sum(max(len(w) - 1, 0) for w in self.walls)
        n_obst = sum(len(o) for o in self.obstacles if len(o) >= 3)
        n_shiny = sum(max(len(s) - 1, 0) for s in self.shiny)
        sided = np.zeros(n_walls + n_obst + n_shiny, dtype=bool)
        sided[n_walls : n_walls + n_obst] = True
        if self.walls_one_sided:
            sided[:n_walls] = True
        sided.setflags(write=False)
        return sided

    @cached_property
    def reflector_circles(self) -> np.ndarray:
        """(M, 3) float64 ``[x, y, radius]`` of the reflectors, metres."""
        if not self.reflectors:
            return np.zeros((0, 3))
        c = np.array([[r.x_m, r.y_m, r.radius_m] for r in self.reflectors], dtype=float)
        c.setflags(write=False)
        return c

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of all geometry and reflectors, metres."""
        pts = [self.segments[:, :2], self.segments[:, 2:]]
        if self.reflectors:
            c = self.reflector_circles
            pts += [c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]]
        pts.append(np.array([[self.start_pose.x_m, self.start_pose.y_m]]))
        allp = np.vstack(pts)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def obstacle_area_m2(self) -> float:
        """Total area of the obstacle polygons, m^2."""
        return float(sum(polygon_area_m2(o) for o in self.obstacles if len(o) >= 3))

    def summary(self) -> str:
        """One line: name, size, counts."""
        x0, y0, x1, y1 = self.bounds
        return (
            f"{self.name}: {x1 - x0:.1f} m x {y1 - y0:.1f} m, {len(self.segments)} segments, "
            f"{len(self.reflectors)} reflectors"
        )

    def with_reflectors(self, reflectors: tuple[Reflector, ...] | list[Reflector]) -> World:
        """A copy of this world with another set of reflectors."""
        return dataclasses.replace(self, reflectors=tuple(reflectors))


def _signed_area(vertices: np.ndarray) -> float:
    if len(vertices) < 3:
        return 0.0
    x, y = vertices[:, 0], vertices[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2.0


def heading_deg(pose: Pose2D) -> float:
    """Heading of ``pose`` in degrees (CCW positive), for display."""
    return math.degrees(pose.heading_rad)
