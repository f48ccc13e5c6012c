"""Training a learned explorer with Stable-Baselines3 (``reflex train``).

Hyperparameters live in ``train/hyperparams/<algo>.yml``, keyed by env id (the
rl-baselines3-zoo layout); ``--set key=value`` overrides one (YAML value syntax, dotted keys
for nested ones, e.g. ``--set reward.path_weight=0.1``). A run writes to its folder:

* ``config.yaml``: the algorithm, env id, every hyperparameter, the policy interface, the
  reward, the command line, the seed, package versions, the git commit, steps and wall time
  (what :func:`reflex_gym.agents.learned.load_learned_agent` reads to run the model);
* ``model.zip`` (the last), ``best_model.zip`` (the best mean evaluation reward on the
  held-out suite), ``checkpoints/`` (every evaluation period), ``evaluations.npz``;
* ``tb/``: TensorBoard logs (``tensorboard --logdir DIR/tb``): SB3's scalars, the
  evaluation reward, and per training episode the final coverage, path, T95 and whether 95 %
  was reached (``explore/*``, :mod:`reflex_gym.train.episode_metrics`).

``resume`` continues from a checkpoint or model ``.zip`` into the same folder layout.
"""

from __future__ import annotations

import copy
import datetime as _dt
import importlib
import os
import platform
import shlex
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy
import yaml

import reflex_gym
from reflex_gym.agents.learned import interface_from_dict
from reflex_gym.train.envs import make_training_env, suite_worlds
from reflex_gym.train.episode_metrics import exploration_metrics_callback

__all__ = ["HYPERPARAMS_DIR", "TrainConfigError", "load_hyperparams", "run_provenance", "train"]

HYPERPARAMS_DIR = Path(__file__).resolve().parent / "hyperparams"
DEFAULT_ENV_ID = "reflex_gym/ExploreGenerated-v0"
#: keys of a hyperparameter block that are not the algorithm's own arguments
_OWN_KEYS = {
    "n_timesteps",
    "n_envs",
    "policy",
    "env_kwargs",
    "max_episode_steps",
    "reward",
    "interface",
    "eval",
}


class TrainConfigError(ValueError):
    """A hyperparameter file or override was refused; the message names it."""


def _parse_override(text: str) -> tuple[list[str], Any]:
    if "=" not in text:
        raise TrainConfigError(f"--set {text!r}: expected KEY=VALUE")
    key, value = text.split("=", 1)
    try:
        parsed = yaml.safe_load(value)
    except yaml.YAMLError as exc:
        raise TrainConfigError(f"--set {text!r}: value is not YAML: {exc}") from exc
    return key.strip().split("."), parsed


def load_hyperparams(
    algo: str,
    env_id: str = DEFAULT_ENV_ID,
    path: str | Path | None = None,
    overrides: list[str] | None = None,
    required: tuple[str, ...] = ("n_timesteps", "policy", "env_kwargs", "interface"),
) -> dict[str, Any]:
    """The hyperparameter block of ``env_id`` in ``path`` (default
    ``train/hyperparams/<algo>.yml``), with ``overrides`` applied; ``required`` keys must
    be there."""
    file = Path(path) if path is not None else HYPERPARAMS_DIR / f"{algo.lower()}.yml"
    if not file.is_file():
        have = ", ".join(sorted(p.stem for p in HYPERPARAMS_DIR.glob("*.yml")))
        raise TrainConfigError(
            f"{file}: no hyperparameter file for {algo!r} (have: {have}); give one with --hyperparams"
        )
    try:
        doc = yaml.safe_load(file.read_text(encoding="utf-8")) or {}
    except yaml.YAMLError as exc:
        raise TrainConfigError(f"{file}: not valid YAML: {exc}") from exc
    if env_id not in doc:
        raise TrainConfigError(f"{file}: no block for env {env_id!r} (has: {', '.join(doc)})")
    hp = copy.deepcopy(doc[env_id])
    for o in overrides or []:
        keys, value = _parse_override(o)
        node = hp
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise TrainConfigError(f"--set {o!r}: {k!r} is not a mapping")
        node[keys[-1]] = value
    for key in required:
        if key not in hp:
            raise TrainConfigError(f"{file}: {env_id}: missing {key!r}")
    return hp


def _git_commit() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def run_provenance(command: list[str] | None, engine: str) -> dict[str, Any]:
    """What a run's ``config.yaml`` records of how it was made: the command line, the start
    time (UTC), the git commit, the versions of Python, reflex_gym, the training ``engine``
    (the module name: ``stable_baselines3``, ``ray``), torch, gymnasium and numpy, and the
    machine. Imports the engine (the extra is installed when a run starts)."""
    import torch

    engine_module = importlib.import_module(engine)
    return {
        "command": shlex.join(command or sys.argv),
        "started": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "git_commit": _git_commit(),
        # str(): torch's version is a str subclass that YAML cannot represent
        "versions": {
            "python": platform.python_version(),
            "reflex_gym": str(reflex_gym.__version__),
            engine: str(engine_module.__version__),
            "torch": str(torch.__version__),
            "gymnasium": str(gymnasium.__version__),
            "numpy": str(numpy.__version__),
        },
        "machine": f"{platform.machine()}, {os.cpu_count()} cores",
    }


def train(
    algo: str = "ppo",
    *,
    out_dir: str | Path,
    env_id: str = DEFAULT_ENV_ID,
    hyperparams: str | Path | None = None,
    overrides: list[str] | None = None,
    n_timesteps: int | None = None,
    n_envs: int | None = None,
    seed: int = 0,
    resume: str | Path | None = None,
    progress_bar: bool = True,
    eval_every_steps: int | None = None,
    command: list[str] | None = None,
) -> Path:
    """Train, evaluate periodically on the held-out suite, save; returns the run folder."""
    try:
        import stable_baselines3 as sb3
        from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv
    except ImportError as exc:
        raise TrainConfigError(
            "training needs the train extra: pip install 'reflex-gym[train]'"
        ) from exc

    algo_cls = getattr(sb3, algo.upper(), None)
    maskable = algo.lower() == "maskable_ppo"
    if maskable:
        try:
            from sb3_contrib import MaskablePPO
            from sb3_contrib.common.maskable.callbacks import MaskableEvalCallback
        except ImportError as exc:
            raise TrainConfigError(
                "maskable_ppo needs sb3-contrib: pip install 'reflex-gym[train]'"
            ) from exc
        algo_cls, EvalCallback = MaskablePPO, MaskableEvalCallback
    if algo_cls is None:
        raise TrainConfigError(
            f"unknown algorithm {algo!r} (Stable-Baselines3 has no {algo.upper()})"
        )
    hp = load_hyperparams(algo, env_id, hyperparams, overrides)
    if n_timesteps is not None:
        hp["n_timesteps"] = int(n_timesteps)
    if n_envs is not None:
        hp["n_envs"] = int(n_envs)
    n_envs = int(hp.get("n_envs", os.cpu_count() or 1))
    interface = interface_from_dict(hp["interface"], "interface")
    env_kwargs = dict(hp["env_kwargs"])
    reward = dict(hp.get("reward", {}))
    max_steps = int(hp.get("max_episode_steps", 30))
    evalcfg = dict(hp.get("eval", {}))
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    def factory(world=None):
        return lambda: make_training_env(env_kwargs, interface, reward, max_steps, world)

    vec_cls = SubprocVecEnv if n_envs > 1 else DummyVecEnv
    venv = make_vec_env(factory(), n_envs=n_envs, seed=seed, vec_env_cls=vec_cls)
    eval_worlds = suite_worlds(evalcfg.get("suite", "heldout-small"))
    eval_env = DummyVecEnv([lambda: Monitor(factory(eval_worlds)())])
    every = int(eval_every_steps or evalcfg.get("every_steps", 8000))
    callbacks = [
        EvalCallback(
            eval_env,
            n_eval_episodes=int(evalcfg.get("episodes", len(eval_worlds))),
            eval_freq=max(every // n_envs, 1),
            best_model_save_path=str(out),
            log_path=str(out),
            deterministic=True,
            verbose=0,
        ),
        CheckpointCallback(
            max(every // n_envs, 1), str(out / "checkpoints"), name_prefix=algo.lower()
        ),
        exploration_metrics_callback(),
    ]
    # a copy: SB3 adds objects to policy_kwargs (A2C its RMSprop class), which config.yaml
    # could not hold
    algo_kwargs = copy.deepcopy({k: v for k, v in hp.items() if k not in _OWN_KEYS})
    if resume is not None:
        model = algo_cls.load(str(resume), env=venv, device="cpu", tensorboard_log=str(out / "tb"))
    else:
        model = algo_cls(
            hp["policy"],
            venv,
            seed=seed,
            device="cpu",
            tensorboard_log=str(out / "tb"),
            **algo_kwargs,
        )
    config = {
        "algo": algo.lower(),
        "env_id": env_id,
        "hyperparams": hp,
        "interface": interface.to_dict(),
        "seed": seed,
        "n_envs": n_envs,
        "resumed_from": str(resume) if resume else None,
        **run_provenance(command, "stable_baselines3"),
    }
    (out / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    t0 = time.perf_counter()
    try:
        model.learn(
            total_timesteps=int(hp["n_timesteps"]),
            callback=callbacks,
            progress_bar=progress_bar,
            reset_num_timesteps=resume is None,
            tb_log_name=algo.lower(),
        )
    finally:
        model.save(str(out / "model.zip"))
        config["wall_time_s"] = round(time.perf_counter() - t0, 1)
        config["timesteps"] = int(model.num_timesteps)
        (out / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
        venv.close()
        eval_env.close()
    return out
