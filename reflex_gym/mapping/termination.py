"""The thesis's occupied map check (3.5.2.5; docs/architecture.md, section 6): is the map closed?

1. Contours of the binary map of searched (FREE) cells, Suzuki's algorithm
   (``cv2.findContours``, outer contours only).
2. Each contour simplified by Douglas-Peucker (``cv2.approxPolyDP``) with epsilon = 0.007 of
   its perimeter; the polygon with the largest area is taken.
3. Its area is compared with the environment's area held in memory; they "match" when they
   differ by at most ``area_tolerance`` (10 %; the thesis does not give a tolerance; the
   searched region's outline runs half a cell inside the walls, about 4 % less in the
   built-in worlds).
4. If they match, the map is complete when more than 85 % of the cells along the polygon's
   edges are black. The outline follows the searched cells next to the walls, so an edge cell
   counts as black when an OCCUPIED cell lies within ``black_radius_cells`` (1) of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from reflex_gym.mapping.occupancy import FREE, OCCUPIED, OccupancyGrid

__all__ = ["OccupiedMapCheck", "occupied_map_check"]


@dataclass(frozen=True)
class OccupiedMapCheck:
    """The result of :func:`occupied_map_check`.

    Attributes:
        complete: the map is closed (the thesis's "occupied" status).
        polygon_cells: (N, 2) int vertices ``(ix, iy)`` of the largest polygon.
        polygon_area_m2: its area; ``environment_area_m2`` the area it was compared with.
        area_ratio: polygon area / environment area.
        black_fraction: share of edge cells next to an obstacle (NaN when the areas differ).
        reason: why the map is or is not complete.
    """

    complete: bool
    polygon_cells: np.ndarray
    polygon_area_m2: float
    environment_area_m2: float
    area_ratio: float
    black_fraction: float
    reason: str


def _edge_cells(poly: np.ndarray) -> np.ndarray:
    """Cells on the straight edges between consecutive polygon vertices (closed ring)."""
    pts = []
    for (x0, y0), (x1, y1) in zip(poly, np.roll(poly, -1, axis=0), strict=True):
        n = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        xs = np.rint(np.linspace(x0, x1, n)).astype(int)
        ys = np.rint(np.linspace(y0, y1, n)).astype(int)
        pts.append(np.column_stack([xs[:-1], ys[:-1]]) if n > 1 else np.column_stack([xs, ys]))
    return np.vstack(pts) if pts else np.zeros((0, 2), int)


def occupied_map_check(
    grid: OccupancyGrid,
    environment_area_m2: float,
    *,
    area_tolerance: float = 0.10,
    black_threshold: float = 0.85,
    epsilon_fraction: float = 0.007,
    black_radius_cells: int = 1,
) -> OccupiedMapCheck:
    """Run the occupied map check on ``grid`` against ``environment_area_m2``."""
    if not (environment_area_m2 > 0 and math.isfinite(environment_area_m2)):
        raise ValueError(f"environment_area_m2 must be > 0, got {environment_area_m2!r}")
    rows, cols = grid.known_window(margin_cells=2 + black_radius_cells)
    window = grid.cells[rows, cols]
    free = (window == FREE).astype(np.uint8)
    # contours on the known window, offset back to grid cells
    contours, _ = cv2.findContours(
        free, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE, offset=(cols.start, rows.start)
    )
    cell_area = grid.resolution_m**2
    best, best_area = None, 0.0
    for c in contours:
        eps = epsilon_fraction * cv2.arcLength(c, True)
        poly = cv2.approxPolyDP(c, eps, True)
        area = cv2.contourArea(poly) * cell_area
        if area > best_area:
            best, best_area = poly.reshape(-1, 2), area
    if best is None or len(best) < 3:
        return OccupiedMapCheck(
            False,
            np.zeros((0, 2), int),
            0.0,
            environment_area_m2,
            0.0,
            math.nan,
            "no searched region yet",
        )
    ratio = best_area / environment_area_m2
    if abs(ratio - 1.0) > area_tolerance:
        return OccupiedMapCheck(
            False,
            best,
            best_area,
            environment_area_m2,
            ratio,
            math.nan,
            f"largest polygon {best_area:.1f} m^2 vs environment {environment_area_m2:.1f} m^2 "
            f"({100 * ratio:.0f} %)",
        )
    k = 2 * black_radius_cells + 1
    near_black = (
        cv2.dilate((grid.cells == OCCUPIED).astype(np.uint8), np.ones((k, k), np.uint8)) > 0
    )
    edge = _edge_cells(best)
    h, w = grid.shape
    inside = (edge[:, 0] >= 0) & (edge[:, 0] < w) & (edge[:, 1] >= 0) & (edge[:, 1] < h)
    edge = edge[inside]
    frac = float(near_black[edge[:, 1], edge[:, 0]].mean()) if len(edge) else 0.0
    complete = frac > black_threshold
    reason = (
        f"closed: {100 * frac:.0f} % of the polygon's edges are black (> {100 * black_threshold:.0f} %)"
        if complete
        else f"open: {100 * frac:.0f} % of the polygon's edges are black (needs > {100 * black_threshold:.0f} %)"
    )
    return OccupiedMapCheck(complete, best, best_area, environment_area_m2, ratio, frac, reason)
