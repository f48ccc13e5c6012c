"""Every registered env id (Minigrid's ``test_envs.py`` style): it makes, it passes
Gymnasium's and Stable-Baselines3's checkers without a warning, and the same seed gives the
same rollout, step for step."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import reflex_gym
from reflex_gym.agents import ColourSequenceAgent
from reflex_gym.envs import DownsampledMap, NormalizedPose

REGISTERED = sorted(k for k in gym.registry if k.startswith("reflex_gym/"))


def test_the_registry_holds_exactly_the_documented_ids():
    assert REGISTERED == sorted(reflex_gym.ENV_IDS)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_the_id_makes_the_documented_spaces(env_id):
    env = gym.make(env_id)
    assert env.spec.max_episode_steps == 60
    assert env.observation_space["map"].shape == (1, 800, 800)
    assert env.observation_space["map"].dtype == np.uint8
    assert env.observation_space["pose"].shape == (3,)
    assert env.action_space.shape == (2,) and env.action_space.dtype == np.float32
    fidelity = {"reflex_gym/Explore-v0": "full", "reflex_gym/ExploreKinematic-v0": "kinematic"}
    assert env.unwrapped.fidelity == fidelity.get(env_id, "fast")
    env.close()


@pytest.mark.parametrize("env_id", REGISTERED)
def test_gymnasium_env_checker_passes_without_warnings(env_id):
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", REGISTERED)
def test_stable_baselines3_env_checker_passes_without_warnings(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    raw = gym.make(env_id).unwrapped
    wrapped = NormalizedPose(DownsampledMap(gym.make(env_id).unwrapped, size=64))
    for env in (raw, wrapped):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sb3_checker.check_env(env, warn=True)


def _rollout(env_id: str, seed: int, steps: int = 3):
    env = gym.make(env_id)
    obs, info = env.reset(seed=seed)
    agent = ColourSequenceAgent()  # real moves, chosen from the observation alone
    out = [(obs["pose"].copy(), obs["map"].copy(), 0.0, info)]
    for k in range(steps):
        action, _ = agent.predict(obs, episode_start=np.array([k == 0]))
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs["pose"].copy(), obs["map"].copy(), reward, info))
        if terminated or truncated:
            break
    world = env.unwrapped.world.name
    env.close()
    return world, out


def _same(a, b) -> bool:
    (wa, ra), (wb, rb) = a, b
    if wa != wb or len(ra) != len(rb):
        return False
    for (pa, ma, rwa, ia), (pb, mb, rwb, ib) in zip(ra, rb, strict=True):
        if not (np.array_equal(pa, pb) and np.array_equal(ma, mb) and rwa == rwb):
            return False
        if {k: v for k, v in ia.items()} != {k: v for k, v in ib.items()}:
            return False
    return True


@pytest.mark.parametrize("env_id", REGISTERED)
def test_the_same_seed_gives_the_same_rollout(env_id):
    first = _rollout(env_id, seed=7)
    assert _same(first, _rollout(env_id, seed=7))
    assert any(info["path_length_m"] > 0 for *_, info in first[1][1:])  # something moved


def test_a_generated_world_per_episode_differs_across_seeds():
    a, _ = _rollout("reflex_gym/ExploreGenerated-v0", seed=1, steps=0)
    b, _ = _rollout("reflex_gym/ExploreGenerated-v0", seed=2, steps=0)
    assert a != b
