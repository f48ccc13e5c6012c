"""Ground-truth rasters of a world: occupied cells, the free space, what the robot can reach.

The raster is axis-aligned in the *world* frame. Cell ``[iy, ix]`` covers
``[x0 + ix*res, x0 + (ix+1)*res) x [y0 + iy*res, y0 + (iy+1)*res)``; rows grow with y.
A cell is occupied when a wall or obstacle edge passes through it (exact supercover
traversal, so thin "paper" walls are closed) or its centre lies inside an obstacle polygon.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import cv2
import numba
import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.distance import exact_distance_cells
from reflex_gym.mapping.occupancy import grid_traversal_start
from reflex_gym.world.model import World

__all__ = ["DEFAULT_ROBOT_RADIUS_M", "GroundTruthRaster", "environment_area_m2", "rasterize_world"]

#: Default radius of the circle the robot's body fits in, metres (robot parameters: issue 4).
DEFAULT_ROBOT_RADIUS_M = 0.25


@numba.njit(cache=True)
def _mark_supercover(
    segments: np.ndarray, x0: float, y0: float, res: float, grid: np.ndarray
) -> None:
    h, w = grid.shape
    for s in range(segments.shape[0]):
        ax = (segments[s, 0] - x0) / res
        ay = (segments[s, 1] - y0) / res
        bx = (segments[s, 2] - x0) / res
        by = (segments[s, 3] - y0) / res
        ix, iy, ex, ey, step_x, step_y, t_mx, t_my, t_dx, t_dy = grid_traversal_start(
            ax, ay, bx, by
        )
        n = abs(ex - ix) + abs(ey - iy) + 1
        for _ in range(n + 2):
            if 0 <= ix < w and 0 <= iy < h:
                grid[iy, ix] = True
            if ix == ex and iy == ey:
                break
            if t_mx < t_my:
                ix += step_x
                t_mx += t_dx
            else:
                iy += step_y
                t_my += t_dy


@dataclass(frozen=True, eq=False)
class GroundTruthRaster:
    """A world rasterised at ``resolution_m`` with origin ``(origin_x_m, origin_y_m)``.

    Attributes:
        occupied: (H, W) bool, walls and obstacles.
        start_cell: ``(iy, ix)`` of the start pose.
        robot_radius_m: clearance used for :attr:`robot_reachable`.
    """

    world: World
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    occupied: np.ndarray
    robot_radius_m: float

    @property
    def shape(self) -> tuple[int, int]:
        """``(H, W)`` cells."""
        return self.occupied.shape  # type: ignore[return-value]

    @cached_property
    def frame(self) -> GridFrame:
        """Where the raster's cells lie in the world frame."""
        h, w = self.occupied.shape
        return GridFrame(h, w, self.resolution_m, self.origin_x_m, self.origin_y_m)

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell holding world point ``(x_m, y_m)``."""
        return self.frame.cell_of(x_m, y_m)

    def cell_centres_xy(self, iy: np.ndarray, ix: np.ndarray) -> np.ndarray:
        """(K, 2) world coordinates of the centres of cells ``(iy, ix)``."""
        return np.column_stack(self.frame.centre_of(np.asarray(iy), np.asarray(ix)))

    @property
    def start_cell(self) -> tuple[int, int]:
        """``(iy, ix)`` of the world's start pose."""
        return self.cell_of(self.world.start_pose.x_m, self.world.start_pose.y_m)

    def _component_of_start(self, mask: np.ndarray) -> np.ndarray:
        iy, ix = self.start_cell
        h, w = mask.shape
        if not (0 <= iy < h and 0 <= ix < w) or not mask[iy, ix]:
            return np.zeros_like(mask)
        _, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=4)
        return labels == labels[iy, ix]

    @cached_property
    def free_connected(self) -> np.ndarray:
        """(H, W) bool: free cells 4-connected to the start cell (the area to explore)."""
        return self._component_of_start(~self.occupied)

    @cached_property
    def clearance_m(self) -> np.ndarray:
        """(H, W) float32: distance from each cell centre to the nearest occupied cell, m."""
        free = (~self.occupied).astype(np.uint8)
        dist = exact_distance_cells(free)
        # distance between cell centres, minus half a cell to reach the occupied cell's edge
        return np.maximum(dist - 0.5, 0.0).astype(np.float32) * self.resolution_m

    @cached_property
    def robot_reachable(self) -> np.ndarray:
        """(H, W) bool: cells the robot's centre can reach from the start with its radius."""
        return self._component_of_start(self.clearance_m >= self.robot_radius_m)

    @cached_property
    def free_connected_area_m2(self) -> float:
        """Area of :attr:`free_connected`, m^2."""
        return float(self.free_connected.sum()) * self.resolution_m**2

    def is_free_point(self, x_m: float, y_m: float, clearance_m: float = 0.0) -> bool:
        """True when ``(x_m, y_m)`` lies in a connected free cell with ``clearance_m``."""
        iy, ix = self.cell_of(x_m, y_m)
        h, w = self.shape
        if not (0 <= iy < h and 0 <= ix < w):
            return False
        return bool(self.free_connected[iy, ix] and self.clearance_m[iy, ix] >= clearance_m)

    @cached_property
    def boundary_occupied(self) -> np.ndarray:
        """(H, W) bool: occupied cells 8-adjacent to :attr:`free_connected` (visible walls)."""
        dil = cv2.dilate(self.free_connected.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        return dil & self.occupied


#: the most cells a ground-truth raster may have (8192 x 8192: 410 m x 410 m at 5 cm; its
#: clearance map alone is 268 MB)
MAX_RASTER_CELLS = 8192 * 8192


def rasterize_world(
    world: World,
    resolution_m: float = 0.05,
    margin_m: float = 0.5,
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M,
) -> GroundTruthRaster:
    """Rasterise ``world`` at ``resolution_m`` with ``margin_m`` of free border around it."""
    if resolution_m <= 0:
        raise ValueError("resolution_m must be > 0")
    x0, y0, x1, y1 = world.bounds
    ox = math.floor((x0 - margin_m) / resolution_m) * resolution_m
    oy = math.floor((y0 - margin_m) / resolution_m) * resolution_m
    w = int(math.ceil((x1 + margin_m - ox) / resolution_m))
    h = int(math.ceil((y1 + margin_m - oy) / resolution_m))
    if h * w > MAX_RASTER_CELLS:
        side_m = math.sqrt(MAX_RASTER_CELLS) * resolution_m
        raise ValueError(
            f"world {world.name} spans {x1 - x0:.6g} m x {y1 - y0:.6g} m: at "
            f"{resolution_m:g} m per cell that is {h} x {w} cells, more than the "
            f"{MAX_RASTER_CELLS:,} cells the simulation can rasterise (about {side_m:.0f} m x "
            f"{side_m:.0f} m at this resolution); draw a smaller world or use a coarser "
            "resolution"
        )
    grid = np.zeros((h, w), dtype=np.bool_)
    _mark_supercover(np.ascontiguousarray(world.segments), ox, oy, resolution_m, grid)
    if world.obstacles:
        fill = np.zeros((h, w), dtype=np.uint8)
        shift = 8
        scale = (1 << shift) / resolution_m
        polys = [
            np.round(
                (np.asarray(o) - [ox + 0.5 * resolution_m, oy + 0.5 * resolution_m]) * scale
            ).astype(np.int32)
            for o in world.obstacles
            if len(o) >= 3
        ]
        cv2.fillPoly(fill, polys, 1, lineType=cv2.LINE_8, shift=shift)
        grid |= fill.astype(bool)
    return GroundTruthRaster(world, resolution_m, ox, oy, grid, robot_radius_m)


def environment_area_m2(world: World, raster: GroundTruthRaster | None = None) -> float:
    """The area the occupied map check compares with: the world's own figure, or the free
    area connected to the start plus the obstacles' area."""
    if world.environment_area_m2 is not None:
        return float(world.environment_area_m2)
    raster = raster or rasterize_world(world)
    return raster.free_connected_area_m2 + world.obstacle_area_m2()
