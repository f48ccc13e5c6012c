"""``reflex_gym/Explore-v0``: explore an unknown world with an S300 and reflectors.

## Description
The robot of the thesis (a rear-steered car with a SICK S300) stands in an unknown world with
retro-reflectors. Each step the agent names a target point; the robot system drives there the
thesis's way (turn to face it, home the steering, stop 5 s while the map updates, drive
straight, stop 5 s while the map updates; around obstacles over the known free space) and the
occupancy grid grows. The episode ends when the map is closed (the thesis's occupied map
check) or nothing reachable is left to search.

## Action space
``Box(-1, 1, (2,), float32)``: the target point in the map frame, scaled to metres by the
map's half extent: ``x_m = a[0] * half_extent_m``, ``y_m = a[1] * half_extent_m`` (20 m for
the default 800 x 800 cells of 5 cm). NaN or infinite actions raise ``ValueError``; values
outside [-1, 1] are clipped.

## Observation space
``Dict(map=Box(0, 255, (1, H, W), uint8), pose=Box(low, high, (3,), float32))``

* ``map``: the occupancy grid in the thesis's three values, 0 obstacle (black), 128
  unsearched (grey), 255 searched (white), as one channel (channel first, an image for
  SB3); row 0 is the lowest y (``np.flipud(obs["map"][0])`` to view it north up).
* ``pose``: the robot centre ``[x_m, y_m, heading_rad]`` in the map frame (the sensor pose of
  the first scan), as localization measures it (``fidelity="full"``) or the truth
  (``"fast"``, ``"kinematic"``); bounded by the map's extent and (-pi, pi].

## Rewards
``area_weight * new_searched_m2 - path_weight * path_m - collision_penalty * collisions``
per step (defaults 1.0 per m^2, 0.1 per m, 5.0 per collision); the terms are in
``info["reward_terms"]``.

## Episode end
* Terminated: the occupied map check (thesis 3.5.2.5) says the map is closed; or no
  unsearched area is reachable: no frontier cluster has a goal the robot can reach
  (:mod:`reflex_gym.mapping.frontiers`, the definition every agent uses) and the robot
  system can drive to (from where it stands, or back the way it came along its last moves:
  :meth:`reflex_gym.motion.mover.Mover.retrace_route`), not counting clusters within 1 m of a target the robot was sent to
  and did not get any nearer to (no path, no room to turn, or a stay where it stood:
  ``info["failed_targets"]``); or
  the episode stalled: the robot did
  not move in 3 steps in a row, or 8 moves in a row searched less than 0.05 m^2 each.
  ``info["termination"]`` says which. ``stop_on=("no_frontier", "stall")`` explores on after
  the thesis's check closes (the check passes with up to 15 % of the outline open, e.g. a
  door to an unseen room); ``info["occupied_check"]`` still reports it.
* Truncated: the step limit (``max_episode_steps``, 60 for the registered ids).

## Information
``info`` holds ``step_reason`` (why the move ended), ``reached``, ``new_searched_m2``,
``path_length_m``, ``collisions``, ``reward_terms``, ``searched_m2``, ``coverage`` (share of
the reachable free area searched, from the ground truth), ``total_path_m``, ``sim_time_s``,
``step_time_s``, ``localization`` (status), ``occupied_check`` (its reason) and
``termination``.

## Arguments
``world``: a built-in name, a world file, a ROS map ``.yaml``, a :class:`World`, a list of
:class:`World` (one after the other, an episode each: a fixed evaluation suite), or
``"generate:rooms"`` / ``"generate:corridor"`` / ``"generate:obstacles"`` /
``"generate:building"`` / ``"generate:any"`` (one of the first three) for a procedural world
drawn with the env's ``np_random`` at every reset; ``"generate:rooms,building"`` (any kinds,
comma-separated) draws each listed kind equally often (fast and kinematic fidelity: without
reflectors, as a ROS map is loaded then). ``fidelity``: ``"full"``, ``"fast"`` or
``"kinematic"`` (see :mod:`reflex_gym.motion.robot_system`). ``map_size_cells``
(cells per side of the square map centred on the first sensor pose; default ``None``: the
thesis's 800, or more when the world reaches farther, so the map always holds the world; a
size that cuts a fixed world off warns; with a ``backend`` no world says how far the floor
reaches, so the map starts at this size and grows by 10 m on every side whenever a scan
reaches within 2 m of its edge, the map frame staying at its centre: ``map_size_cells``,
``half_extent_m`` and ``observation_space`` then follow it), ``map_resolution_m``; ``area_weight``, ``path_weight``, ``collision_penalty``; ``stop_s``;
``stop_on`` (default all three conditions); ``world_seeds``: the range ``[low, high)`` generated
worlds' seeds are drawn from (keep training and held-out worlds apart); ``backend``: a
:class:`~reflex_gym.backend.Backend` of the real robot
(:class:`~reflex_gym.hardware.backend.HardwareBackend`; by default each reset builds a
:class:`~reflex_gym.sim.backend.SimBackend` in the episode's world), with
``environment_area_m2`` (the area the occupied map check compares with): no ground truth,
so ``info["coverage"]`` is NaN; ``environment_area_m2`` also overrides a world's area;
``render_mode``: ``"rgb_array"`` (:meth:`render` returns the picture) or ``"human"`` (a
matplotlib window, updated at every reset and step; needs ``pip install "reflex-gym[plot]"``
and a display). ``map_rule``: how scans go into the map, ``"thesis"`` (default: the thesis's rule, lines
from cell centre to cell centre, black cells never cleared) or ``"evidence"`` (each cell
counts the beams that ended in it and that crossed it, and is black while at least a third
of them ended in it: the walls keep their thickness and the doors their width);
:class:`~reflex_gym.mapping.occupancy.OccupancyGrid`.

## Version history
* v0: first version (``map_rule`` added later; its default keeps the maps as they were).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator
from typing import Any, ClassVar

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from reflex_gym.backend import Backend
from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.frontiers import (
    FrontierAnalysis,
    LazyFrontierClusters,
    open_cluster_exists,
)
from reflex_gym.mapping.occupancy import FREE, MAP_RULES, known_window
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.mapping.termination import occupied_map_check
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.motion.robot_system import FIDELITIES, RobotSystem
from reflex_gym.motion.way_back import EarlierStop, goals_from_earlier_stops
from reflex_gym.robot import RobotParameters, SpaceNeeds
from reflex_gym.sim.backend import SimBackend
from reflex_gym.world.building import MAX_REACH_M as MAX_BUILDING_REACH_M
from reflex_gym.world.coverage import CoverageEvaluator, CoverageReport
from reflex_gym.world.extent import (
    DEFAULT_MAP_SIZE_CELLS,
    MAX_MAP_SIZE_CELLS,
    map_reach_m,
    map_size_cells_for,
    map_size_cells_for_reach,
)
from reflex_gym.world.generate import ALL_WORLD_KINDS, WORLD_KINDS, generate_world
from reflex_gym.world.load import DEFAULT_WORLD, load_world
from reflex_gym.world.model import World
from reflex_gym.world.raster import environment_area_m2, rasterize_world

__all__ = ["AREA_PER_STEP_M2", "MIN_STEP_BUDGET", "STOP_CONDITIONS", "ExploreEnv"]

#: the step budget of a world (:meth:`ExploreEnv.step_budget`): at least this many steps ...
MIN_STEP_BUDGET = 60
#: ... or one step per this much reachable free area, m^2 (the reference agent has needed
#: up to one step per 4.0 m^2 of a furnished floor; the stall rule ends an episode that
#: searches nothing more, so the budget leaves room)
AREA_PER_STEP_M2 = 2.5

#: what may end an episode (``stop_on``): the thesis's check, no frontier left, a stall
STOP_CONDITIONS = ("occupied_map_check", "no_frontier", "stall")
#: a stall: this many steps in a row without moving ...
STALL_STAYS = 3
#: ... or this many moves in a row that searched less than ``STALL_MIN_GAIN_M2`` each
STALL_MOVES = 8
STALL_MIN_GAIN_M2 = 0.05
#: a target the robot did not get nearer to makes frontiers this close to it not count, m
FAILED_TARGET_RADIUS_M = 1.0
#: a frontier whose goal lies this close to where the robot stopped and scanned does not count
VISITED_RADIUS_M = 0.5


class ExploreEnv(gym.Env):
    """See the module docstring (the env's spec)."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 4}

    def __init__(
        self,
        world: str | World = DEFAULT_WORLD,
        *,
        fidelity: str = "full",
        map_size_cells: int | None = None,
        map_resolution_m: float = 0.05,
        area_weight: float = 1.0,
        path_weight: float = 0.1,
        collision_penalty: float = 5.0,
        stop_s: float = 5.0,
        params: RobotParameters | None = None,
        render_mode: str | None = None,
        stop_on: tuple[str, ...] = STOP_CONDITIONS,
        world_seeds: tuple[int, int] = (0, 2**31 - 1),
        backend: Backend | None = None,
        environment_area_m2: float | None = None,
        map_rule: str = "thesis",
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self._window = None
        for name, value, low in (
            ("map_resolution_m", map_resolution_m, 0.0),
            ("stop_s", stop_s, None),
            ("area_weight", area_weight, None),
            ("path_weight", path_weight, None),
            ("collision_penalty", collision_penalty, None),
        ):
            if isinstance(value, bool) or not isinstance(
                value, (int, float, np.floating, np.integer)
            ):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")
            if low is not None and value <= low:
                raise ValueError(f"{name} must be above {low:g}, got {value!r}")
        if stop_s < 0:
            raise ValueError(f"stop_s must be 0 or more (seconds standing still), got {stop_s!r}")
        stop_on = tuple(stop_on)
        if not stop_on or any(c not in STOP_CONDITIONS for c in stop_on):
            raise ValueError(
                f"stop_on must be a non-empty subset of {STOP_CONDITIONS}, got {stop_on!r}"
            )
        self.stop_on = stop_on
        lo, hi = (int(v) for v in world_seeds)
        if not 0 <= lo < hi:
            raise ValueError(
                f"world_seeds must be (low, high) with 0 <= low < high, got {world_seeds!r}"
            )
        self.world_seeds = (lo, hi)
        if render_mode == "human":
            try:
                import matplotlib  # noqa: F401 - only checked here, used in render()
            except ImportError as exc:
                raise ImportError(
                    'render_mode="human" needs matplotlib: pip install "reflex-gym[plot]"'
                ) from exc
        if environment_area_m2 is not None and not (
            math.isfinite(environment_area_m2) and environment_area_m2 > 0
        ):
            raise ValueError(f"environment_area_m2 must be > 0, got {environment_area_m2!r}")
        self._environment_area_m2 = environment_area_m2
        self._backend = backend
        #: a flight recorder (:class:`~reflex_gym.motion.sensing.SensingRecorder`) the robot
        #: system of the next reset reports every scan, localization and map update to
        self.recorder = None
        if backend is not None:
            if not isinstance(backend, Backend):
                raise TypeError(
                    f"backend must implement reflex_gym.backend.Backend, got {type(backend).__name__}"
                )
            if params is not None and params != backend.params:
                raise ValueError("params differ from the backend's; give them to the backend")
            params = backend.params
            if environment_area_m2 is None:
                raise ValueError(
                    "a hardware backend needs environment_area_m2 (the occupied map check "
                    "compares the map with the area held in memory)"
                )
        #: the kinds a ``generate:`` world is drawn from, each equally often
        self._generated_kinds: tuple[str, ...] = ()
        self._fixed_world: World | None = None
        self._world_cycle: list[World] | None = None
        if fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
        self.fidelity = fidelity
        if backend is None:  # with a backend the robot explores the real world
            self._parse_world(world)
        self.params = params or RobotParameters()
        map_size_cells = self._map_size(map_size_cells, map_resolution_m)
        self.map_size_cells = map_size_cells
        self.map_resolution_m = map_resolution_m
        self.half_extent_m = map_size_cells * map_resolution_m / 2.0
        self.weights = {"area": area_weight, "path": path_weight, "collision": collision_penalty}
        self.stop_s = stop_s
        if map_rule not in MAP_RULES:
            raise ValueError(f"map_rule must be one of {MAP_RULES}, got {map_rule!r}")
        self.map_rule = map_rule
        self._needs = SpaceNeeds.of(self.params)
        self.observation_space = self._observation_space(map_size_cells)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.system: RobotSystem | None = None
        self.world: World | None = None
        self._raster = None
        self.last_target: tuple[float, float] | None = None

    def _observation_space(self, map_size_cells: int) -> spaces.Dict:
        """The observation space of a map of ``map_size_cells`` per side."""
        half = map_size_cells * self.map_resolution_m / 2.0
        return spaces.Dict(
            {
                "map": spaces.Box(0, 255, (1, map_size_cells, map_size_cells), np.uint8),
                "pose": spaces.Box(
                    np.array([-half, -half, -np.pi], np.float32),
                    np.array([half, half, np.pi], np.float32),
                    dtype=np.float32,
                ),
            }
        )

    def _follow_map_size(self) -> None:
        """On the robot the grid grows when the known area nears its edge
        (:class:`~reflex_gym.motion.sensing.SensingClock`, ``grow_map``): the map's size,
        its half extent (the actions' scale) and the observation space follow it."""
        n = self.system.grid.shape[0]
        if n != self.map_size_cells:
            self.map_size_cells = n
            self.half_extent_m = n * self.map_resolution_m / 2.0
            self.observation_space = self._observation_space(n)

    def _map_size(self, requested: int | None, resolution_m: float) -> int:
        """The map's cells per side: ``requested``, or (None) 800 or more to hold the world;
        a warning when a requested size cuts a fixed world off."""
        if requested is not None and (
            isinstance(requested, bool)
            or not isinstance(requested, (int, np.integer))
            or requested < 16
        ):
            raise ValueError(f"map_size_cells must be an integer >= 16 or None, got {requested!r}")
        if requested is not None and requested > MAX_MAP_SIZE_CELLS:
            raise ValueError(
                f"map_size_cells must be at most {MAX_MAP_SIZE_CELLS} (cells per side), got "
                f"{requested}"
            )
        if self._fixed_world is not None:
            worlds = [self._fixed_world]
        elif self._world_cycle is not None:
            worlds = self._world_cycle
        else:
            worlds = []
        mount = self.params.sensor_mount
        if requested is None:
            if worlds:
                return map_size_cells_for(worlds, resolution_m, mount)
            if "building" in self._generated_kinds:
                return map_size_cells_for_reach(MAX_BUILDING_REACH_M, resolution_m)
            return DEFAULT_MAP_SIZE_CELLS
        for w in worlds:
            reach = map_reach_m(w, mount)
            if reach > requested * resolution_m / 2.0:
                warnings.warn(
                    f"the map of {requested} x {requested} cells (+-{requested * resolution_m / 2:.1f} m "
                    f"around the first pose) cuts world {w.name!r} off: it reaches {reach:.1f} m "
                    f"from there. The part beyond the grid's edge is never mapped and still counts "
                    f"as unsearched; leave the size to the default (it holds the world: "
                    f"{map_size_cells_for(w, resolution_m, mount)} cells) or give a larger one.",
                    stacklevel=3,
                )
        return int(requested)

    def _parse_world(self, world: str | World | list[World]) -> None:
        """A fixed world, a list played in turn, or a generator kind (checked here)."""
        if isinstance(world, (list, tuple)):
            if not world or not all(isinstance(w, World) for w in world):
                raise ValueError("a world list must hold World objects")
            self._world_cycle = list(world)
            self._cycle_index = -1
        elif isinstance(world, World):
            self._fixed_world = world
        elif isinstance(world, str) and world.startswith("generate:"):
            names = [k.strip() for k in world.split(":", 1)[1].split(",")]
            kinds: list[str] = []
            for name in names:
                if name not in (*ALL_WORLD_KINDS, "any"):
                    raise ValueError(
                        f"world {world!r}: {name!r} is no world kind; use generate:KIND or "
                        f"generate:KIND,KIND,... with kinds from "
                        f"{', '.join((*ALL_WORLD_KINDS, 'any'))}"
                    )
                kinds += list(WORLD_KINDS) if name == "any" else [name]
            self._generated_kinds = tuple(kinds)
        else:
            # fast fidelity does not localize: a ROS map needs no reflectors placed
            self._fixed_world = load_world(world, place_reflectors=self.fidelity == "full")

    # -- episode ---------------------------------------------------------------------------------
    def _draw_world(self) -> World:
        if self._fixed_world is not None:
            return self._fixed_world
        if self._world_cycle is not None:
            self._cycle_index = (self._cycle_index + 1) % len(self._world_cycle)
            return self._world_cycle[self._cycle_index]
        kinds = self._generated_kinds
        kind = kinds[int(self.np_random.integers(len(kinds)))] if len(kinds) > 1 else kinds[0]
        # fast fidelity does not localize: the reflectors (costly to place) are not needed
        lo, hi = self.world_seeds
        return generate_world(
            kind, int(self.np_random.integers(lo, hi)), place=self.fidelity == "full"
        )

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        kwargs = {
            "fidelity": self.fidelity,
            "map_size_cells": self.map_size_cells,
            "map_resolution_m": self.map_resolution_m,
            "stop_s": self.stop_s,
            "recorder": self.recorder,
            "map_rule": self.map_rule,
        }
        scanner_seed = int(self.np_random.integers(0, 2**31 - 1))
        if self._backend is not None:
            # the real robot (or a rehearsal): no ground truth; it explores from where it is
            self.world, self._raster, self._coverage = None, None, None
            # no world says how big the floor is: the map grows as it is found
            self.system = RobotSystem(self._backend, **kwargs, grow_map=True)
        else:
            self.world = self._draw_world()
            self._raster = rasterize_world(self.world, robot_radius_m=self.params.width_m / 2)
            backend = SimBackend(
                self.world,
                self.params,
                physics_dt_s=0.04 if self.fidelity == "full" else 0.1,
                seed=scanner_seed,
            )
            self.system = RobotSystem(backend, **kwargs)
            self._coverage = CoverageEvaluator(
                self._raster, self.system.map_in_world, self.system.grid
            )
        self._stats_key = None
        self._stats: dict[str, Any] = {}
        self.last_target = None
        #: every step's target point (map frame) and whether it was reached
        self.targets: list[tuple[tuple[float, float], bool]] = []
        #: targets the robot did not get any nearer to (no path, no room to turn, ...)
        self.failed_targets: list[tuple[float, float]] = []
        #: where the robot stopped and scanned at the end of a step that reached its target
        #: or stayed (map frame): a frontier whose goal is there is not seen from its goal
        self.stop_points: list[tuple[float, float]] = []
        self._stays = 0
        self._no_gain_moves = 0
        # the look-around: an episode interrupted here still has its state and its map
        report = self.system.initial_lookaround()
        self._follow_map_size()
        self._total_path = report.path_length_m
        self._searched = self._searched_m2()
        zero = {"area": 0.0, "path": 0.0, "collision": 0.0}
        info = self._info(report, 0.0, zero, "", None, self.coverage_report())
        if self.render_mode == "human":
            self.render()
        return self._obs(), info

    def step(self, action):
        if self.system is None:
            raise RuntimeError("call reset() before step()")
        raw = np.asarray(action)
        if raw.dtype.kind not in "fiu":
            raise ValueError(
                f"action must be 2 real numbers (x, y in [-1, 1]), got dtype {raw.dtype} "
                f"({action!r})"
            )
        if raw.shape != (2,):
            raise ValueError(f"action must have shape (2,), got {raw.shape}")
        a = raw.astype(np.float64)
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        target = (float(a[0] * self.half_extent_m), float(a[1] * self.half_extent_m))
        self.last_target = target
        before = self.system.robot_pose_map()
        report = self.system.move_to(target)
        self._follow_map_size()
        self.targets.append((target, report.reached))
        # a stay may turn the robot round to look behind; it is still a stay
        moved = report.path_length_m >= 0.05 and not report.reason.startswith("stay")
        after = self.system.robot_pose_map()
        closer = (
            math.dist((after.x_m, after.y_m), target)
            < math.dist((before.x_m, before.y_m), target) - 0.05
        )
        if not report.reached and not closer:
            # no path, no room to turn, or a stay where the robot stood: nothing to search
            # near there from where it can go
            self.failed_targets.append(target)
        if report.reached or report.reason.startswith("stay"):
            self.stop_points.append((after.x_m, after.y_m))
        self._total_path += report.path_length_m
        stats = self._map_statistics()
        searched = stats["searched_m2"]
        new = searched - self._searched
        self._searched = searched
        terms = {
            "area": self.weights["area"] * new,
            "path": -self.weights["path"] * report.path_length_m,
            "collision": -self.weights["collision"] * report.collisions,
        }
        reward = float(sum(terms.values()))
        check = stats["check"]
        self._stays = 0 if moved else self._stays + 1
        self._no_gain_moves = 0 if new >= STALL_MIN_GAIN_M2 else self._no_gain_moves + 1
        termination = ""
        if check.complete and "occupied_map_check" in self.stop_on:
            termination = "occupied map check: " + check.reason
        elif not stats["frontier_reachable"] and "no_frontier" in self.stop_on:
            termination = "no reachable unsearched area left"
        elif "stall" in self.stop_on and self._stays >= STALL_STAYS:
            termination = f"stalled: the robot did not move in {self._stays} steps"
        elif "stall" in self.stop_on and self._no_gain_moves >= STALL_MOVES:
            termination = f"stalled: no new area searched in {self._no_gain_moves} steps"
        info = self._info(report, new, terms, termination, check, stats["coverage"])
        if self.render_mode == "human":
            self.render()
        return self._obs(), reward, bool(termination), False, info

    # -- helpers -----------------------------------------------------------------------------------
    def _environment_area(self) -> float:
        if self._environment_area_m2 is not None:
            return self._environment_area_m2
        return environment_area_m2(self.world, self._raster)

    @property
    def trajectory(self) -> list[tuple[float, float]]:
        """The robot centre's true path this episode (map frame, metres)."""
        return self.system.trajectory if self.system is not None else []

    def _searched_m2(self) -> float:
        grid = self.system.grid
        rows, cols = grid.known_window(margin_cells=0)
        return float(np.count_nonzero(grid.cells[rows, cols] == FREE)) * self.map_resolution_m**2

    def _obs(self) -> dict[str, np.ndarray]:
        r = self.system.robot_pose_map()
        pose = np.array([r.x_m, r.y_m, r.heading_rad], dtype=np.float32)
        space = self.observation_space["pose"]
        return {
            "map": self.system.grid.cells[None].copy(),
            "pose": np.clip(pose, space.low, space.high),
        }

    def _map_statistics(self) -> dict[str, Any]:
        """Searched area, occupied map check, frontier reachability and coverage; cached
        while neither the map nor the robot's pose changed (a refused target changes
        neither: only the failed and visited points are applied again to the clusters)."""
        grid = self.system.grid
        r = self.system.robot_pose_map()
        key = (grid.version, round(r.x_m, 4), round(r.y_m, 4), round(r.heading_rad, 4))
        if self._stats_key != key:
            reach = Reachability(
                grid.cells,
                grid.frame,
                (r.x_m, r.y_m),
                self.params,
                fill_specks=True,
                clearance_m=self.system.clearance(),  # the robot system's, kept up to date
            )
            self._stats = {
                "searched_m2": self._searched_m2(),
                "check": occupied_map_check(grid, self._environment_area()),
                # goals found only as far as the ending's question needs them
                "clusters": LazyFrontierClusters(reach),
                "drivable": DriveCheck.from_reachability(reach, self._needs, r.heading_rad),
                "coverage": self.coverage_report(),
                "reach": reach,
            }
            self._stats_key = key
        stats = self._stats
        kwargs = dict(
            failed_xy=self.failed_targets,
            failed_radius_m=FAILED_TARGET_RADIUS_M,
            visited_xy=self.stop_points,
            visited_radius_m=VISITED_RADIUS_M,
        )
        here = (r.x_m, r.y_m)
        stats["frontier_reachable"] = open_cluster_exists(
            stats["clusters"], drivable=stats["drivable"], nearest_first_to=here, **kwargs
        )
        if not stats["frontier_reachable"]:
            # the robot system can also drive back the way it came (Mover.retrace_route), as
            # far as the way back is still safe on the map
            came_from = self.system.mover.drivable_retrace_points()
            if came_from:
                if "drivable_back" not in stats:
                    stats["drivable_back"] = stats["drivable"].with_came_from(came_from)
                stats["frontier_reachable"] = open_cluster_exists(
                    stats["clusters"],
                    drivable=stats["drivable_back"],
                    nearest_first_to=here,
                    **kwargs,
                )
                if not stats["frontier_reachable"]:
                    # a pocket: the goals seen from the stops it can drive back to
                    stats["frontier_reachable"] = any(
                        open_cluster_exists(
                            e.clusters, drivable=e.drivable, nearest_first_to=e.xy, **kwargs
                        )
                        for e in self._earlier_stops(stats, came_from)
                    )
        return stats

    def _earlier_stops(self, stats: dict[str, Any], came_from: list) -> Iterator[EarlierStop]:
        """:func:`~reflex_gym.motion.way_back.goals_from_earlier_stops` from ``came_from``,
        each kept in ``stats`` (the same map and pose) once computed."""
        if "earlier_stops" not in stats:
            grid = self.system.grid
            fresh = goals_from_earlier_stops(
                grid.cells, grid.frame, came_from, self.params, here=stats["reach"]
            )
            stats["earlier_stops"] = ([], fresh)
        kept, fresh = stats["earlier_stops"]
        yield from list(kept)
        for e in fresh:
            kept.append(e)
            yield e

    def _info(
        self, report, new_m2: float, terms: dict[str, float], termination: str, check, cov
    ) -> dict[str, Any]:
        return {
            "step_reason": report.reason,
            "reached": report.reached,
            "new_searched_m2": new_m2,
            "path_length_m": report.path_length_m,
            "collisions": report.collisions,
            "reward_terms": terms,
            "searched_m2": self._searched,
            "coverage": cov.searched_fraction,
            "total_path_m": self._total_path,
            "sim_time_s": self.system.time_s,
            "step_time_s": report.duration_s,
            "localization": self.system.localization_status,
            "occupied_check": check.reason if check is not None else "",
            "termination": termination,
            "target_m": self.last_target,
            "failed_targets": len(self.failed_targets),
        }

    # -- rendering ------------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """``rgb_array``: the known map (thesis colours), trajectory (red), robot (blue), target
        (green) and the reflectors the localizer knows (blue dots)."""
        if self.render_mode is None or self.system is None:
            return None
        img = self._letterbox(self._picture())
        if self.render_mode == "rgb_array":
            return img
        self._show(img)
        return None

    #: ``render()``'s frames are this many pixels square (a video needs frames of one size)
    RENDER_SIZE_PX = 640

    def _letterbox(self, img: np.ndarray) -> np.ndarray:
        """``img`` scaled to fit :attr:`RENDER_SIZE_PX` square, centred on grey."""
        n = self.RENDER_SIZE_PX
        h, w = img.shape[:2]
        f = min(n / h, n / w)
        nh, nw = max(1, min(n, round(h * f))), max(1, min(n, round(w * f)))
        small = cv2.resize(
            img, (nw, nh), interpolation=cv2.INTER_AREA if f < 1 else cv2.INTER_NEAREST
        )
        out = np.full((n, n, 3), 128, np.uint8)
        y0, x0 = (n - nh) // 2, (n - nw) // 2
        out[y0 : y0 + nh, x0 : x0 + nw] = small
        self.picture_pixels_per_m *= nw / w
        return out

    def _show(self, img: np.ndarray) -> None:
        """The ``human`` mode's window (matplotlib, imported here: optional)."""
        import matplotlib.pyplot as plt

        if self._window is None or not plt.fignum_exists(self._window[0].number):
            fig, ax = plt.subplots(num="reflex-gym Explore")
            ax.set_axis_off()
            self._window = (fig, ax, ax.imshow(img))
            plt.ion()
            plt.show(block=False)
        fig, ax, artist = self._window
        artist.set_data(img)
        artist.set_extent((-0.5, img.shape[1] - 0.5, img.shape[0] - 0.5, -0.5))
        info = f"t = {self.system.time_s:.0f} s, path {self._total_path:.1f} m"
        ax.set_title(info)
        fig.canvas.draw_idle()
        plt.pause(1.0 / self.metadata["render_fps"])

    @property
    def ground_truth(self):
        """The current world's ground-truth raster (:class:`reflex_gym.world.raster.GroundTruthRaster`),
        for evaluation; agents must not use it."""
        return self._raster

    def frontier_analysis(self) -> FrontierAnalysis:
        """The env's own analysis of the map now, from where the robot stands: what its
        "nothing reachable left" ending is decided on (computed once per map and pose, and
        kept). A wrapper that turns a policy's choice into a target on the same map (the
        training interfaces) may use it instead of computing it again: the same cells and
        goals as from the observation (``Reachability(obs map, ..., fill_specks=True)`` and
        :func:`~reflex_gym.mapping.frontiers.frontier_clusters` without ground distances).
        Agents see only observations and never call it."""
        if self.system is None:
            raise RuntimeError("call reset() first")
        stats = self._map_statistics()
        r = self.system.robot_pose_map()
        return FrontierAnalysis((r.x_m, r.y_m), stats["reach"], stats["clusters"])

    def step_budget(self) -> int:
        """Steps to allow this episode (after :meth:`reset`): :data:`MIN_STEP_BUDGET` (60,
        the registered ids' limit), or one per :data:`AREA_PER_STEP_M2` of the world's
        reachable free area (on the robot: of ``environment_area_m2``), whichever is more. A
        step is one move to an observation point; a floor of 900 m^2 gets 360."""
        if self.system is None:
            raise RuntimeError("call reset() first")
        if self._raster is not None:
            area = float(self._raster.free_connected.sum()) * self._raster.resolution_m**2
        else:
            area = float(self._environment_area_m2 or 0.0)
        return max(MIN_STEP_BUDGET, math.ceil(area / AREA_PER_STEP_M2))

    def coverage_report(self):
        """The map against the ground truth now (:class:`reflex_gym.mapping.occupancy.CoverageReport`:
        searched share of the reachable free area, occupied precision and recall)."""
        if self.system is None:
            raise RuntimeError("call reset() first")
        if self._coverage is None:  # no ground truth on the robot
            nan = math.nan
            return CoverageReport(nan, nan, nan, nan, nan, nan)
        return self._coverage(self.system.grid)

    def render_trajectory(self) -> np.ndarray:
        """Thesis figure 4.2: the final map with the path and every step's target point,
        numbered (green: reached, orange: not), as an RGB array."""
        if self.system is None:
            raise RuntimeError("call reset() first")
        img, px, scale = self._picture(with_target=False, return_mapping=True)
        for k, (t, reached) in enumerate(self.targets, start=1):
            colour = (0, 170, 0) if reached else (255, 140, 0)
            c = px(*t)
            cv2.drawMarker(img, c, colour, cv2.MARKER_SQUARE, 5 * scale, 2)
            cv2.putText(
                img,
                str(k),
                (c[0] + 6, c[1] - 6),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.5,
                colour,
                2,
                cv2.LINE_AA,
            )
        return img

    def render_moving(
        self,
        cells: np.ndarray,
        path_xy: list[tuple[float, float]],
        robot_pose: Pose2D,
        window_cells: np.ndarray | None = None,
    ) -> np.ndarray:
        """A frame of the robot on its way (``rgb_array``, :data:`RENDER_SIZE_PX` square): the
        map ``cells`` (as it was when the move began), the path so far, the robot at
        ``robot_pose`` (map frame, its centre), the move's target; framed on the known part
        of ``window_cells`` (default ``cells``), so frames along a move share one view."""
        if self.system is None:
            raise RuntimeError("call reset() first")
        img = self._picture(
            cells=cells, path_xy=path_xy, robot_pose=robot_pose, window_cells=window_cells
        )
        return self._letterbox(img)

    def _picture(
        self,
        with_target: bool = True,
        return_mapping: bool = False,
        *,
        cells: np.ndarray | None = None,
        path_xy: list[tuple[float, float]] | None = None,
        robot_pose: Pose2D | None = None,
        window_cells: np.ndarray | None = None,
    ):
        """The ``rgb_array`` picture (and, if asked, the metres-to-pixel mapping and scale);
        ``cells``, ``path_xy``, ``robot_pose``: draw these instead of the current ones."""
        grid = self.system.grid
        cells = grid.cells if cells is None else _padded_to(cells, grid.shape)
        if window_cells is not None:
            window_cells = _padded_to(window_cells, grid.shape)
        rows, cols = known_window(cells if window_cells is None else window_cells, 20)
        scale = max(1, int(600 / max(rows.stop - rows.start, cols.stop - cols.start)))
        #: pixels per metre of the last picture (:meth:`render`, :meth:`render_trajectory`)
        self.picture_pixels_per_m = scale / grid.resolution_m
        img = cv2.cvtColor(cells[rows, cols][::-1], cv2.COLOR_GRAY2RGB)
        img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
        h = img.shape[0]

        def px(x: float, y: float) -> tuple[int, int]:
            iy, ix = grid.cell_of(x, y)
            return (int((ix - cols.start + 0.5) * scale), int(h - (iy - rows.start + 0.5) * scale))

        path = self.trajectory if path_xy is None else path_xy
        if len(path) > 1:
            cv2.polylines(
                img,
                [np.array([px(*p) for p in path], np.int32)],
                False,
                (220, 0, 0),
                2,
                cv2.LINE_AA,
            )
        if self.system.localizer.map is not None:
            for x, y in self.system.localizer.map.positions_m:
                cv2.circle(img, px(x, y), max(2, scale), (0, 80, 200), -1, cv2.LINE_AA)
        r = self.system.robot_pose_map() if robot_pose is None else robot_pose
        c = px(r.x_m, r.y_m)
        cv2.circle(
            img,
            c,
            max(4, int(self.params.width_m / 2 / grid.resolution_m * scale)),
            (0, 0, 255),
            2,
            cv2.LINE_AA,
        )
        tip = px(r.x_m + 0.4 * math.cos(r.heading_rad), r.y_m + 0.4 * math.sin(r.heading_rad))
        cv2.line(img, c, tip, (0, 0, 255), 2, cv2.LINE_AA)
        if with_target and self.last_target is not None:
            # over the robot, so a target it reached stays visible
            size = max(
                6 * scale, 2 * max(4, int(self.params.width_m / 2 / grid.resolution_m * scale)) + 6
            )
            cv2.drawMarker(img, px(*self.last_target), (0, 170, 0), cv2.MARKER_SQUARE, size, 2)
        if return_mapping:
            return img, px, scale
        return img

    def close(self) -> None:
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window[0])
            self._window = None
        self.system = None


def _padded_to(cells: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """``cells`` (a map from before the grid grew on every side alike) padded with unknown
    cells to ``shape``, so it lines up with the grid now."""
    if cells.shape == tuple(shape):
        return cells
    py, px = (shape[0] - cells.shape[0]) // 2, (shape[1] - cells.shape[1]) // 2
    if py < 0 or px < 0:
        raise ValueError(f"a map of {cells.shape} is larger than the grid's {shape}")
    return np.pad(cells, ((py, py), (px, px)), constant_values=128)
