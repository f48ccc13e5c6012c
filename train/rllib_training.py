"""Training a learned explorer with Ray RLlib (``reflex train --engine rllib``): the same env,
reward and observation interface as the SB3 engine, on a local Ray instance or a cluster.

Hyperparameters come from ``train/hyperparams/rllib-ppo.yml`` (keyed by env id; ``--set``
overrides as for SB3). RLlib's PPO samples with ``num_env_runners`` env processes (Ray
actors: on a cluster they spread over its machines) and learns in the driver, or in
``num_learners`` learner actors. The policy sees the interface's observation flattened
(:func:`reflex_gym.agents.rllib_policy.flatten_observation`) through RLlib's default MLP.

A run writes to its folder ``config.yaml`` (``engine: rllib``, every hyperparameter, the
interface, the Ray address, the command, git commit, versions, steps and wall time), ``checkpoint/``
(``Algorithm.save_to_path``; what ``reflex explore --agent DIR`` loads) and
``progress.csv`` (one row per training iteration: env steps, episode return, episode
length, wall time). ``ray_address=None`` starts a local Ray instance with the machine's
cores; ``"auto"`` or ``ray://HOST:10001`` joins a running cluster.
"""

from __future__ import annotations

import csv
import os
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from reflex_gym.agents.learned import PolicyInterface
from reflex_gym.agents.rllib_policy import flat_observation_space, flatten_observation
from reflex_gym.train.envs import make_training_env
from reflex_gym.train.training import (
    DEFAULT_ENV_ID,
    TrainConfigError,
    load_hyperparams,
    run_provenance,
)

__all__ = ["RLLIB_ENV_NAME", "FlatObservation", "train_rllib"]

#: the name the env is registered under in Ray's registry
RLLIB_ENV_NAME = "reflex_gym_rllib"
#: PPOConfig.training() keys
_TRAINING_KEYS = {
    "train_batch_size_per_learner",
    "minibatch_size",
    "num_epochs",
    "lr",
    "gamma",
    "lambda_",
    "clip_param",
    "entropy_coeff",
    "vf_loss_coeff",
    "grad_clip",
    "kl_coeff",
}
#: PPOConfig.env_runners() keys
_RUNNER_KEYS = {"num_env_runners", "num_envs_per_env_runner", "rollout_fragment_length"}


class FlatObservation(gym.ObservationWrapper):
    """A :class:`~reflex_gym.train.envs.PolicyInterfaceWrapper` env with the observation
    flattened for RLlib (:func:`~reflex_gym.agents.rllib_policy.flatten_observation`)."""

    def __init__(self, env: gym.Env, interface: PolicyInterface) -> None:
        super().__init__(env)
        self.observation_space = flat_observation_space(interface.channels, interface.size)

    def observation(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        return flatten_observation(observation)


def _make_env(env_config: dict[str, Any]) -> gym.Env:
    """Ray's env creator: one training env from the run's config (picklable arguments)."""
    interface = PolicyInterface.from_dict(env_config["interface"], "interface")
    env = make_training_env(
        env_config["env_kwargs"],
        interface,
        env_config.get("reward"),
        int(env_config.get("max_episode_steps", 30)),
    )
    return FlatObservation(env, interface)


def _metric(result: dict[str, Any], *keys: str) -> float:
    node: Any = result
    for k in keys:
        if not isinstance(node, dict) or k not in node:
            return float("nan")
        node = node[k]
    try:
        return float(node)
    except (TypeError, ValueError):
        return float("nan")


def train_rllib(
    *,
    out_dir: str | Path,
    env_id: str = DEFAULT_ENV_ID,
    hyperparams: str | Path | None = None,
    overrides: list[str] | None = None,
    n_timesteps: int | None = None,
    env_runners: int | None = None,
    seed: int = 0,
    ray_address: str | None = None,
    command: list[str] | None = None,
    progress: bool = True,
) -> Path:
    """Train with RLlib's PPO until ``n_timesteps`` env steps (module docstring); returns
    the run folder. ``env_runners`` overrides ``rllib.num_env_runners``."""
    try:
        import ray
        from ray.rllib.algorithms.ppo import PPOConfig
        from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
        from ray.tune.registry import register_env
    except ImportError as exc:
        raise TrainConfigError(
            "training with RLlib needs the rllib extra: pip install 'reflex-gym[rllib]'"
        ) from exc
    hp = load_hyperparams(
        "rllib-ppo",
        env_id,
        hyperparams,
        overrides,
        required=("n_timesteps", "env_kwargs", "interface"),
    )
    if n_timesteps is not None:
        hp["n_timesteps"] = int(n_timesteps)
    rl = dict(hp.get("rllib", {}))
    if env_runners is not None:
        rl["num_env_runners"] = int(env_runners)
    unknown = sorted(set(rl) - _TRAINING_KEYS - _RUNNER_KEYS - {"num_learners", "fcnet_hiddens"})
    if unknown:
        raise TrainConfigError(f"rllib: unknown key(s) {unknown}")
    hp["rllib"] = rl
    interface = PolicyInterface.from_dict(hp["interface"], "interface")
    env_config = {
        "env_kwargs": dict(hp["env_kwargs"]),
        "interface": interface.to_dict(),
        "reward": dict(hp.get("reward", {})),
        "max_episode_steps": int(hp.get("max_episode_steps", 30)),
    }
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    started_here = not ray.is_initialized()
    if started_here:
        if ray_address is None:
            ray.init(include_dashboard=False, log_to_driver=False, num_cpus=os.cpu_count())
        else:
            ray.init(address=ray_address, include_dashboard=False, log_to_driver=False)
    register_env(RLLIB_ENV_NAME, _make_env)
    config = (
        PPOConfig()
        .environment(RLLIB_ENV_NAME, env_config=env_config)
        .env_runners(**{k: rl[k] for k in _RUNNER_KEYS if k in rl})
        .learners(num_learners=int(rl.get("num_learners", 0)))
        .training(**{k: rl[k] for k in _TRAINING_KEYS if k in rl})
        .rl_module(
            model_config=DefaultModelConfig(fcnet_hiddens=list(rl.get("fcnet_hiddens", [256, 128])))
        )
        .debugging(seed=seed)
    )
    record = {
        "engine": "rllib",
        "algo": "ppo",
        "env_id": env_id,
        "hyperparams": hp,
        "interface": interface.to_dict(),
        "seed": seed,
        "ray_address": ray_address or "local",
        **run_provenance(command, "ray"),
    }
    (out / "config.yaml").write_text(yaml.safe_dump(record, sort_keys=False), encoding="utf-8")
    t0 = time.perf_counter()
    algo = config.build_algo()
    steps = 0
    try:
        with open(out / "progress.csv", "w", newline="", encoding="utf-8") as f:
            rows = csv.writer(f)
            rows.writerow(
                ["iteration", "env_steps", "episode_return_mean", "episode_len_mean", "wall_s"]
            )
            iteration = 0
            while steps < int(hp["n_timesteps"]):
                result = algo.train()
                iteration += 1
                steps = int(_metric(result, "num_env_steps_sampled_lifetime"))
                ret = _metric(result, "env_runners", "episode_return_mean")
                length = _metric(result, "env_runners", "episode_len_mean")
                wall = time.perf_counter() - t0
                rows.writerow([iteration, steps, f"{ret:.4f}", f"{length:.2f}", f"{wall:.1f}"])
                f.flush()
                if progress:
                    print(
                        f"iteration {iteration}: {steps}/{hp['n_timesteps']} env steps, "
                        f"episode return {ret:.3f}, {wall:.0f} s",
                        file=sys.stderr,
                        flush=True,
                    )
    finally:
        algo.save_to_path(str((out / "checkpoint").resolve()))
        algo.stop()
        record["wall_time_s"] = round(time.perf_counter() - t0, 1)
        record["timesteps"] = steps
        (out / "config.yaml").write_text(yaml.safe_dump(record, sort_keys=False), encoding="utf-8")
        if started_here:
            ray.shutdown()
    return out
