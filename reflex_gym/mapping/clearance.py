"""Clearance: how far each cell of a map is from anything the robot may not touch.

Passable cells are the FREE ones, plus the UNKNOWN specks inside free space that diverging
beams leave far from the scanner (a 3x3 closing of the free cells fills them); OCCUPIED cells
never are. The clearance of a cell is the distance from its centre to the nearest cell that is
not passable, metres (centre-to-centre distance minus half a cell). The robot's centre may
stand where the clearance is at least the robot's radius plus a margin: the known free space
inflated by the robot.
"""

from __future__ import annotations

import cv2
import numpy as np

from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, known_window

__all__ = [
    "clearance_from_cells",
    "clearance_map",
    "fill_specks",
    "passable_distance_cells",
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


def fill_specks(cells: np.ndarray) -> np.ndarray:
    """A copy of ``cells`` with isolated unknown specks inside free space made free: a 3x3
    closing of the free cells fills the single unseen cells that diverging beams leave far
    from the scanner (the rule :func:`clearance_map` applies)."""
    free = (cells == FREE).astype(np.uint8)
    closed = cv2.morphologyEx(free, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)) > 0
    out = cells.copy()
    out[closed & (cells == UNKNOWN)] = FREE
    return out
