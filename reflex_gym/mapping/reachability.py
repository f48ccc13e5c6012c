"""Where the robot can go in one map: the questions every planner asks of it.

:class:`Reachability` answers, from the map alone (the agents' observation), with the robot's
rectangle (:class:`~reflex_gym.robot.SpaceNeeds`), not its circumscribed circle:

* which cells the robot's centre can pass driving straight (:attr:`passable`: the strip the
  body sweeps, half its width plus the margin, fits), so a door the body fits through is
  open;
* where it can stop and turn (:attr:`turnable`: the circumscribed circle plus the margin
  fits): where the planners send it, so every stop leaves room for the next K-turn;
* which of those it can reach from where it stands (:attr:`reachable`: turnable cells
  4-connected to the robot over passable cells, the way the ground-distance search moves),
  how far they are along the ground, and which lies nearest a wanted point.

Everything is computed on the known part of the map only. The robot system applies the same
model (:mod:`reflex_gym.motion.paths`, :mod:`reflex_gym.motion.mover`).
"""

from __future__ import annotations

import copy
import math

import cv2
import numba
import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.clearance import clearance_from_cells, fill_specks, with_free_disk
from reflex_gym.mapping.grid_search import GroundDistanceSearch
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, known_window
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = ["Reachability"]


_fill_specks = fill_specks  # the constructor's argument of the same name shadows it


class Reachability:
    """Where the robot can go in one map (module docstring).

    Args:
        cells: (H, W) uint8 map in the three values (0 / 128 / 255), row 0 the lowest y.
        frame: where those cells lie in the map frame.
        robot_xy: the robot centre in the map frame, metres.
        params: the robot (its width, length and circumscribed radius count).
        margin_m: the clearance kept beyond the body (the robot system keeps 5 cm).
        fill_specks: fill unseen specks inside free space first
            (:func:`~reflex_gym.mapping.clearance.fill_specks`); the filled, cropped map is
            then :attr:`cells`, for the planners' own use.
        clearance_m: the clearance map of all of ``cells`` (H, W), as the robot system
            keeps it up to date (:class:`~reflex_gym.mapping.clearance.ClearanceCache`,
            capped at :data:`~reflex_gym.mapping.clearance.CLEARANCE_CAP_M`): its window is
            copied instead of computed again. Every question asked of a map compares
            clearances below the cap, so the answers are the same (the env passes it; an
            agent, which sees only the observation, keeps its own:
            :class:`~reflex_gym.mapping.clearance.ObservedMap`).
        window: the known window of ``cells`` with a 3-cell margin
            (:func:`~reflex_gym.mapping.occupancy.known_window`), when the caller has it.
        filled_cells: with ``fill_specks``, :func:`~reflex_gym.mapping.clearance.fill_specks`
            of all of ``cells`` (H, W), when the caller has it (its window is copied).

    Attributes:
        rows, cols: the known window of ``cells`` everything is computed on; "local" cells
            are indices into it.
        needs: the clearances the robot needs (:class:`~reflex_gym.robot.SpaceNeeds`).
        passable: (h, w) bool: cells the centre can cross driving straight, and the free
            cells under the robot (it stands there already).
        turnable: (h, w) bool: cells where the robot can stand and turn.
        connected: (h, w) bool: the passable cells connected to the robot (4-connected):
            where its centre can go, turning or not.
        reachable: (h, w) bool: the turnable cells the robot can drive to from where it
            stands (``connected & turnable``): where the planners may send it.
    """

    def __init__(
        self,
        cells: np.ndarray,
        frame: GridFrame,
        robot_xy: tuple[float, float],
        params: RobotParameters,
        margin_m: float = 0.05,
        fill_specks: bool = False,
        clearance_m: np.ndarray | None = None,
        window: tuple[slice, slice] | None = None,
        filled_cells: np.ndarray | None = None,
    ) -> None:
        self.frame = frame
        self.robot_xy = (float(robot_xy[0]), float(robot_xy[1]))
        self.params = params
        self.needs = SpaceNeeds.of(params, margin_m)
        # everything on the known part of the map and a margin: the rest is all unknown
        self.rows, self.cols = known_window(cells, margin_cells=3) if window is None else window
        if fill_specks and filled_cells is not None:
            if filled_cells.shape != cells.shape:
                raise ValueError(
                    f"filled_cells must have the map's shape {cells.shape}, got "
                    f"{filled_cells.shape}"
                )
            # a copy: the caller's array follows the next map
            self.cells = np.array(filled_cells[self.rows, self.cols])
        else:
            crop = cells[self.rows, self.cols]
            self.cells = _fill_specks(crop) if fill_specks else crop
        #: the window's unseen specks are filled (:attr:`cells`)
        self.specks_filled = fill_specks
        res = frame.resolution_m
        # the exact clearance the robot system plans with (and the drive check reuses:
        # DriveCheck.from_reachability), so both admit the same cells
        #: (h, w) float32: clearance of each cell of the window, metres
        #: (:func:`~reflex_gym.mapping.clearance.clearance_from_cells`)
        if clearance_m is None:
            self.clearance_m = clearance_from_cells(
                self.cells, res, (slice(None), slice(None)), specks_filled=fill_specks
            )
        else:
            if clearance_m.shape != cells.shape:
                raise ValueError(
                    f"clearance_m must have the map's shape {cells.shape}, got {clearance_m.shape}"
                )
            # a copy: a view would keep the robot system's array held, and its next update
            # would then copy all of it (ClearanceCache writes in place only when unheld)
            self.clearance_m = np.array(clearance_m[self.rows, self.cols], dtype=np.float32)
        free = self.cells == FREE
        strip = (self.clearance_m >= self.needs.drive_m) & free
        self.turnable = (self.clearance_m >= self.needs.turn_m) & free
        #: kept for the agents that read it: where the planners may send the robot
        self.traversable = self.turnable
        self._strip = strip
        self._place()

    def _place(self) -> None:
        """What depends on where the robot stands (:attr:`robot_xy`): its cell, the
        passable, connected and reachable cells, the ground-distance search."""
        res = self.frame.resolution_m
        iy, ix = self.frame.cell_of(*self.robot_xy)
        self.robot_cell = (iy - self.rows.start, ix - self.cols.start)
        ok = self._strip
        ry, rx = self.robot_cell
        h, w = ok.shape
        self._robot_inside = 0 <= ry < h and 0 <= rx < w
        if self._robot_inside:
            # the robot stands where it stands: the free cells under it are allowed
            rad = int(math.ceil(self.params.radius_m / res))
            ok = with_free_disk(ok, self.cells, (ry, rx), rad)
            ok[ry, rx] = True
        self.passable = ok
        if self._robot_inside:
            # 4-connected: the ground-distance search moves diagonally only where both cells
            # beside the step are passable, which connects exactly the 4-connected components
            _, labels = cv2.connectedComponents(ok.astype(np.uint8), connectivity=4)
            self.connected = labels == labels[ry, rx]
        else:
            self.connected = np.zeros_like(ok)
        self.reachable = self.connected & self.turnable
        self._geodesic: np.ndarray | None = None
        self._search: GroundDistanceSearch | None = None
        self._nearest: tuple[np.ndarray, ...] | None = None

    def at(self, robot_xy: tuple[float, float]) -> Reachability:
        """This map's reachability with the robot at ``robot_xy`` (map frame, metres): the
        same as a new one on the same map, with the window, the filled cells and the
        clearance shared (they do not depend on where the robot stands), so only what does
        is computed again."""
        other = copy.copy(self)
        other.robot_xy = (float(robot_xy[0]), float(robot_xy[1]))
        other._place()
        return other

    # -- cells of the cropped window <-> map frame ---------------------------------------------
    def to_local(self, x_m: float, y_m: float) -> tuple[int, int]:
        """Cell of a map-frame point in the cropped window (may lie outside it)."""
        iy, ix = self.frame.cell_of(x_m, y_m)
        return iy - self.rows.start, ix - self.cols.start

    def to_map(self, ly: float, lx: float) -> tuple[float, float]:
        """Map-frame centre of a cropped-window cell."""
        return self.frame.centre_of(ly + self.rows.start, lx + self.cols.start)

    def inside(self, ly: int, lx: int) -> bool:
        """Is local cell ``(ly, lx)`` inside the window?"""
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
        res = self.frame.resolution_m
        ly, lx = self.to_local(x_m, y_m)
        h, w = self.cells.shape
        if math.isfinite(within_m):
            k = int(math.ceil(within_m / res)) + 1
            y0, y1 = max(ly - k, 0), min(ly + k + 1, h)
            x0, x1 = max(lx - k, 0), min(lx + k + 1, w)
            if y0 >= y1 or x0 >= x1:
                return None
            ny, nx = _nearest_in_box(self.reachable, y0, y1, x0, x1, ly, lx)
            if ny < 0:
                return None
        else:
            if self._nearest is None:
                self._nearest = np.nonzero(self.reachable)
            ys, xs = self._nearest
            if len(ys) == 0:
                return None
            i = int(np.argmin((ys - ly) ** 2 + (xs - lx) ** 2))
            ny, nx = ys[i], xs[i]
        tx, ty = self.to_map(ny, nx)
        if math.hypot(tx - x_m, ty - y_m) > within_m:
            return None
        return (tx, ty)

    def geodesic_m(self) -> np.ndarray:
        """Ground distance (m) from the robot to every cell of the window over the cells it
        may pass; ``inf`` where it cannot go."""
        if self._geodesic is None:
            search = self.ground_search()
            search.expand()
            self._geodesic = search.cost_cells * self.frame.resolution_m
        return self._geodesic

    def ground_search(self) -> GroundDistanceSearch:
        """The search behind :meth:`geodesic_m` (in cells), grown on demand: for a caller
        that needs only the nearest targets. One per map; outside the window the robot
        reaches nothing."""
        if self._search is None:
            start = self.robot_cell if self._robot_inside else None
            self._search = GroundDistanceSearch(self.passable, start)
        return self._search


@numba.njit(cache=True, nogil=True)
def _nearest_in_box(
    mask: np.ndarray, y0: int, y1: int, x0: int, x1: int, ly: int, lx: int
) -> tuple[int, int]:
    """The True cell of ``mask[y0:y1, x0:x1]`` nearest ``(ly, lx)`` (squared cell distance;
    the first in row-major order among equals, as ``argmin`` over ``np.nonzero`` gives), or
    ``(-1, -1)``: one pass, no index arrays."""
    best = -1
    by = -1
    bx = -1
    for y in range(y0, y1):
        dy = (y - ly) * (y - ly)
        if best >= 0 and dy > best:
            if y > ly:
                break  # every later row is farther still
            continue
        for x in range(x0, x1):
            if mask[y, x]:
                d = dy + (x - lx) * (x - lx)
                if best < 0 or d < best:
                    best = d
                    by = y
                    bx = x
    return by, bx
