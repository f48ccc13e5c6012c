"""How a map shows the doors of a generated floor: open as wide as they are, or narrowed.

A door the robot fits through can be closed on its map by a few cells: grazing beams on the
jambs mark cells inside the opening occupied, and the occupied marks stick. For every door of
a :class:`~reflex_gym.world.building.BuildingRaster`, :func:`doorway_reports` reads the map
along the door's middle line (across the wall, through the opening) and says how wide the
free run through it is, how many cells of the opening are marked occupied (all of them
wrongly: the opening is free), how precise the occupied marks round the door are (the
opening and its jambs, 0.15 m either side), and whether the robot drove through.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.world.building import BuildingRaster, Doorway

__all__ = ["JAMB_M", "DoorwayReport", "doorway_reports"]

#: the jambs: how far either side of the opening the occupied marks count for its precision
JAMB_M = 0.15
#: the middle line is read every this many metres
_STEP_M = 0.01


@dataclass(frozen=True)
class DoorwayReport:
    """One door on one map.

    Attributes:
        door: the door (world frame).
        seen: some cell of the opening is known on the map.
        free_width_m: the longest run of free cells along the door's middle line through
            its centre (read every centimetre), metres; 0 when the centre's cell is not
            free; at most the width.
        true_width_m: the same run on the floor's raster (the door as drawn, a cell
            narrower than :attr:`Doorway.width_m` where a wall's end overlaps it).
        occupied_in_opening: cells of the opening (their centres inside it) marked occupied
            where the floor is free: wrong marks.
        occupied_near: cells of the opening and its jambs marked occupied, and of those
            ``occupied_near_true``: the ones the floor has a wall at.
        driven_through: the robot's path crossed the opening.
    """

    door: Doorway
    seen: bool
    free_width_m: float
    true_width_m: float
    occupied_in_opening: int
    occupied_near: int
    occupied_near_true: int
    driven_through: bool

    @property
    def narrowed_m(self) -> float:
        """How much narrower the map shows the door than the floor has it, metres."""
        return max(self.true_width_m - self.free_width_m, 0.0)


def _cells_in(grid: OccupancyGrid, to_map: Pose2D, box: tuple[float, float, float, float]):
    """``(iy, ix)`` arrays of the map cells whose centres, in the world frame, lie in ``box``
    (world x0, y0, x1, y1)."""
    x0, y0, x1, y1 = box
    corners = to_map.transform_points(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]]))
    (r0, c0), (r1, c1) = grid.cell_of(*corners.min(axis=0)), grid.cell_of(*corners.max(axis=0))
    h, w = grid.shape
    rows = np.arange(max(r0 - 1, 0), min(r1 + 2, h))
    cols = np.arange(max(c0 - 1, 0), min(c1 + 2, w))
    iy, ix = (a.ravel() for a in np.meshgrid(rows, cols, indexing="ij"))
    world = to_map.inverse().transform_points(np.column_stack(grid.frame.centre_of(iy, ix)))
    inside = (world[:, 0] >= x0) & (world[:, 0] <= x1) & (world[:, 1] >= y0) & (world[:, 1] <= y1)
    return iy[inside], ix[inside], world[inside]


def _truth_solid(building: BuildingRaster, world_xy: np.ndarray) -> np.ndarray:
    """(N,) bool: the floor has a wall (or solid unknown) at these world points."""
    ty, tx = building.frame.cells_of(world_xy)
    h, w = building.cells.shape
    inside = (ty >= 0) & (ty < h) & (tx >= 0) & (tx < w)
    out = np.ones(len(world_xy), bool)
    out[inside] = building.cells[ty[inside], tx[inside]] != 0
    return out


def _run_through_centre(free: np.ndarray) -> int:
    """The length of the run of True round the middle of ``free`` (0 if the middle is False)."""
    c = len(free) // 2
    if not free[c]:
        return 0
    lo, hi = c, c
    while lo > 0 and free[lo - 1]:
        lo -= 1
    while hi < len(free) - 1 and free[hi + 1]:
        hi += 1
    return hi - lo + 1


def doorway_reports(
    grid: OccupancyGrid,
    map_in_world: Pose2D,
    building: BuildingRaster,
    trajectory_map: list[tuple[float, float]] | None = None,
) -> list[DoorwayReport]:
    """A :class:`DoorwayReport` per door of ``building`` on ``grid`` (its map frame at
    ``map_in_world``, the world frame's pose of it); ``trajectory_map``: the robot centre's
    path in the map frame, for :attr:`DoorwayReport.driven_through`."""
    to_map = map_in_world.inverse()
    path = (
        map_in_world.transform_points(np.asarray(trajectory_map, float))
        if trajectory_map
        else np.zeros((0, 2))
    )
    truth = building.cells
    th, tw = truth.shape
    out = []
    for d in building.doors:
        width = d.width_m
        n = max(int(round(width / _STEP_M)), 1)
        step = width / n
        s = (np.arange(n) + 0.5) * step  # inside the opening, off the cells' edges
        if d.along == "x":
            mid = (d.y0 + d.y1) / 2
            pts = np.column_stack([d.x0 + s, np.full(n, mid)])
            near = (d.x0 - JAMB_M, d.y0, d.x1 + JAMB_M, d.y1)
        else:
            mid = (d.x0 + d.x1) / 2
            pts = np.column_stack([np.full(n, mid), d.y0 + s])
            near = (d.x0, d.y0 - JAMB_M, d.x1, d.y1 + JAMB_M)
        iy, ix = grid.frame.cells_of(to_map.transform_points(pts))
        ok = (iy >= 0) & (iy < grid.shape[0]) & (ix >= 0) & (ix < grid.shape[1])
        values = np.full(n, UNKNOWN, np.uint8)
        values[ok] = grid.cells[iy[ok], ix[ok]]
        ty, tx = building.frame.cells_of(pts)
        true_free = np.zeros(n, bool)
        inside = (ty >= 0) & (ty < th) & (tx >= 0) & (tx < tw)
        true_free[inside] = truth[ty[inside], tx[inside]] == 0
        oy, ox, oworld = _cells_in(grid, to_map, (d.x0, d.y0, d.x1, d.y1))
        ny, nx, nworld = _cells_in(grid, to_map, near)
        occupied = grid.cells[ny, nx] == OCCUPIED
        wrong_in_opening = (grid.cells[oy, ox] == OCCUPIED) & ~_truth_solid(building, oworld)
        crossed = bool(
            len(path)
            and np.any(
                (path[:, 0] >= d.x0)
                & (path[:, 0] <= d.x1)
                & (path[:, 1] >= d.y0)
                & (path[:, 1] <= d.y1)
            )
        )
        out.append(
            DoorwayReport(
                door=d,
                seen=bool(np.any(grid.cells[oy, ox] != UNKNOWN)),
                free_width_m=_run_through_centre(values == FREE) * step,
                true_width_m=_run_through_centre(true_free) * step,
                occupied_in_opening=int(np.count_nonzero(wrong_in_opening)),
                occupied_near=int(np.count_nonzero(occupied)),
                occupied_near_true=int(np.count_nonzero(_truth_solid(building, nworld[occupied]))),
                driven_through=crossed,
            )
        )
    return out
