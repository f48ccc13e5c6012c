"""What every agent shares: reading the observation, SB3's ``predict``, per-episode memory.

An agent sees only the env's observation, ``{"map": (1, H, W) uint8, "pose": (3,) float32}``
(or a batch of them from a vector env), and knows the map's resolution and the robot's size
from its own arguments, not from the env. Actions are target points in the map frame
divided by the map's half extent (the env's action space).
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from reflex_gym.envs.wrappers import downsample_map, egocentric_map
from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.clearance import ObservedMap
from reflex_gym.mapping.frontiers import FrontierAnalysis, FrontierCluster, LazyFrontierClusters
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.mover import RETRACE_MOVES
from reflex_gym.robot import RobotParameters

__all__ = [
    "ARRIVED_M",
    "MapAgent",
    "MapView",
    "ModelLoadError",
    "check_positive",
    "dataclass_from_dict",
    "env_action",
    "episode_map",
    "near_any",
    "observed_reachability",
    "policy_map_images",
    "reachability_and_clusters",
    "remember_position",
    "set_non_negative",
    "update_blacklist",
]

T = TypeVar("T")


class ModelLoadError(ValueError):
    """A model file or its config could not be used; the message names the file and why."""


@dataclass(frozen=True)
class MapView:
    """One observation, with the geometry to turn cells into metres.

    Attributes:
        cells: (H, W) uint8 map, 0 occupied / 128 unknown / 255 free, row 0 the lowest y.
        x_m, y_m, heading_rad: the robot centre in the map frame.
        resolution_m: cell size.
    """

    cells: np.ndarray
    x_m: float
    y_m: float
    heading_rad: float
    resolution_m: float

    @property
    def half_extent_m(self) -> float:
        """Half the map's width in metres (the action scale)."""
        return self.cells.shape[1] * self.resolution_m / 2.0

    @property
    def frame(self) -> GridFrame:
        """Where the cells lie in the map frame: the map frame is at the grid's centre."""
        h, w = self.cells.shape
        return GridFrame.centred(h, w, self.resolution_m)

    @property
    def robot_xy(self) -> tuple[float, float]:
        """The robot centre in the map frame, metres."""
        return (self.x_m, self.y_m)

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell holding map-frame point ``(x_m, y_m)``."""
        return self.frame.cell_of(x_m, y_m)

    def centre_of(self, iy: float, ix: float) -> tuple[float, float]:
        """Map-frame ``(x_m, y_m)`` of the centre of cell ``(iy, ix)`` (or of arrays of them)."""
        return self.frame.centre_of(iy, ix)

    def action_for(self, x_m: float, y_m: float) -> np.ndarray:
        """The env action (float32, [-1, 1]^2) for target ``(x_m, y_m)``."""
        a = np.array([x_m, y_m], dtype=np.float64) / self.half_extent_m
        return np.clip(a, -1.0, 1.0).astype(np.float32)


def near_any(
    xy: tuple[float, float], points: Iterable[tuple[float, float]] | None, radius_m: float
) -> bool:
    """Is ``xy`` within ``radius_m`` (metres, inclusive) of one of ``points`` (the same
    frame, the map frame for the agents' blacklists and failed targets)? ``None``: no."""
    return any(math.dist(xy, p) <= radius_m for p in points or ())


#: a goal the robot got this close to is not chosen again: the frontier it was for is not
#: seen from there (the frontier agent's rule, and the learned agents'), metres
ARRIVED_M = 0.25


def update_blacklist(
    memory: dict[str, Any], here: tuple[float, float], arrived_m: float | None = None
) -> list:
    """Blacklist the previous goal when the robot did not move 5 cm towards anything since
    (or, with ``arrived_m``, when it got within that of the goal: the frontier it was for is
    not seen from there); returns the blacklist (``memory`` holds ``last_goal``,
    ``last_pose``, ``blacklist``)."""
    bl = memory.setdefault("blacklist", [])
    last, pose = memory.get("last_goal"), memory.get("last_pose")
    if last is None or pose is None:
        return bl
    stuck = math.hypot(here[0] - pose[0], here[1] - pose[1]) < 0.05
    arrived = arrived_m is not None and math.dist(here, last) <= arrived_m
    if stuck or arrived:
        bl.append(last)
    return bl


#: how many earlier positions an agent remembers for the way back
#: (:data:`reflex_gym.motion.mover.RETRACE_MOVES`: the robot system drives back along that
#: many of its moves)
CAME_FROM_KEPT = RETRACE_MOVES


def remember_position(memory: dict[str, Any], here: tuple[float, float]) -> list:
    """Where the robot stood at the previous decisions, newest first, without those within
    15 cm of ``here`` (the ``came_from`` of :class:`~reflex_gym.motion.paths.DriveCheck`:
    places the robot system can drive back to the way it came); records ``here``."""
    prev = memory.get("came_from", [])
    came = [p for p in prev if math.dist(p, here) > 0.15]
    memory["came_from"] = [here, *(p for p in prev if math.dist(p, here) > 0.02)][:CAME_FROM_KEPT]
    return came


def reachability_and_clusters(
    view: MapView,
    params: RobotParameters,
    analysis: FrontierAnalysis | None = None,
    observed: ObservedMap | None = None,
) -> tuple[Reachability, Sequence[FrontierCluster] | LazyFrontierClusters | None]:
    """``(reach, clusters)`` of an observation: its
    :class:`~reflex_gym.mapping.reachability.Reachability` (specks filled), and its frontier
    clusters (:func:`~reflex_gym.mapping.frontiers.frontier_clusters` with the default
    thresholds, no ground distances) when ``analysis`` (the env's of the same map) holds
    for it (:meth:`~reflex_gym.mapping.frontiers.FrontierAnalysis.usable_for`): then its
    reachability moved to the observation's pose and its clusters, the same answers
    without computing them again; else ``(Reachability(...), None)``, from ``observed``
    when given (:func:`observed_reachability`)."""
    if analysis is not None and analysis.usable_for(view.frame, view.robot_xy, params):
        return analysis.reach.at(view.robot_xy), analysis.clusters
    return observed_reachability(view, params, observed), None


def observed_reachability(
    view: MapView, params: RobotParameters, observed: ObservedMap | None = None
) -> Reachability:
    """``Reachability(view.cells, view.frame, view.robot_xy, params, fill_specks=True)``:
    what the robot can reach on an observation's map. ``observed``: the episode's
    :class:`~reflex_gym.mapping.clearance.ObservedMap` (kept in the agent's memory:
    :func:`episode_map`), which follows the map from the last decision to this one and
    computes the clearance, the filled specks and the known window again only round the
    cells that changed: the same cells and clearances (to a float32's last bit), so the
    same reachable cells."""
    if observed is None:
        return Reachability(view.cells, view.frame, view.robot_xy, params, fill_specks=True)
    observed.update(view.cells, view.resolution_m)
    return Reachability(
        view.cells,
        view.frame,
        view.robot_xy,
        params,
        fill_specks=True,
        clearance_m=observed.clearance(),
        window=observed.known_window(3),
        filled_cells=observed.filled(),
    )


def episode_map(memory: dict[str, Any]) -> ObservedMap:
    """The :class:`~reflex_gym.mapping.clearance.ObservedMap` of an episode's memory (made
    on first use): an agent's decisions follow the observed map with it."""
    m = memory.get("observed_map")
    if m is None:
        m = memory["observed_map"] = ObservedMap()
    return m


def check_positive(obj: object, *names: str) -> None:
    """``ValueError`` naming the first of the attributes ``names`` of ``obj`` that is not
    finite and > 0 (the policy interfaces' metre and cell-size fields)."""
    for name in names:
        v = getattr(obj, name)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be > 0, got {v!r}")


def dataclass_from_dict(cls: type[T], d: dict[str, Any], where: str) -> T:
    """``cls(**d)`` for a config dataclass; unknown keys are refused with their names."""
    known = set(cls.__dataclass_fields__)  # type: ignore[attr-defined]
    bad = sorted(set(d) - known)
    if bad:
        raise ValueError(f"{where}: unknown key(s) {bad}; known: {sorted(known)}")
    return cls(**d)


def policy_map_images(
    obs: dict[str, np.ndarray], size: int, extent_m: float, resolution_m: float, whole_map: bool
) -> np.ndarray:
    """``(C, size, size)`` uint8 map images a policy sees: the egocentric window of
    ``extent_m`` (robot at the centre facing up) and, with ``whole_map``, the whole map
    downsampled (north up)."""
    maps = [egocentric_map(obs["map"], obs["pose"], size, extent_m, resolution_m)]
    if whole_map:
        maps.append(downsample_map(obs["map"], size))
    return np.concatenate(maps, axis=0)


def env_action(
    obs: dict[str, np.ndarray], target_xy: tuple[float, float], resolution_m: float
) -> np.ndarray:
    """The env's action for a map-frame target, given the env's observation
    (:meth:`MapView.action_for`)."""
    return MapView(obs["map"][0], 0.0, 0.0, 0.0, resolution_m).action_for(*target_xy)


def set_non_negative(obj: object, **values: float) -> None:
    """Set each value as an attribute of ``obj`` after checking it is finite and >= 0
    (``ValueError`` naming the argument otherwise)."""
    for name, v in values.items():
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        setattr(obj, name, float(v))


class MapAgent:
    """Base of the scripted agents: SB3's ``predict`` over single or batched observations.

    Subclasses implement :meth:`decide` (one observation, one episode's memory dict) and may
    override :meth:`new_memory`. Memory is kept per vector-env index and cleared when
    ``episode_start`` says an episode began (SB3's ``evaluate_policy`` passes it).

    Args:
        map_resolution_m: the env's cell size (the default env: 5 cm).
        params: the robot (its radius decides which targets the env accepts).
    """

    def __init__(
        self, map_resolution_m: float = 0.05, params: RobotParameters | None = None
    ) -> None:
        if not (math.isfinite(map_resolution_m) and map_resolution_m > 0):
            raise ValueError(f"map_resolution_m must be > 0, got {map_resolution_m!r}")
        self.map_resolution_m = float(map_resolution_m)
        self.params = params or RobotParameters()
        self._memories: list[dict[str, Any]] = []
        #: wall-clock seconds of each decision (planner time), newest last
        self.decision_times_s: list[float] = []
        #: what the last decision chose and why (for step tables), per env index
        self.last_explanations: list[dict[str, Any]] = []

    # -- to override --------------------------------------------------------------------------
    def new_memory(self) -> dict[str, Any]:
        """Fresh per-episode memory."""
        return {}

    def decide(self, view: MapView, memory: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        """The action for one observation, and an explanation dict."""
        raise NotImplementedError

    # -- SB3 interface --------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget every episode's memory."""
        self._memories = []

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """SB3's signature: ``(actions, None)``; actions (2,) for one observation, (n, 2) for
        a batch (a vector env's), float32 in [-1, 1]."""
        maps = np.asarray(observation["map"])
        poses = np.asarray(observation["pose"], dtype=np.float64)
        single = maps.ndim == 3
        if single:
            maps, poses = maps[None], poses[None]
        if maps.ndim != 4 or maps.shape[1] != 1 or poses.shape != (maps.shape[0], 3):
            raise ValueError(
                f"observation must hold map (1, H, W) and pose (3,) (or batches of them), got "
                f"map {np.shape(observation['map'])} and pose {np.shape(observation['pose'])}"
            )
        if not np.isfinite(poses).all():
            raise ValueError(f"observation pose must be finite, got {observation['pose']!r}")
        n = maps.shape[0]
        while len(self._memories) < n:
            self._memories.append(self.new_memory())
            self.last_explanations.append({})
        starts = np.zeros(n, bool) if episode_start is None else np.asarray(episode_start, bool)
        actions = np.empty((n, 2), np.float32)
        for i in range(n):
            if starts.reshape(-1)[i] if starts.size == n else bool(starts):
                self._memories[i] = self.new_memory()
            view = MapView(
                maps[i, 0],
                float(poses[i, 0]),
                float(poses[i, 1]),
                float(poses[i, 2]),
                self.map_resolution_m,
            )
            t = time.perf_counter()
            actions[i], self.last_explanations[i] = self.decide(view, self._memories[i])
            self.decision_times_s.append(time.perf_counter() - t)
        return (actions[0] if single else actions), None
