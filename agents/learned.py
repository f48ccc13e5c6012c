"""Learned explorers: the interface between the env and a policy network, and loading one.

A learned policy does not see the env's raw observation nor name the env's raw action; a
:class:`PolicyInterface`, saved in the model's ``config.yaml``, translates both ways, from
the observation alone (so the same policy runs in simulation and on the robot):

* **Observation**: ``map`` is ``(C, size, size)`` uint8: the egocentric window
  (``extent_m`` around the robot, robot facing up) and, with ``global_map``, the whole map
  downsampled (north up); ``pose`` is ``[x / half_extent, y / half_extent, cos, sin]``.
* **Action**: ``Box(-1, 1, (2,))``, a point relative to the robot: ``a[0] * range_m`` ahead,
  ``a[1] * range_m`` to the left. With ``snap="frontier"`` the point is moved to the nearest
  goal of the frontier clusters (:class:`agents.NearestFrontierAgent`'s goals: reachable,
  with room for the body), so every action is a move the env accepts and the policy learns
  *which* frontier to visit; ``snap="frontier-geodesic"``: the goal minimising the distance
  to the point plus the ground distance from the robot (action 0 is then the nearest
  frontier along the ground); ``snap="reachable"``: the nearest reachable cell;
  ``snap="none"``: the point as it is. A goal whose step did not move the robot is not
  snapped to again in the episode (the frontier agent's blacklist).

:func:`load_learned_agent` reads a model folder (``best_model.zip`` or ``model.zip`` with
``config.yaml``), a model ``.zip`` with ``config.yaml`` beside it or one folder up (a run's
checkpoints), an RLlib run folder (``config.yaml`` with ``engine: rllib`` and
``checkpoint/``: :mod:`reflex_gym.agents.rllib_policy`), or ``"learned"`` (the policy
shipped in ``agents/data/learned/``). Needs the ``train`` extra (SB3, CPU torch), or the
``rllib`` extra for an RLlib run. It runs the policy on one torch thread
(:data:`POLICY_THREADS`).
"""

from __future__ import annotations

import itertools
import math
import zipfile
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from gymnasium import spaces

from reflex_gym.agents.base import (
    ARRIVED_M,
    MapAgent,
    MapView,
    ModelLoadError,
    check_positive,
    dataclass_from_dict,
    env_action,
    episode_map,
    near_any,
    policy_map_images,
    reachability_and_clusters,
    update_blacklist,
)
from reflex_gym.agents.candidates import CandidateInterface
from reflex_gym.agents.rllib_policy import load_rllib_policy
from reflex_gym.envs.wrappers import normalize_pose
from reflex_gym.mapping.clearance import ObservedMap
from reflex_gym.mapping.frontiers import (
    DEFAULT_APPROACH_M,
    DEFAULT_MIN_CLUSTER_M,
    FrontierAnalysis,
    FrontierCluster,
    LazyFrontierClusters,
    frontier_clusters,
    goals_nearest,
    with_ground_distances,
)
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = [
    "POLICY_THREADS",
    "LearnedAgent",
    "ModelLoadError",
    "PolicyInterface",
    "interface_from_dict",
    "load_learned_agent",
]

SNAP_MODES = ("frontier", "frontier-geodesic", "reachable", "none")
#: frontier goals this close to one that did not move the robot are skipped (as explore_lite)
BLACKLIST_RADIUS_M = 0.5
#: frontier goals checked, nearest the policy's point first, for a way the robot can drive
MAX_DRIVE_CHECKS = 8
#: when the robot can drive to none of those, this many more are checked, the next nearest
#: first, before the nearest is sent anyway
MAX_FURTHER_DRIVE_CHECKS = 24


@dataclass(frozen=True)
class PolicyInterface:
    """How a policy network sees the env and acts on it (module docstring).

    Attributes:
        size: side of the map images, pixels (>= 36 for SB3's CNN).
        extent_m: side of the egocentric window, metres.
        global_map: add the downsampled whole map as a second channel.
        range_m: the action's scale (metres for ``|a| = 1``).
        snap: ``"frontier"``, ``"reachable"`` or ``"none"``.
        map_resolution_m: the env's cell size.
    """

    size: int = 64
    extent_m: float = 16.0
    global_map: bool = True
    range_m: float = 8.0
    snap: str = "frontier"
    map_resolution_m: float = 0.05

    def __post_init__(self) -> None:
        if self.size < 36:
            raise ValueError(f"size must be >= 36 for SB3's CNN, got {self.size}")
        if self.snap not in SNAP_MODES:
            raise ValueError(f"snap must be one of {SNAP_MODES}, got {self.snap!r}")
        check_positive(self, "extent_m", "range_m", "map_resolution_m")

    @classmethod
    def from_dict(cls, d: dict[str, Any], where: str = "interface") -> PolicyInterface:
        """From a config mapping; unknown keys are refused with their name."""
        return dataclass_from_dict(cls, d, where)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def channels(self) -> int:
        return 2 if self.global_map else 1

    def observation_space(self):
        """The policy's observation space (gymnasium)."""
        return spaces.Dict(
            {
                "map": spaces.Box(0, 255, (self.channels, self.size, self.size), np.uint8),
                "pose": spaces.Box(-1.0, 1.0, (4,), np.float32),
            }
        )

    def observe(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Env observation -> policy observation."""
        maps = policy_map_images(
            obs, self.size, self.extent_m, self.map_resolution_m, self.global_map
        )
        half = obs["map"].shape[2] * self.map_resolution_m / 2.0
        return {"map": maps, "pose": normalize_pose(obs["pose"], half)}

    def target(
        self,
        obs: dict[str, np.ndarray],
        action: np.ndarray,
        params: RobotParameters,
        avoid: list[tuple[float, float]] | None = None,
        analysis: FrontierAnalysis | None = None,
        observed: ObservedMap | None = None,
    ) -> tuple[tuple[float, float], tuple[float, float], str]:
        """Policy action -> ``(target_xy, wanted_xy, how)`` in the map frame. Frontier goals
        within ``BLACKLIST_RADIUS_M`` of a point in ``avoid`` (goals that did not move the
        robot) are not snapped to. ``analysis``: the env's of the same map
        (:meth:`~reflex_gym.envs.explore.ExploreEnv.frontier_analysis`, which the training
        wrapper passes), used when it holds for ``obs`` instead of computing it again:
        the same target. ``observed``: the episode's
        (:func:`~reflex_gym.agents.base.episode_map`), which follows the map from
        decision to decision: the same target, sooner."""
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (2,) or not np.isfinite(a).all():
            raise ValueError(f"policy action must be 2 finite numbers, got {action!r}")
        a = np.clip(a, -1.0, 1.0)
        x, y, th = (float(v) for v in obs["pose"])
        fwd, left = a * self.range_m
        wanted = (
            x + fwd * math.cos(th) - left * math.sin(th),
            y + fwd * math.sin(th) + left * math.cos(th),
        )
        if self.snap == "none":
            return wanted, wanted, "as named"
        view = MapView(obs["map"][0], x, y, th, self.map_resolution_m)
        reach, found = reachability_and_clusters(view, params, analysis, observed)

        def allowed(c: FrontierCluster) -> bool:
            # not by a goal that did not move the robot
            return not near_any(c.goal_xy, avoid, BLACKLIST_RADIUS_M)  # type: ignore[arg-type]

        nearest: list[FrontierCluster] = []  # the goals to snap to, best first
        if self.snap == "frontier":
            # the goal nearest the named point that the robot system can drive to (turning
            # where it has room), among the nearest few, then the next few; else the
            # nearest. Goals are found only for the clusters that can be among them (most of
            # a big floor's are far)
            if found is None:
                found = LazyFrontierClusters(
                    reach, min_cluster_m=DEFAULT_MIN_CLUSTER_M, approach_m=DEFAULT_APPROACH_M
                )
            ranked = goals_nearest(found, wanted, allowed)
            nearest = list(itertools.islice(ranked, MAX_DRIVE_CHECKS))
            further = itertools.islice(ranked, MAX_FURTHER_DRIVE_CHECKS)
        elif self.snap == "frontier-geodesic":
            if found is None:
                found = frontier_clusters(
                    reach,
                    min_cluster_m=DEFAULT_MIN_CLUSTER_M,
                    approach_m=DEFAULT_APPROACH_M,
                    ground_distance=True,
                )
            else:
                found = with_ground_distances(reach, found)
            clusters = [
                c
                # the frontier baseline's clusters; their goals are cells the robot reaches
                # (Reachability.reachable)
                for c in found
                if c.goal_xy is not None and math.isfinite(c.distance_m) and allowed(c)
            ]
            # the goal nearest the named point plus its ground distance from the robot, so
            # action 0 is the nearest frontier by path
            d = [
                math.hypot(c.goal_xy[0] - wanted[0], c.goal_xy[1] - wanted[1]) + c.distance_m
                for c in clusters
            ]
            order = np.argsort(d, kind="stable")
            nearest = [clusters[int(k)] for k in order[:MAX_DRIVE_CHECKS]]
            further = (
                clusters[int(k)]
                for k in order[MAX_DRIVE_CHECKS : MAX_DRIVE_CHECKS + MAX_FURTHER_DRIVE_CHECKS]
            )
        if nearest:
            # the first of them the robot system can drive to (turning where it has room)
            drive = DriveCheck.from_reachability(reach, SpaceNeeds.of(params), th)
            for c in nearest:
                if drive(c.goal_xy):
                    return c.goal_xy, wanted, "snapped to a frontier goal"
            # none of them: the next nearest (sending the robot to one it cannot drive to
            # costs a step, or a long drive that ends short of it and leaves it in a corner)
            for c in further:
                if drive(c.goal_xy):
                    return c.goal_xy, wanted, "snapped to a frontier goal"
            return nearest[0].goal_xy, wanted, "snapped to a frontier goal"
        t = reach.nearest_target(*wanted, within_m=math.inf)
        if t is None:
            return (x, y), wanted, "nowhere reachable: stay"
        return t, wanted, "snapped to the nearest reachable cell"

    def env_action(self, obs: dict[str, np.ndarray], target_xy: tuple[float, float]) -> np.ndarray:
        """The env's action for a map-frame target."""
        return env_action(obs, target_xy, self.map_resolution_m)


class LearnedAgent(MapAgent):
    """A trained SB3 model behind a :class:`PolicyInterface`; SB3's ``predict`` on the env's
    own observations.

    Args:
        model: anything with SB3's ``predict`` on the interface's observations.
        interface: how the model sees and acts.
        params: the robot.
        source: where the model came from (for messages).
    """

    def __init__(
        self,
        model: Any,
        interface: PolicyInterface,
        params: RobotParameters | None = None,
        source: str = "",
    ) -> None:
        super().__init__(interface.map_resolution_m, params)
        self.model = model
        self.interface = interface
        self.source = source

    def decide(self, view: MapView, memory: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        obs = {
            "map": view.cells[None],
            "pose": np.array([view.x_m, view.y_m, view.heading_rad], np.float32),
        }
        if isinstance(self.interface, CandidateInterface):
            return self._choose(obs, view, memory)
        policy_action, _ = self.model.predict(self.interface.observe(obs), deterministic=True)
        here = (view.x_m, view.y_m)
        # a goal the robot got to is not snapped to again (the frontier agent's rule, and the
        # candidates'): the frontier it was for is not seen from there
        avoid = update_blacklist(memory, here, arrived_m=ARRIVED_M)
        target, wanted, how = self.interface.target(
            obs, policy_action, self.params, avoid, observed=episode_map(memory)
        )
        memory["last_goal"], memory["last_pose"] = target, here
        return self.interface.env_action(obs, target), {
            "target_xy": target,
            "policy_point_xy": wanted,
            "how": how,
        }

    def _choose(
        self, obs: dict[str, np.ndarray], view: MapView, memory: dict[str, Any]
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """A candidate-choosing policy's decision (:mod:`reflex_gym.agents.candidates`)."""
        here = (view.x_m, view.y_m)
        cands, policy_obs = self.interface.look(obs, self.params, memory)
        mask = self.interface.action_mask(policy_obs)
        action, _ = self.model.predict(policy_obs, deterministic=True, action_masks=mask)
        target, how = self.interface.target(obs, cands, action)
        memory["last_goal"], memory["last_pose"] = target, here
        return view.action_for(*target), {"target_xy": target, "how": how, "candidates": len(cands)}


def shipped_model_dir() -> Path:
    """The folder of the policy shipped with the package (``--agent learned``)."""
    return Path(str(resources.files("reflex_gym.agents") / "data" / "learned"))


def _find_files(path: Path) -> tuple[Path, Path]:
    if path.is_dir():
        for name in ("best_model.zip", "model.zip"):
            if (path / name).is_file():
                return path / name, path / "config.yaml"
        raise ModelLoadError(f"model folder {path}: holds neither best_model.zip nor model.zip")
    if path.is_file():
        # beside the model, or one folder up (a run's checkpoints/ folder)
        for folder in (path.parent, path.parent.parent):
            if (folder / "config.yaml").is_file():
                return path, folder / "config.yaml"
        return path, path.parent / "config.yaml"
    raise ModelLoadError(f"model {path}: no such file or folder")


def _read_config(config_path: Path) -> tuple[dict[str, Any], PolicyInterface | CandidateInterface]:
    try:
        config = yaml.safe_load(config_path.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        raise ModelLoadError(f"{config_path}: not valid YAML: {exc}") from exc
    if not isinstance(config, dict) or "algo" not in config or "interface" not in config:
        raise ModelLoadError(f"{config_path}: needs the keys 'algo' and 'interface'")
    try:
        interface = interface_from_dict(config["interface"], f"{config_path}: interface")
    except (TypeError, ValueError) as exc:
        raise ModelLoadError(str(exc)) from exc
    return config, interface


def interface_from_dict(
    d: dict[str, Any], where: str = "interface"
) -> PolicyInterface | CandidateInterface:
    """A policy interface from its config mapping: a :class:`CandidateInterface` when
    ``kind: candidates``, else a :class:`PolicyInterface`."""
    if not isinstance(d, dict):
        raise ValueError(f"{where}: must be a mapping, got {type(d).__name__}")
    if d.get("kind") == "candidates":
        return CandidateInterface.from_dict(d, where)
    return PolicyInterface.from_dict(d, where)


def _load_rllib_run(path: Path, params: RobotParameters | None) -> LearnedAgent:
    """A run folder of ``reflex train --engine rllib`` (:mod:`reflex_gym.agents.rllib_policy`)."""
    config, interface = _read_config(path / "config.yaml")
    if config.get("engine") != "rllib":
        raise ModelLoadError(
            f"{path / 'config.yaml'}: a checkpoint/ folder beside it, but engine is "
            f"{config.get('engine')!r}, not 'rllib'"
        )
    policy = load_rllib_policy(path)
    return LearnedAgent(policy, interface, params, source=policy.source)


#: the threads torch runs a loaded policy with (:func:`load_learned_agent`)
POLICY_THREADS = 1


def load_learned_agent(
    spec: str | Path,
    params: RobotParameters | None = None,
    torch_threads: int | None = POLICY_THREADS,
) -> LearnedAgent:
    """A :class:`LearnedAgent` from a saved model (module docstring for what ``spec`` may be).

    ``torch_threads``: set torch's thread count (process-wide) to this, or ``None`` to leave
    it. One thread by default: the policy is a small network (about 1 ms a decision on one
    core), and with two threads on a 2-core machine every forward pass waits for the other
    core; when anything else ran there (a second process) the learned agent's decision
    took 96-108 ms p95 against 38-39 ms with one thread on the maps of the latency
    benchmark."""
    if torch_threads is not None and torch_threads < 1:
        raise ValueError(f"torch_threads must be >= 1 or None, got {torch_threads!r}")
    path = shipped_model_dir() if str(spec) == "learned" else Path(spec)
    if path.is_dir() and (path / "config.yaml").is_file() and (path / "checkpoint").is_dir():
        agent = _load_rllib_run(path, params)
        _set_torch_threads(torch_threads)
        return agent
    model_path, config_path = _find_files(path)
    if not zipfile.is_zipfile(model_path):
        raise ModelLoadError(f"model {model_path}: not a Stable-Baselines3 model (not a zip file)")
    if not config_path.is_file():
        raise ModelLoadError(
            f"model {model_path}: no config.yaml beside it (written by `reflex train`; it says "
            "which algorithm and observation interface the model uses)"
        )
    config, interface = _read_config(config_path)
    try:
        import stable_baselines3 as sb3
    except ImportError as exc:
        raise ModelLoadError(
            f"model {model_path}: loading needs Stable-Baselines3: pip install 'reflex-gym[train]'"
        ) from exc
    algo = str(config["algo"]).upper()
    cls = getattr(sb3, algo, None)
    if cls is None and algo == "MASKABLE_PPO":
        try:
            from sb3_contrib import MaskablePPO
        except ImportError as exc:
            raise ModelLoadError(
                f"model {model_path}: loading MaskablePPO needs sb3-contrib: pip install "
                "'reflex-gym[train]'"
            ) from exc
        cls = MaskablePPO
    if cls is None:
        raise ModelLoadError(f"{config_path}: unknown algorithm {config['algo']!r}")
    try:
        model = cls.load(str(model_path), device="cpu")
    except Exception as exc:  # SB3 raises many kinds on a bad file
        raise ModelLoadError(f"model {model_path}: could not be loaded by {algo}: {exc}") from exc
    _set_torch_threads(torch_threads)
    return LearnedAgent(model, interface, params, source=str(model_path))


def _set_torch_threads(n: int | None) -> None:
    if n is not None:
        import torch

        torch.set_num_threads(int(n))
