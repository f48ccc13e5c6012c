"""Worlds: the ground truth the simulator scans and the evaluation compares with.

* :mod:`~reflex_gym.world.model`: :class:`World` (walls, obstacles, shiny surfaces,
  reflectors, the start pose), world frame, metres.
* :mod:`~reflex_gym.world.format`: world files (YAML, format version 1), read with
  ``FILE:LINE: field: problem`` errors, and written.
* :mod:`~reflex_gym.world.load`: :func:`load_world` by built-in name, world file or ROS map.
* :mod:`~reflex_gym.world.rosmap`: ROS map_server maps as worlds.
* :mod:`~reflex_gym.world.generate`: seeded procedural worlds.
* :mod:`~reflex_gym.world.raycast`: exact ray casting against a world's segments and
  reflector circles (the simulated S300 and reflector visibility use it).
* :mod:`~reflex_gym.world.raster`: the ground-truth raster (occupied cells, reachable space).
* :mod:`~reflex_gym.world.placement`: automatic reflector placement and its GDOP report.
* :mod:`~reflex_gym.world.coverage`: how a map compares with the truth.
"""

from reflex_gym.world.coverage import CoverageEvaluator, CoverageReport, coverage_report
from reflex_gym.world.format import WorldFormatError, dump_world, load_world_file, save_world
from reflex_gym.world.generate import ALL_WORLD_KINDS, WORLD_KINDS, generate_world
from reflex_gym.world.load import BUILTIN_WORLDS, DEFAULT_WORLD, UnknownWorldError, load_world
from reflex_gym.world.model import DEFAULT_REFLECTOR_DIAMETER_M, ReferencePose, Reflector, World
from reflex_gym.world.placement import PlacementReport, evaluate_placement, place_reflectors
from reflex_gym.world.raster import GroundTruthRaster, environment_area_m2, rasterize_world
from reflex_gym.world.rosmap import world_from_ros_map

__all__ = [
    "ALL_WORLD_KINDS",
    "BUILTIN_WORLDS",
    "DEFAULT_REFLECTOR_DIAMETER_M",
    "DEFAULT_WORLD",
    "WORLD_KINDS",
    "CoverageEvaluator",
    "CoverageReport",
    "GroundTruthRaster",
    "PlacementReport",
    "ReferencePose",
    "Reflector",
    "UnknownWorldError",
    "World",
    "WorldFormatError",
    "coverage_report",
    "dump_world",
    "environment_area_m2",
    "evaluate_placement",
    "generate_world",
    "load_world",
    "load_world_file",
    "place_reflectors",
    "rasterize_world",
    "save_world",
    "world_from_ros_map",
]
