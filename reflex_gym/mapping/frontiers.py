"""Frontiers: where searched space meets unsearched space.

Two questions, answered here for everyone:

* :func:`frontier_mask`: the frontier cells of a map as the agents cluster them (free cells
  with an unknown 4-neighbour);
* :func:`reachable_frontier_exists`: is any unsearched area left that the robot can reach
  (the env's "nothing reachable left" ending): a frontier cluster of at least
  ``min_cluster_m`` within ``within_m`` of the free space the robot's half width fits
  through, with unseen specks inside free space and the insides of obstacles not counted.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid

__all__ = ["frontier_mask", "reachable_frontier_exists", "without_obstacle_interiors"]


def frontier_mask(cells: np.ndarray) -> np.ndarray:
    """Free cells with an unknown 4-neighbour (cells outside the array count as known)."""
    unknown = cells == UNKNOWN
    near = np.zeros_like(unknown)
    near[1:, :] |= unknown[:-1, :]
    near[:-1, :] |= unknown[1:, :]
    near[:, 1:] |= unknown[:, :-1]
    near[:, :-1] |= unknown[:, 1:]
    return (cells == FREE) & near


def without_obstacle_interiors(unknown: np.ndarray, occupied: np.ndarray) -> np.ndarray:
    """``unknown`` without the enclosed unknown regions whose border is at least half black:
    the inside of an obstacle, which no one can see, and whose faces grazing beams leave
    with holes."""
    n, labels = cv2.connectedComponents(unknown.astype(np.uint8), connectivity=8)
    if n <= 1:
        return unknown
    # the label of the unknown region each known cell touches (the largest, if several)
    touching = cv2.dilate(labels.astype(np.float32), np.ones((3, 3), np.uint8)).astype(np.int64)
    border = (~unknown) & (touching > 0)
    total = np.bincount(touching[border], minlength=n)
    black = np.bincount(touching[border & occupied], minlength=n)
    edge_labels = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    interior = (black >= 0.5 * np.maximum(total, 1)) & (total > 0)
    interior[0] = False
    interior[edge_labels] = False  # regions reaching the window's edge lead outside
    return unknown & ~interior[labels]


def reachable_frontier_exists(
    grid: OccupancyGrid,
    clearance_m: np.ndarray,
    robot_xy: tuple[float, float],
    robot_half_width_m: float,
    *,
    min_cluster_m: float = 0.30,
    within_m: float = 1.0,
) -> bool:
    """Is any frontier (FREE next to UNKNOWN, in 8-connected clusters of at least
    ``min_cluster_m``, unseen specks inside free space and obstacle interiors ignored) within
    ``within_m`` of the free space the robot can reach (clearance at least
    ``robot_half_width_m``, connected to ``robot_xy``, map frame)? ``clearance_m`` is the
    grid's :func:`~reflex_gym.mapping.clearance.clearance_map`. Computed on the known part of
    the map."""
    res = grid.resolution_m
    rows, cols = grid.known_window(margin_cells=int(math.ceil(within_m / res)) + 2)
    cells = grid.cells[rows, cols]
    # unseen specks inside free space (diverging beams leave them) are not frontiers:
    # a 3x3 closing of the free cells fills them, as for the clearance map
    free = (
        cv2.morphologyEx(
            (cells == FREE).astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)
        )
        > 0
    ) & (cells != OCCUPIED)
    unknown = without_obstacle_interiors((cells == UNKNOWN) & ~free, cells == OCCUPIED)
    near_unknown = cv2.dilate(unknown.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    frontier = free & near_unknown
    if not frontier.any():
        return False
    # clusters shorter than 30 cm (a corner's shadow, a gap between wall pixels) do not count
    _, labels, stats, _ = cv2.connectedComponentsWithStats(
        frontier.astype(np.uint8), connectivity=8
    )
    min_cells = int(math.ceil(min_cluster_m / res))
    big = np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= min_cells) + 1
    frontier = np.isin(labels, big)
    if not frontier.any():
        return False
    ok = (clearance_m[rows, cols] >= robot_half_width_m).astype(np.uint8)
    iy, ix = grid.cell_of(*robot_xy)
    iy, ix = iy - rows.start, ix - cols.start
    if not (0 <= iy < ok.shape[0] and 0 <= ix < ok.shape[1]):
        return False
    ok[iy, ix] = 1
    _, labels = cv2.connectedComponents(ok, connectivity=8)
    reach = labels == labels[iy, ix]
    # distance from every cell to the reachable set, in metres
    dist = cv2.distanceTransform((~reach).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return bool((frontier & (dist * res <= within_m)).any())
