"""The envs learned explorers train and are evaluated on.

* :class:`PolicyInterfaceWrapper`: the env as a policy sees it through a
  :class:`reflex_gym.agents.learned.PolicyInterface` (egocentric + global map images, normalised pose;
  actions relative to the robot, snapped to a frontier goal).
* :class:`CoverageReward`: the training reward, ``coverage_weight * (coverage gain) -
  path_weight * metres - collision_penalty * collisions``, with the episode ending once
  ``done_at`` of the reachable free area is searched. Coverage is the ground truth's share
  (the reward may use what the policy cannot see); it aims at the evaluation's measure,
  metres driven to 95 % coverage, and is independent of the world's size, unlike the env's
  area reward.
* World suites: ``TRAIN_SEEDS`` for training worlds and named held-out suites of generated
  worlds (:func:`suite_worlds`) whose seeds training never draws: ``heldout-small`` (9
  validation worlds, for picking the best model during training) and ``heldout`` (30 test
  worlds, disjoint from both).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from reflex_gym.agents.base import ARRIVED_M
from reflex_gym.agents.candidates import CandidateInterface
from reflex_gym.agents.learned import PolicyInterface, update_blacklist
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.mapping.frontiers import FrontierAnalysis
from reflex_gym.robot import RobotParameters
from reflex_gym.world.generate import WORLD_KINDS, generate_world
from reflex_gym.world.load import load_world
from reflex_gym.world.model import World

__all__ = [
    "HELD_OUT_SEED0",
    "SUITES",
    "TRAIN_SEEDS",
    "CandidateInterfaceWrapper",
    "CoverageReward",
    "PolicyInterfaceWrapper",
    "make_training_env",
    "suite_worlds",
]

#: generated worlds for training draw their seeds from this range
TRAIN_SEEDS = (0, 900_000)
#: held-out suites use seeds from here on (never drawn in training)
HELD_OUT_SEED0 = 900_000

#: named world suites: (kind or built-in name, number of worlds or None for a built-in,
#: first seed). ``heldout-small`` is the validation set the training's evaluation picks the
#: best model on; ``heldout`` is the test set, disjoint from it and from training.
SUITES: dict[str, list[tuple[str, int | None, int]]] = {
    "heldout": [(k, 10, HELD_OUT_SEED0 + 10_000) for k in WORLD_KINDS],  # 30 test worlds
    "heldout-small": [(k, 3, HELD_OUT_SEED0) for k in WORLD_KINDS],  # 9 validation worlds
    "smoke": [("rooms", 1, HELD_OUT_SEED0), ("obstacles", 1, HELD_OUT_SEED0)],
    "buildings": [("building", 20, HELD_OUT_SEED0)],  # 20 generated floors of 15-40 m
    "thesis": [
        ("thesis-corridor", None, 0),
        ("thesis-room", None, 0),
        ("thesis-obstacles", None, 0),
    ],
}


def suite_worlds(name: str, reflectors: bool = False) -> list[World]:
    """The worlds of a named suite (:data:`SUITES`), always the same ones."""
    if name not in SUITES:
        raise ValueError(f"unknown world suite {name!r}; available: {', '.join(SUITES)}")
    out = []
    for kind, n, seed0 in SUITES[name]:
        if n is None:
            out.append(load_world(kind))
        else:
            out += [generate_world(kind, seed0 + i, place=reflectors) for i in range(n)]
    return out


def env_analysis(env: gym.Env) -> FrontierAnalysis | None:
    """The wrapped :class:`ExploreEnv`'s analysis of its map now
    (:meth:`~reflex_gym.envs.explore.ExploreEnv.frontier_analysis`), for the policy
    interfaces to turn a choice into a target without computing it again (the same
    targets); ``None`` for another env. Call it only while the env's map is the one the
    observation in hand shows (before stepping it)."""
    inner = env.unwrapped
    return inner.frontier_analysis() if isinstance(inner, ExploreEnv) else None


class PolicyInterfaceWrapper(gym.Wrapper):
    """The env seen through a :class:`PolicyInterface`; ``info["target_m"]`` is the snapped
    target, ``info["policy_point_m"]`` the point the policy named."""

    def __init__(
        self, env: gym.Env, interface: PolicyInterface, params: RobotParameters | None = None
    ) -> None:
        super().__init__(env)
        self.interface = interface
        self.params = params or RobotParameters()
        self.observation_space = interface.observation_space()
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self._raw: dict[str, np.ndarray] | None = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._raw = obs
        self._memory: dict[str, Any] = {}
        return self.interface.observe(obs), info

    def step(self, action):
        if self._raw is None:
            raise RuntimeError("call reset() before step()")
        x, y = (float(v) for v in self._raw["pose"][:2])
        avoid = update_blacklist(self._memory, (x, y), arrived_m=ARRIVED_M)  # as the agent
        target, wanted, how = self.interface.target(
            self._raw, action, self.params, avoid, env_analysis(self.env)
        )
        self._memory["last_goal"], self._memory["last_pose"] = target, (x, y)
        obs, reward, terminated, truncated, info = self.env.step(
            self.interface.env_action(self._raw, target)
        )
        self._raw = obs
        info = {**info, "policy_point_m": wanted, "snap": how}
        return self.interface.observe(obs), reward, terminated, truncated, info


class CandidateInterfaceWrapper(gym.Wrapper):
    """The env seen through a :class:`~reflex_gym.agents.candidates.CandidateInterface`:
    the policy picks one of ``k`` frontier candidates (``Discrete(k)``); :meth:`action_masks`
    gives the valid ones (sb3-contrib's MaskablePPO asks for it). ``info["target_m"]`` is
    the chosen goal, ``info["choice"]`` how it was chosen."""

    def __init__(
        self,
        env: gym.Env,
        interface: CandidateInterface,
        params: RobotParameters | None = None,
    ) -> None:
        super().__init__(env)
        self.interface = interface
        self.params = params or RobotParameters()
        self.observation_space = interface.observation_space()
        self.action_space = interface.action_space()
        self._raw: dict[str, np.ndarray] | None = None
        self._cands: list = []
        self._policy_obs: dict[str, np.ndarray] | None = None

    def _observe(self, obs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        self._raw = obs
        self._cands, self._policy_obs = self.interface.look(
            obs, self.params, self._memory, env_analysis(self.env)
        )
        return self._policy_obs

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._memory: dict[str, Any] = {}
        return self._observe(obs), info

    def action_masks(self) -> np.ndarray:
        """The valid choices of the current observation (bool, k)."""
        if self._policy_obs is None:
            raise RuntimeError("call reset() before action_masks()")
        return self.interface.action_mask(self._policy_obs)

    def step(self, action):
        if self._raw is None:
            raise RuntimeError("call reset() before step()")
        target, how = self.interface.target(self._raw, self._cands, action)
        x, y = (float(v) for v in self._raw["pose"][:2])
        self._memory["last_goal"], self._memory["last_pose"] = target, (x, y)
        obs, reward, terminated, truncated, info = self.env.step(
            self.interface.env_action(self._raw, target)
        )
        info = {**info, "choice": how}
        return self._observe(obs), reward, terminated, truncated, info


class CoverageReward(gym.Wrapper):
    """The training reward and the end at ``done_at`` coverage (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        coverage_weight: float = 10.0,
        path_weight: float = 0.05,
        collision_penalty: float = 1.0,
        done_at: float = 0.95,
    ) -> None:
        super().__init__(env)
        self.coverage_weight = coverage_weight
        self.path_weight = path_weight
        self.collision_penalty = collision_penalty
        self.done_at = done_at
        self._coverage = 0.0

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._coverage = float(info["coverage"])
        return obs, info

    def step(self, action):
        obs, _, terminated, truncated, info = self.env.step(action)
        gain = float(info["coverage"]) - self._coverage
        self._coverage = float(info["coverage"])
        reward = (
            self.coverage_weight * gain
            - self.path_weight * float(info["path_length_m"])
            - self.collision_penalty * float(info["collisions"])
        )
        if self._coverage >= self.done_at:
            terminated = True
            info = {
                **info,
                "termination": info["termination"] or f"{100 * self.done_at:.0f} % searched",
            }
        return obs, reward, terminated, truncated, info


def make_training_env(
    env_kwargs: dict[str, Any],
    interface: PolicyInterface | CandidateInterface,
    reward_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int = 30,
    world: str | World | None = None,
) -> gym.Env:
    """One training (or evaluation) env: :class:`ExploreEnv` (``env_kwargs``; generated
    worlds from :data:`TRAIN_SEEDS` unless ``world`` is given), the step limit, the reward,
    and the policy interface."""
    kwargs = dict(env_kwargs)
    if world is not None:
        kwargs["world"] = world
    kwargs.setdefault("world_seeds", TRAIN_SEEDS)
    if "stop_on" in kwargs:
        kwargs["stop_on"] = tuple(kwargs["stop_on"])
    env: gym.Env = ExploreEnv(**kwargs)
    env = gym.wrappers.TimeLimit(env, max_episode_steps=max_episode_steps)
    env = CoverageReward(env, **(reward_kwargs or {}))
    if isinstance(interface, CandidateInterface):
        return CandidateInterfaceWrapper(env, interface)
    return PolicyInterfaceWrapper(env, interface)
