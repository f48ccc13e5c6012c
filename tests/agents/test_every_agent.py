"""What every agent promises, parametrised over the agents ``make_agent`` builds: SB3's
``predict`` on single and batched observations, actions in the env's space, the same
decisions for the same seed, and an episode through SB3's ``evaluate_policy``."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import reflex_gym  # noqa: F401 - registers the ids
from reflex_gym.agents import AGENTS, make_agent

SPECS = [*AGENTS, "learned"]


def _sb3_or_skip(spec: str) -> None:
    if spec == "learned":
        pytest.importorskip("stable_baselines3")


@pytest.fixture(scope="module")
def observations():
    """Two observations of one episode (after the look-around and after one move)."""
    env = gym.make("reflex_gym/ExploreFast-v0", world="thesis-obstacles")
    first, _ = env.reset(seed=0)
    second, *_ = env.step(make_agent("reference").predict(first)[0])
    env.close()
    return first, second


@pytest.mark.parametrize("spec", SPECS)
def test_predict_gives_actions_in_the_env_action_space(spec, observations):
    _sb3_or_skip(spec)
    agent = make_agent(spec, seed=0)
    space = gym.make("reflex_gym/ExploreFast-v0").action_space
    for obs in observations:
        action, state = agent.predict(obs, None, np.array([True]), True)
        assert state is None and action.shape == (2,) and action.dtype == np.float32
        assert space.contains(action)


@pytest.mark.parametrize("spec", SPECS)
def test_a_batch_is_decided_observation_by_observation(spec, observations):
    _sb3_or_skip(spec)
    first, second = observations
    batch = {k: np.stack([first[k], second[k]]) for k in first}
    actions, _ = make_agent(spec, seed=0).predict(batch, episode_start=np.array([True, True]))
    assert actions.shape == (2, 2) and actions.dtype == np.float32
    if spec != "random":  # the random agent draws from one generator for the whole batch
        for obs, a in zip(observations, actions, strict=True):
            alone, _ = make_agent(spec, seed=0).predict(obs, episode_start=np.array([True]))
            np.testing.assert_array_equal(a, alone)


@pytest.mark.parametrize("spec", SPECS)
def test_the_same_seed_gives_the_same_decisions(spec, observations):
    _sb3_or_skip(spec)
    runs = []
    for _ in range(2):
        agent = make_agent(spec, seed=3)
        runs.append(
            [
                agent.predict(obs, episode_start=np.array([k == 0]))[0]
                for k, obs in enumerate(observations)
            ]
        )
    np.testing.assert_array_equal(np.array(runs[0]), np.array(runs[1]))


@pytest.mark.parametrize("spec", SPECS)
def test_sb3_evaluate_policy_scores_the_agent(spec):
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    env = gym.make("reflex_gym/ExploreFast-v0", world="thesis-room", max_episode_steps=3)
    rewards, lengths = evaluation.evaluate_policy(
        make_agent(spec, seed=0), env, n_eval_episodes=1, warn=False, return_episode_rewards=True
    )
    assert len(rewards) == 1 and 1 <= lengths[0] <= 3 and np.isfinite(rewards[0])


def test_an_unknown_agent_is_refused_with_the_names():
    with pytest.raises(ValueError, match="reference, frontier, random, learned"):
        make_agent("genius")
