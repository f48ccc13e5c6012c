"""A policy that chooses among frontier candidates: the observation and action of a learned
explorer that picks *which* frontier to visit, with what each choice costs this robot.

The nearest-frontier baseline ignores what this robot pays for: a rear-steered base turns
by K-turns, every move makes two 5 s stops, and frontiers differ in what they will reveal.
:class:`CandidateInterface` gives a policy those facts per candidate and lets it choose:

* **Candidates**: the goals of the frontier clusters (:func:`reflex_gym.mapping.frontiers.
  frontier_clusters`: reachable cells with room for the body, the definition the env ends
  episodes by), not blacklisted (a goal that did not move the robot, or where it already
  stopped, as the frontier agent), with a finite ground distance, the ``k`` nearest along
  the ground (``order="distance"``) or the ``k`` cheapest by the frontier baseline's cost
  (``order="cost"``); those the robot system cannot drive to (:class:`~reflex_gym.motion.paths.
  DriveCheck`, counting the way back along where the robot stood at its last decisions, as
  the frontier agent does) are masked out.
* **Features** per candidate (``k x 6``, in -1..1; zeros for an empty slot): ground distance
  / 20 m, the heading change to face it (cos, sin; a turn costs K-turns), the cluster's size
  / 5 m, the predicted information gain (unknown cells seen from the goal by casting 72 rays
  over the current map to ``gain_range_m``, over the most a view could see), and a flag
  (``nearest``): the first candidate, or with ``order="cost"`` the first the robot can
  drive to, which is the frontier baseline's own choice, so a policy can start from it.
* **Observation**: ``candidates`` (k x 6 float32), ``action_mask`` (k, uint8: 1 where the
  choice is valid), ``pose`` (``[x, y, cos, sin]``) and, with ``global_map``, ``map``: the
  egocentric window and the whole map downsampled (as :class:`~reflex_gym.agents.learned.
  PolicyInterface`).
* **Action**: ``Discrete(k)``, the index of a candidate; for sb3-contrib's MaskablePPO the
  mask comes from :meth:`action_mask`. A masked or empty choice falls back to the first
  valid candidate; with none, the robot stays.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numba
import numpy as np
from gymnasium import spaces

from reflex_gym.agents.base import (
    ARRIVED_M,
    MapView,
    check_positive,
    dataclass_from_dict,
    env_action,
    episode_map,
    near_any,
    policy_map_images,
    reachability_and_clusters,
    remember_position,
    update_blacklist,
)
from reflex_gym.agents.frontier import DISTANCE_WEIGHT, GAIN_WEIGHT
from reflex_gym.envs.wrappers import normalize_pose
from reflex_gym.mapping.clearance import ObservedMap
from reflex_gym.mapping.frontiers import (
    DEFAULT_APPROACH_M,
    DEFAULT_MIN_CLUSTER_M,
    FrontierAnalysis,
    FrontierCluster,
    LazyFrontierClusters,
    cheapest_goals,
    cost_bounds,
)
from reflex_gym.mapping.occupancy import OCCUPIED, UNKNOWN
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = [
    "CANDIDATE_FEATURES",
    "CANDIDATE_ORDERS",
    "Candidate",
    "CandidateInterface",
    "information_gain",
]

#: how the candidates are chosen and ordered (:class:`CandidateInterface`'s ``order``)
CANDIDATE_ORDERS = ("distance", "cost")
#: the features of a candidate, in order
CANDIDATE_FEATURES = ("ground_distance", "turn_cos", "turn_sin", "size", "gain", "nearest")
#: ground distances and cluster sizes are scaled by these, metres
DISTANCE_SCALE_M = 20.0
SIZE_SCALE_M = 5.0
#: rays cast from a candidate to predict what it reveals
GAIN_RAYS = 72
#: goals this close to one that did not move the robot, or where it stopped, are skipped
BLACKLIST_RADIUS_M = 0.5


@numba.njit(cache=True, nogil=True)
def _gain_kernel(cells, gy, gx, n_rays, max_cells):
    """Unknown cells met by ``n_rays`` rays from cell (gy, gx) before an occupied cell, the
    map's edge or ``max_cells`` steps; each ray counts its own cells."""
    h, w = cells.shape
    total = 0
    for k in range(n_rays):
        a = 2.0 * math.pi * k / n_rays
        dx, dy = math.cos(a), math.sin(a)
        x, y = gx + 0.5, gy + 0.5
        for _ in range(max_cells):
            x += dx
            y += dy
            ix, iy = int(math.floor(x)), int(math.floor(y))
            if ix < 0 or iy < 0 or ix >= w or iy >= h:
                break
            v = cells[iy, ix]
            if v == OCCUPIED:
                break
            if v == UNKNOWN:
                total += 1
    return total


def information_gain(
    cells: np.ndarray, cell: tuple[int, int], range_cells: int, n_rays: int = GAIN_RAYS
) -> float:
    """Share (0..1) of the cells ``n_rays`` rays from ``cell`` would cross within
    ``range_cells`` that are unknown on the map ``cells`` (three values): what a scan from
    there is expected to reveal, walls stopping the rays."""
    if range_cells <= 0:
        raise ValueError(f"range_cells must be > 0, got {range_cells}")
    n = _gain_kernel(cells, int(cell[0]), int(cell[1]), int(n_rays), int(range_cells))
    return n / float(n_rays * range_cells)


@dataclass(frozen=True)
class Candidate:
    """One choice (module docstring); points in the map frame, metres."""

    goal_xy: tuple[float, float]
    ground_m: float
    turn_rad: float
    size_m: float
    gain: float
    drivable: bool


@dataclass(frozen=True)
class CandidateInterface:
    """How a candidate-choosing policy sees the env and acts on it (module docstring).

    Attributes:
        k: candidates offered per decision.
        size: side of the map images, pixels.
        extent_m: side of the egocentric window, metres.
        global_map: add the map images (egocentric and downsampled whole map).
        gain_range_m: how far the gain's rays reach, metres.
        map_resolution_m: the env's cell size.
        order: ``"distance"``: the ``k`` nearest along the ground, the first flagged
            (``nearest``); ``"cost"``: the ``k`` cheapest by the frontier baseline's cost
            (:data:`~reflex_gym.agents.frontier.DISTANCE_WEIGHT` x ground distance -
            :data:`~reflex_gym.agents.frontier.GAIN_WEIGHT` x cluster size), the first the
            robot can drive to flagged: the baseline's own choice, so a policy can start
            from it (choosing the nearest candidate was 11 % longer to 95 % than the
            baseline on the buildings; choosing by this cost, level with it). A config
            without the key is ``"distance"``, as models saved before it read.
    """

    k: int = 8
    size: int = 64
    extent_m: float = 16.0
    global_map: bool = True
    gain_range_m: float = 8.0
    map_resolution_m: float = 0.05
    kind: str = "candidates"
    order: str = "distance"

    def __post_init__(self) -> None:
        if self.kind != "candidates":
            raise ValueError(f"kind must be 'candidates', got {self.kind!r}")
        if self.order not in CANDIDATE_ORDERS:
            raise ValueError(f"order must be one of {CANDIDATE_ORDERS}, got {self.order!r}")
        if self.k < 1:
            raise ValueError(f"k must be >= 1, got {self.k}")
        if self.global_map and self.size < 36:
            raise ValueError(f"size must be >= 36 for SB3's CNN, got {self.size}")
        check_positive(self, "extent_m", "gain_range_m", "map_resolution_m")

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "interface") -> CandidateInterface:
        """From a config mapping; unknown keys are refused with their name."""
        return dataclass_from_dict(cls, d, where)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def observation_space(self) -> spaces.Dict:
        """The policy's observation space (gymnasium)."""
        parts: dict[str, spaces.Space] = {
            "candidates": spaces.Box(-1.0, 1.0, (self.k, len(CANDIDATE_FEATURES)), np.float32),
            "action_mask": spaces.Box(0, 1, (self.k,), np.uint8),
            "pose": spaces.Box(-1.0, 1.0, (4,), np.float32),
        }
        if self.global_map:
            parts["map"] = spaces.Box(0, 255, (2, self.size, self.size), np.uint8)
        return spaces.Dict(parts)

    def action_space(self) -> spaces.Discrete:
        return spaces.Discrete(self.k)

    # -- the candidates ------------------------------------------------------------------------
    def candidates(
        self,
        obs: dict[str, np.ndarray],
        params: RobotParameters,
        avoid: list[tuple[float, float]] | None = None,
        analysis: FrontierAnalysis | None = None,
        came_from: list[tuple[float, float]] | None = None,
        observed: ObservedMap | None = None,
    ) -> list[Candidate]:
        """The ``k`` nearest frontier goals along the ground (module docstring).
        ``analysis``: the env's of the same map, used when it holds for ``obs`` (the
        training wrapper passes it; :func:`~reflex_gym.agents.base.reachability_and_clusters`):
        the same candidates. ``came_from``: where the robot stood at its last decisions
        (:func:`~reflex_gym.agents.base.remember_position`); when the robot can drive to none
        of the candidates from where it stands, those it reaches by driving back that way
        first are drivable (the frontier agent's rule). ``observed``: the episode's
        (:func:`~reflex_gym.agents.base.episode_map`): the same candidates, sooner."""
        x, y, th = (float(v) for v in obs["pose"])
        view = MapView(obs["map"][0], x, y, th, self.map_resolution_m)
        reach, found = reachability_and_clusters(view, params, analysis, observed)
        if found is None:
            found = LazyFrontierClusters(
                reach, min_cluster_m=DEFAULT_MIN_CLUSTER_M, approach_m=DEFAULT_APPROACH_M
            )
        # the k cheapest along the ground, goals found and the ground search grown only as
        # far as they need (the same k as every distance known first)
        dw, gw = (DISTANCE_WEIGHT, GAIN_WEIGHT) if self.order == "cost" else (1.0, 0.0)
        bounds = (
            cost_bounds(reach, found, dw, gw) if isinstance(found, LazyFrontierClusters) else None
        )

        def allowed(c: FrontierCluster) -> bool:
            return not near_any(c.goal_xy, avoid, BLACKLIST_RADIUS_M)  # type: ignore[arg-type]

        ranked = list(cheapest_goals(reach, found, self.k, dw, gw, allowed, bounds))
        clusters = [c for _, _, c in ranked]
        distances_m = [d for _, d, _ in ranked]
        drive = DriveCheck.from_reachability(reach, SpaceNeeds.of(params), th)
        drivable = [bool(drive(c.goal_xy)) for c in clusters]
        if came_from and not any(drivable):
            # only then the way back, as the frontier agent: a check from each earlier place
            # is a route search, and asked for every candidate of every decision they took
            # 70 ms p50 and 890 ms p95 on the buildings
            back = drive.with_came_from(came_from)
            drivable = [bool(back(c.goal_xy)) for c in clusters]
        range_cells = max(int(round(self.gain_range_m / self.map_resolution_m)), 1)
        out = []
        for c, d, ok in zip(clusters, distances_m, drivable, strict=True):
            gx, gy = c.goal_xy
            turn = math.remainder(math.atan2(gy - y, gx - x) - th, 2 * math.pi)
            out.append(
                Candidate(
                    c.goal_xy,
                    d,
                    turn,
                    c.size_m,
                    information_gain(view.cells, view.frame.cell_of(gx, gy), range_cells),
                    ok,
                )
            )
        return out

    def look(
        self,
        obs: dict[str, np.ndarray],
        params: RobotParameters,
        memory: dict[str, Any],
        analysis: FrontierAnalysis | None = None,
    ) -> tuple[list[Candidate], dict[str, np.ndarray]]:
        """The candidates of an env observation and the policy's observation of them; the
        previous goal (``memory["last_goal"]``, from ``memory["last_pose"]``) is blacklisted
        first when it did not move the robot or the robot got to it; where the robot stood
        at the earlier decisions (``memory["came_from"]``) makes goals it reaches by driving
        back that way drivable. ``analysis``: see :meth:`candidates`."""
        x, y = (float(v) for v in obs["pose"][:2])
        avoid = update_blacklist(memory, (x, y), arrived_m=ARRIVED_M)
        came_from = remember_position(memory, (x, y))
        cands = self.candidates(
            obs, params, avoid, analysis, came_from, observed=episode_map(memory)
        )
        return cands, self.observe(obs, cands)

    def observe(self, obs: dict[str, np.ndarray], cands: list[Candidate]) -> dict[str, np.ndarray]:
        """Env observation and its candidates -> policy observation."""
        feats = np.zeros((self.k, len(CANDIDATE_FEATURES)), np.float32)
        mask = np.zeros(self.k, np.uint8)
        flagged = 0
        if self.order == "cost":  # the baseline's choice: the cheapest it can drive to
            flagged = next((i for i, c in enumerate(cands[: self.k]) if c.drivable), -1)
        for i, c in enumerate(cands[: self.k]):
            feats[i] = (
                min(c.ground_m / DISTANCE_SCALE_M, 1.0),
                math.cos(c.turn_rad),
                math.sin(c.turn_rad),
                min(c.size_m / SIZE_SCALE_M, 1.0),
                min(c.gain, 1.0),
                1.0 if i == flagged else 0.0,
            )
            mask[i] = 1 if c.drivable else 0
        half = obs["map"].shape[2] * self.map_resolution_m / 2.0
        out = {"candidates": feats, "action_mask": mask, "pose": normalize_pose(obs["pose"], half)}
        if self.global_map:
            out["map"] = policy_map_images(
                obs, self.size, self.extent_m, self.map_resolution_m, whole_map=True
            )
        return out

    @staticmethod
    def action_mask(policy_obs: dict[str, np.ndarray]) -> np.ndarray:
        """The valid choices (bool, k) of a policy observation; all True when none is valid
        (MaskablePPO needs one; the choice then stays)."""
        mask = policy_obs["action_mask"].astype(bool)
        return mask if mask.any() else np.ones_like(mask)

    def env_action(self, obs: dict[str, np.ndarray], target_xy: tuple[float, float]) -> np.ndarray:
        """The env's action for a map-frame target."""
        return env_action(obs, target_xy, self.map_resolution_m)

    def target(
        self, obs: dict[str, np.ndarray], cands: list[Candidate], action: Any
    ) -> tuple[tuple[float, float], str]:
        """Policy action (an index) -> ``(target_xy, how)`` in the map frame."""
        a = np.asarray(action).reshape(-1)
        if a.size != 1 or not np.isfinite(a.astype(float)).all():
            raise ValueError(f"policy action must be one index, got {action!r}")
        i = int(a[0])
        if not 0 <= i < self.k:
            raise ValueError(f"policy action {i} is not in 0..{self.k - 1}")
        valid = [j for j, c in enumerate(cands) if c.drivable]
        if i < len(cands) and cands[i].drivable:
            return cands[i].goal_xy, f"candidate {i}"
        if valid:
            return cands[valid[0]].goal_xy, f"candidate {i} not valid: candidate {valid[0]}"
        x, y = (float(v) for v in obs["pose"][:2])
        return (x, y), "no candidate: stay"
