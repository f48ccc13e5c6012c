"""Paths over the known free space of an occupancy grid, for the robot's centre.

The traversable set is the cells whose distance to the nearest occupied or unknown cell
(isolated unseen specks inside free space excepted, see :func:`clearance_map`) is at least
the robot's radius plus a margin: the known free space inflated by the robot. Paths are 8-connected A* (numba) over those cells, cropped to the known region, then shortened by line-of-sight
(a straight leg is kept when every cell it crosses is traversable).
"""

from __future__ import annotations

import math

import cv2
import numba
import numpy as np

from .occupancy import FREE, OCCUPIED, OccupancyGrid, known_window

__all__ = [
    "clearance_from_cells",
    "clearance_map",
    "ground_distance_cells",
    "known_window",
    "passable_distance_cells",
    "plan_path",
    "segment_is_clear",
    "with_free_disk",
]


def clearance_map(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) float32: distance (m) from each cell centre to the nearest non-passable cell.

    Passable: FREE cells, and UNKNOWN specks inside free space (a 3x3 closing of the free
    cells fills the single unseen cells that diverging beams leave far from the scanner);
    OCCUPIED cells never. Computed on the known part of the map; elsewhere 0.
    """
    return clearance_from_cells(grid.cells, grid.resolution_m, grid.known_window(margin_cells=3))


def passable_distance_cells(
    cells: np.ndarray, precise: bool = True, specks_filled: bool = False
) -> np.ndarray | None:
    """(H, W) float32: distance in cells, centre to centre, from each cell to the nearest
    non-passable one (:func:`clearance_map`'s rule); ``None`` when no cell is free. The
    clearance in metres is ``(d - 0.5) * resolution``. ``specks_filled``: the map's specks
    are filled already (the closing is idempotent, so it is skipped)."""
    free = (cells == FREE).astype(np.uint8)
    if not free.any():
        return None
    closed = (
        free
        if specks_filled
        else cv2.morphologyEx(free, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8))
    )
    closed[cells == OCCUPIED] = 0  # passable: closed free space, never an occupied cell
    return cv2.distanceTransform(
        closed, cv2.DIST_L2, cv2.DIST_MASK_PRECISE if precise else cv2.DIST_MASK_5
    )


def clearance_from_cells(
    cells: np.ndarray,
    resolution_m: float,
    window: tuple[slice, slice] | None = None,
) -> np.ndarray:
    """:func:`clearance_map` of a bare (H, W) uint8 map in the three values (0 / 128 / 255).
    ``window`` limits the work to the known part (:func:`known_window`, computed when not
    given)."""
    rows, cols = known_window(cells, 3) if window is None else window
    sub = cells[rows, cols]
    dist = passable_distance_cells(sub)
    if dist is None:
        return np.zeros(cells.shape, dtype=np.float32)
    # centre-to-centre distance minus half a cell, in metres (in place: these are big arrays)
    dist -= 0.5
    np.maximum(dist, 0.0, out=dist)
    dist *= resolution_m
    if sub.shape == cells.shape:
        return dist
    out = np.zeros(cells.shape, dtype=np.float32)
    out[rows, cols] = dist
    return out


@numba.njit(cache=True)
def _segment_clear(ok: np.ndarray, x0: int, y0: int, x1: int, y1: int) -> bool:
    h, w = ok.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    err = dx - dy
    x, y = x0, y0
    while True:
        if not (0 <= x < w and 0 <= y < h) or not ok[y, x]:
            return False
        if x == x1 and y == y1:
            return True
        e2 = 2 * err
        if e2 > -dy:
            err -= dy
            x += sx
        if e2 < dx:
            err += dx
            y += sy


def segment_is_clear(ok: np.ndarray, a_cell: tuple[int, int], b_cell: tuple[int, int]) -> bool:
    """True when every cell on the line ``a -> b`` (``(iy, ix)``) is traversable in ``ok``."""
    return bool(_segment_clear(ok, a_cell[1], a_cell[0], b_cell[1], b_cell[0]))


@numba.njit(cache=True)
def _grid_search(ok: np.ndarray, sy: int, sx: int, gy: int, gx: int):
    """8-connected search over ``ok`` from (sy, sx), no corner cutting, steps 1 and sqrt 2:
    A* towards (gy, gx), or with ``gy < 0`` Dijkstra to every cell. Returns the flat arrays
    ``(g, parent)`` (cost in cells, ``inf`` where not reached) and whether the goal was."""
    h, w = ok.shape
    has_goal = gy >= 0
    g = np.full(h * w, np.inf)
    parent = np.full(h * w, -1, dtype=np.int64)
    closed = np.zeros(h * w, dtype=np.bool_)
    cap = 8 * h * w + 16
    heap_f = np.empty(cap)
    heap_i = np.empty(cap, dtype=np.int64)
    start = sy * w + sx
    goal = gy * w + gx if has_goal else -1
    g[start] = 0.0
    heap_f[0] = math.hypot(sy - gy, sx - gx) if has_goal else 0.0
    heap_i[0] = start
    size = 1
    dys = np.array([1, -1, 0, 0, 1, 1, -1, -1])
    dxs = np.array([0, 0, 1, -1, 1, -1, 1, -1])
    r2 = math.sqrt(2.0)
    steps = np.array([1.0, 1.0, 1.0, 1.0, r2, r2, r2, r2])
    found = False
    while size > 0:
        cur = heap_i[0]
        size -= 1
        if size > 0:  # sift the last element down from the root
            lf = heap_f[size]
            li = heap_i[size]
            k = 0
            while True:
                c = 2 * k + 1
                if c >= size:
                    break
                if c + 1 < size and heap_f[c + 1] < heap_f[c]:
                    c += 1
                if heap_f[c] >= lf:
                    break
                heap_f[k] = heap_f[c]
                heap_i[k] = heap_i[c]
                k = c
            heap_f[k] = lf
            heap_i[k] = li
        if closed[cur]:
            continue
        closed[cur] = True
        if cur == goal:
            found = True
            break
        y = cur // w
        x = cur % w
        for m in range(8):
            ny = y + dys[m]
            nx = x + dxs[m]
            if ny < 0 or ny >= h or nx < 0 or nx >= w or not ok[ny, nx]:
                continue
            if dys[m] != 0 and dxs[m] != 0 and not (ok[y, nx] and ok[ny, x]):
                continue
            ni = ny * w + nx
            nc = g[cur] + steps[m]
            if nc < g[ni]:
                g[ni] = nc
                parent[ni] = cur
                f = nc + math.hypot(ny - gy, nx - gx) if has_goal else nc
                k = size
                size += 1
                while k > 0:  # sift up
                    pk = (k - 1) // 2
                    if heap_f[pk] <= f:
                        break
                    heap_f[k] = heap_f[pk]
                    heap_i[k] = heap_i[pk]
                    k = pk
                heap_f[k] = f
                heap_i[k] = ni
    return g, parent, found


@numba.njit(cache=True)
def _astar_kernel(ok: np.ndarray, sy: int, sx: int, gy: int, gx: int) -> np.ndarray:
    """8-connected A* (no corner cutting); the path's flat cell indices goal first, or empty."""
    _, parent, found = _grid_search(ok, sy, sx, gy, gx)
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


def with_free_disk(
    ok: np.ndarray, cells: np.ndarray, centre: tuple[int, int], radius_cells: int
) -> np.ndarray:
    """A copy of the mask ``ok`` with the FREE cells of ``cells`` within ``radius_cells`` of
    ``centre`` (``(iy, ix)``) allowed: where the robot stands it may start, even closer to a
    wall than the margins (after a collision, say)."""
    out = ok.copy()
    cy, cx = centre
    y0, y1 = max(cy - radius_cells, 0), min(cy + radius_cells + 1, out.shape[0])
    x0, x1 = max(cx - radius_cells, 0), min(cx + radius_cells + 1, out.shape[1])
    if y0 >= y1 or x0 >= x1:
        return out
    yy, xx = np.mgrid[y0:y1, x0:x1]
    disk = (yy - cy) ** 2 + (xx - cx) ** 2 <= radius_cells * radius_cells
    out[y0:y1, x0:x1] |= disk & (cells[y0:y1, x0:x1] == FREE)
    return out


def ground_distance_cells(ok: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(H, W) cost in cells of the shortest 8-connected path (no corner cutting) from
    ``start`` (``(iy, ix)``) over the ``True`` cells of ``ok``; ``inf`` where unreachable."""
    g, _, _ = _grid_search(np.ascontiguousarray(ok), start[0], start[1], -1, -1)
    return g.reshape(ok.shape)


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
