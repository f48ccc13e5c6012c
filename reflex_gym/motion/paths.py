"""Paths over the known free space of an occupancy grid, for the robot's centre.

The traversable set is the cells whose clearance (:mod:`reflex_gym.mapping.clearance`) is at
least the robot's radius plus a margin: the known free space inflated by the robot. Paths are
8-connected A* (numba, :func:`reflex_gym.mapping.grid_search.grid_search`) over those cells,
cropped to the known region, then shortened by line of sight (a straight leg is kept when
every cell it crosses is traversable) into legs of at most ``max_leg_m``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from reflex_gym.mapping.clearance import clearance_map
from reflex_gym.mapping.grid_search import grid_search, segment_is_clear
from reflex_gym.mapping.occupancy import OccupancyGrid

__all__ = ["plan_path"]


@numba.njit(cache=True)
def _astar_kernel(ok: np.ndarray, sy: int, sx: int, gy: int, gx: int) -> np.ndarray:
    """8-connected A* (no corner cutting); the path's flat cell indices goal first, or empty."""
    _, parent, found = grid_search(ok, sy, sx, gy, gx)
    if not found:
        return np.empty(0, dtype=np.int64)
    w = ok.shape[1]
    goal = gy * w + gx
    n = 0
    i = goal
    while i >= 0:
        n += 1
        i = parent[i]
    out = np.empty(n, dtype=np.int64)
    i = goal
    k = 0
    while i >= 0:
        out[k] = i
        k += 1
        i = parent[i]
    return out


def _astar(
    ok: np.ndarray, start: tuple[int, int], goal: tuple[int, int]
) -> list[tuple[int, int]] | None:
    flat = _astar_kernel(np.ascontiguousarray(ok), start[0], start[1], goal[0], goal[1])
    if len(flat) == 0:
        return None
    w = ok.shape[1]
    return [(int(i) // w, int(i) % w) for i in flat[::-1]]


def plan_path(
    grid: OccupancyGrid,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    robot_radius_m: float,
    *,
    margin_m: float = 0.05,
    clearance: np.ndarray | None = None,
    allowed: np.ndarray | None = None,
    max_leg_m: float = 2.0,
) -> list[tuple[float, float]] | None:
    """Waypoints (map frame, metres) from ``start_xy`` to ``goal_xy``, or ``None``.

    The start may lie closer to obstacles than the radius (the robot is already there): its
    cell is allowed. ``clearance`` reuses a :func:`clearance_map`; ``allowed`` replaces the
    traversable mask (e.g. with the cells under the robot added). Legs are at most
    ``max_leg_m`` long (a straight drive's lateral drift grows with its length).
    """
    clr = clearance_map(grid) if clearance is None else clearance
    ok = clr >= robot_radius_m + margin_m if allowed is None else allowed
    s = grid.cell_of(*start_xy)
    t = grid.cell_of(*goal_xy)
    h, w = grid.shape
    if not (0 <= t[0] < h and 0 <= t[1] < w) or not ok[t]:
        return None
    if not (0 <= s[0] < h and 0 <= s[1] < w):
        return None
    ok = ok.copy()
    ok[s] = True
    # crop to the known region around start and goal for speed
    rows, cols = grid.known_window(margin_cells=0)
    r0, c0 = min(rows.start, s[0], t[0]), min(cols.start, s[1], t[1])
    r1, c1 = max(rows.stop - 1, s[0], t[0]), max(cols.stop - 1, s[1], t[1])
    sub = ok[r0 : r1 + 1, c0 : c1 + 1]
    path = _astar(sub, (s[0] - r0, s[1] - c0), (t[0] - r0, t[1] - c0))
    if path is None:
        return None
    cells = [(y + r0, x + c0) for y, x in path]
    # line-of-sight shortening
    out = [cells[0]]
    i = 0
    max_cells = max_leg_m / grid.resolution_m
    while i < len(cells) - 1:
        j = len(cells) - 1
        while j > i + 1 and (
            math.hypot(cells[j][0] - cells[i][0], cells[j][1] - cells[i][1]) > max_cells
            or not segment_is_clear(ok, cells[i], cells[j])
        ):
            j -= 1
        out.append(cells[j])
        i = j
    pts = [grid.cell_centre(iy, ix) for iy, ix in out]
    pts[0] = (float(start_xy[0]), float(start_xy[1]))
    pts[-1] = (float(goal_xy[0]), float(goal_xy[1]))
    return pts
