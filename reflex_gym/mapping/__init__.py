"""Mapping: the thesis's occupancy grid and everything read off a map.

* :mod:`~reflex_gym.mapping.occupancy`: :class:`OccupancyGrid`, 800 x 800 cells of 5 cm by
  default, in the thesis's three values, updated from scans (Bresenham).
* :mod:`~reflex_gym.mapping.map_files`: PNG and ROS map_server files, read and written.
* :mod:`~reflex_gym.mapping.clearance`: distance to anything the robot may not touch.
* :mod:`~reflex_gym.mapping.grid_search`: ground distance and line checks over cell masks.
* :mod:`~reflex_gym.mapping.reachability`: where the robot can stand and go.
* :mod:`~reflex_gym.mapping.frontiers`: where searched space meets unsearched space.
* :mod:`~reflex_gym.mapping.termination`: the thesis's occupied map check.

Nothing here knows the world's ground truth (:mod:`reflex_gym.world.coverage` compares).
"""

from reflex_gym.mapping.clearance import clearance_map, fill_specks, speck_cells
from reflex_gym.mapping.frontiers import (
    FrontierCluster,
    frontier_clusters,
    frontier_mask,
    reachable_frontier_exists,
)
from reflex_gym.mapping.map_files import (
    MapFormatError,
    load_map_server,
    load_png,
    save_map_server,
    save_png,
)
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid, known_window
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.mapping.termination import OccupiedMapCheck, occupied_map_check

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "FrontierCluster",
    "MapFormatError",
    "OccupancyGrid",
    "OccupiedMapCheck",
    "Reachability",
    "clearance_map",
    "fill_specks",
    "frontier_clusters",
    "frontier_mask",
    "known_window",
    "load_map_server",
    "load_png",
    "occupied_map_check",
    "reachable_frontier_exists",
    "save_map_server",
    "save_png",
    "speck_cells",
]
