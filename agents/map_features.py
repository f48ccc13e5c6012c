"""Map analysis the agents share, computed from the observation alone.

:class:`Reachability` answers the questions every planner asks of an observed map: which
cells can the robot's centre stand on (known free, at least its radius plus a margin from
any occupied or unknown cell, the rule the env applies to targets), which of them it can
reach from where it stands, how far they are along the ground, and which valid target lies
nearest a wanted point. Everything is computed on the known part of the map only.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from reflex_gym.occupancy import FREE, OCCUPIED, UNKNOWN, known_window
from reflex_gym.planning import ground_distance_cells, passable_distance_cells, with_free_disk

from .base import MapView

__all__ = ["Reachability", "fill_specks", "frontier_mask"]


def fill_specks(cells: np.ndarray) -> np.ndarray:
    """A copy of ``cells`` with isolated unknown specks inside free space made free: a 3x3
    closing of the free cells fills the single unseen cells that diverging beams leave far
    from the scanner (the same rule as :func:`reflex_gym.planning.clearance_map`)."""
    free = (cells == FREE).astype(np.uint8)
    closed = cv2.morphologyEx(free, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0
    out = cells.copy()
    out[closed & (cells == UNKNOWN)] = FREE
    return out


def frontier_mask(cells: np.ndarray) -> np.ndarray:
    """Free cells with an unknown 4-neighbour (cells outside the array count as known)."""
    unknown = cells == UNKNOWN
    near = np.zeros_like(unknown)
    near[1:, :] |= unknown[:-1, :]
    near[:-1, :] |= unknown[1:, :]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return (cells == FREE) & near


_fill_specks = fill_specks  # the constructor's argument of the same name shadows it


class Reachability:
    """Where the robot can go in one observed map.

    Args:
        view: the observation.
        robot_radius_m: the robot's radius (half its diagonal).
        margin_m: extra clearance a target needs (the env plans with 5 cm).
        fill_specks: fill unseen specks inside free space first (:func:`fill_specks`); the
            filled, cropped map is then :attr:`cells`, for the planners' own use.
    """

    def __init__(
        self,
        view: MapView,
        robot_radius_m: float,
        margin_m: float = 0.05,
        fill_specks: bool = False,
    ) -> None:
        self.view = view
        # everything on the known part of the map and a margin: the rest is all unknown
        self.rows, self.cols = known_window(view.cells, margin_cells=3)
        crop = view.cells[self.rows, self.cols]
        self.cells = _fill_specks(crop) if fill_specks else crop
        res = view.resolution_m
        # the 5 x 5 chamfer distance (5x faster than the exact one the env uses; within
        # 2 %), with 2 % more margin so every cell it calls traversable is traversable there;
        # thresholded in cells: clearance (d - 0.5) * res >= need
        dist = passable_distance_cells(self.cells, precise=False, specks_filled=fill_specks)
        need = (robot_radius_m + margin_m) * 1.02
        if dist is None:
            self.traversable = np.zeros(self.cells.shape, np.bool_)
        else:
            self.traversable = (dist >= need / res + 0.5) & (self.cells == FREE)
        iy, ix = view.cell_of(view.x_m, view.y_m)
        self.robot_cell = (iy - self.rows.start, ix - self.cols.start)
        ok = self.traversable
        ry, rx = self.robot_cell
        h, w = ok.shape
        self._robot_inside = 0 <= ry < h and 0 <= rx < w
        if self._robot_inside:
            # the robot stands where it stands: the free cells under it are allowed
            rad = int(math.ceil(robot_radius_m / res))
            ok = with_free_disk(ok, self.cells, (ry, rx), rad)
            ok[ry, rx] = True
        self.passable = ok
        if self._robot_inside:
            _, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=8)
            self.reachable = (labels == labels[ry, rx]) & self.traversable
        else:
            self.reachable = np.zeros_like(ok)
        self._geodesic: np.ndarray | None = None
        self._nearest: tuple[np.ndarray, ...] | None = None

    # -- cells of the cropped window <-> map frame ---------------------------------------------
    def to_local(self, x_m: float, y_m: float) -> tuple[int, int]:
        """Cell of a map-frame point in the cropped window (may lie outside it)."""
        iy, ix = self.view.cell_of(x_m, y_m)
        return iy - self.rows.start, ix - self.cols.start

    def to_map(self, ly: float, lx: float) -> tuple[float, float]:
        """Map-frame centre of a cropped-window cell."""
        return self.view.centre_of(ly + self.rows.start, lx + self.cols.start)

    def inside(self, ly: int, lx: int) -> bool:
        return 0 <= ly < self.cells.shape[0] and 0 <= lx < self.cells.shape[1]

    # -- questions ---------------------------------------------------------------------------
    def is_target(self, x_m: float, y_m: float) -> bool:
        """Can the robot be sent to this point (reachable, with room for its body)?"""
        ly, lx = self.to_local(x_m, y_m)
        return self.inside(ly, lx) and bool(self.reachable[ly, lx])

    def occupied_between(self, a_xy: tuple[float, float], b_xy: tuple[float, float]) -> bool:
        """Does the straight line a -> b cross an occupied cell (or leave the known map)?"""
        (ay, ax), (by, bx) = self.to_local(*a_xy), self.to_local(*b_xy)
        n = max(abs(by - ay), abs(bx - ax)) + 1
        ys = np.rint(np.linspace(ay, by, n)).astype(int)
        xs = np.rint(np.linspace(ax, bx, n)).astype(int)
        h, w = self.cells.shape
        if ((ys < 0) | (ys >= h) | (xs < 0) | (xs >= w)).any():
            return True
        return bool((self.cells[ys, xs] == OCCUPIED).any())

    def nearest_target(self, x_m: float, y_m: float, within_m: float) -> tuple[float, float] | None:
        """The reachable target cell nearest ``(x_m, y_m)`` (Euclidean, cell centres), if
        within ``within_m`` (may be ``inf``); ``None`` otherwise."""
        res = self.view.resolution_m
        ly, lx = self.to_local(x_m, y_m)
        h, w = self.cells.shape
        if math.isfinite(within_m):
            k = int(math.ceil(within_m / res)) + 1
            y0, y1 = max(ly - k, 0), min(ly + k + 1, h)
            x0, x1 = max(lx - k, 0), min(lx + k + 1, w)
            if y0 >= y1 or x0 >= x1:
                return None
            ys, xs = np.nonzero(self.reachable[y0:y1, x0:x1])
            ys, xs = ys + y0, xs + x0
        else:
            if self._nearest is None:
                self._nearest = np.nonzero(self.reachable)
            ys, xs = self._nearest
        if len(ys) == 0:
            return None
        i = int(np.argmin((ys - ly) ** 2 + (xs - lx) ** 2))
        tx, ty = self.to_map(ys[i], xs[i])
        if math.hypot(tx - x_m, ty - y_m) > within_m:
            return None
        return (tx, ty)

    def geodesic_m(self) -> np.ndarray:
        """Ground distance (m) from the robot to every cell of the window over the cells it
        may pass; ``inf`` where it cannot go."""
        if self._geodesic is None:
            if not self._robot_inside:
                self._geodesic = np.full(self.cells.shape, np.inf)
            else:
                ry, rx = self.robot_cell
                self._geodesic = (
                    ground_distance_cells(self.passable, (ry, rx)) * self.view.resolution_m
                )
        return self._geodesic
