"""How far a world reaches from its start, and the map that holds it.

The robot's map is a square grid centred on the map frame, the sensor pose of the first scan
(the start pose plus the scanner's mount, turned by the start heading). A world fits when
every wall and obstacle corner lies inside the grid. :func:`map_size_cells_for` gives the
thesis's 800 x 800 cells (40 m at 5 cm) when that holds the world, and a larger square when
it does not; :func:`map_reach_m` is the half-width a world needs.
"""

from __future__ import annotations

import math

import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import MAX_GRID_CELLS
from reflex_gym.world.model import World

__all__ = [
    "DEFAULT_MAP_SIZE_CELLS",
    "MAP_MARGIN_M",
    "MAX_MAP_SIZE_CELLS",
    "map_reach_m",
    "map_size_cells_for",
    "map_size_cells_for_reach",
]

#: the thesis's map: 800 x 800 cells of 5 cm
DEFAULT_MAP_SIZE_CELLS = 800
#: the largest map, cells per side (410 m at 5 cm: 67 MB of cells, plus the planners' arrays)
MAX_MAP_SIZE_CELLS = MAX_GRID_CELLS
#: room kept between the world's farthest corner and the grid's edge, m
MAP_MARGIN_M = 1.0


def map_reach_m(world: World, sensor_mount: Pose2D | None = None) -> float:
    """The largest ``max(|x|, |y|)`` of the world's geometry in the map frame (the first
    sensor pose: ``world.start_pose`` composed with ``sensor_mount``), metres."""
    frame = world.start_pose.compose(sensor_mount or Pose2D(0.0, 0.0, 0.0))
    pts = [world.segments[:, :2], world.segments[:, 2:]]
    if world.reflectors:
        c = world.reflector_circles
        pts += [c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]]
    allp = np.vstack(pts) if pts else np.zeros((0, 2))
    if len(allp) == 0:
        return 0.0
    local = frame.inverse().transform_points(allp)
    return float(np.abs(local).max())


def map_size_cells_for(
    worlds: World | list[World],
    resolution_m: float,
    sensor_mount: Pose2D | None = None,
    minimum_cells: int = DEFAULT_MAP_SIZE_CELLS,
) -> int:
    """Cells per side of a square map at ``resolution_m`` that holds every world in
    ``worlds`` with :data:`MAP_MARGIN_M` to spare: ``minimum_cells`` (800) when that does,
    else the next multiple of 32 that does."""
    items = worlds if isinstance(worlds, (list, tuple)) else [worlds]
    reach = max((map_reach_m(w, sensor_mount) for w in items), default=0.0)
    return map_size_cells_for_reach(reach, resolution_m, minimum_cells)


def map_size_cells_for_reach(
    reach_m: float, resolution_m: float, minimum_cells: int = DEFAULT_MAP_SIZE_CELLS
) -> int:
    """Cells per side of a square map at ``resolution_m`` that holds everything within
    ``reach_m`` (max-norm, metres) of its centre, with :data:`MAP_MARGIN_M` to spare."""
    if not (math.isfinite(resolution_m) and resolution_m > 0):
        raise ValueError(f"resolution_m must be > 0, got {resolution_m!r}")
    reach = float(reach_m)
    needed = math.ceil(2.0 * (reach + MAP_MARGIN_M) / resolution_m)
    if needed > MAX_MAP_SIZE_CELLS:
        raise ValueError(
            f"a map holding everything within {reach:.6g} m of the start needs {needed} x "
            f"{needed} cells at {resolution_m:g} m, more than the {MAX_MAP_SIZE_CELLS} cells "
            f"per side a map may have ({MAX_MAP_SIZE_CELLS * resolution_m:.0f} m at this "
            "resolution); draw a smaller world or use a coarser resolution"
        )
    if needed <= minimum_cells:
        return int(minimum_cells)
    return int(32 * math.ceil(needed / 32))
