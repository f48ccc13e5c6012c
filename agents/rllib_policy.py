"""A policy trained with Ray RLlib, behind SB3's ``predict`` (so it runs as a
:class:`~reflex_gym.agents.learned.LearnedAgent` in ``reflex explore`` and ``reflex
evaluate`` like an SB3 model).

RLlib's default models take one flat vector, so the policy sees the
:class:`~reflex_gym.agents.learned.PolicyInterface`'s observation flattened
(:func:`flatten_observation`: the map images scaled to 0..1, row-major, then the pose): the
same information an SB3 policy sees, in a form RLlib's default MLP encoder accepts. A run
folder of ``reflex train --engine rllib`` holds ``config.yaml`` (``engine: rllib``, the
interface, the hyperparameters) and ``checkpoint/`` (RLlib's ``Algorithm.save_to_path``);
the policy network is the RLModule under ``checkpoint/learner_group/learner/rl_module/
default_policy``. Loading imports ``ray.rllib`` and ``torch`` (the ``rllib`` extra).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from reflex_gym.agents.base import ModelLoadError

__all__ = [
    "RLLIB_MODULE_PATH",
    "RLlibPolicy",
    "flat_observation_space",
    "flatten_observation",
    "load_rllib_policy",
]

#: where the policy's RLModule lies inside an RLlib algorithm checkpoint
RLLIB_MODULE_PATH = Path("learner_group", "learner", "rl_module", "default_policy")


def flat_observation_space(channels: int, size: int) -> spaces.Box:
    """The flat observation space of :func:`flatten_observation` for ``channels`` map
    images of ``size`` x ``size`` pixels (values in -1..1)."""
    n = channels * size * size + 4
    return spaces.Box(-1.0, 1.0, (n,), np.float32)


def flatten_observation(obs: dict[str, np.ndarray]) -> np.ndarray:
    """A :class:`PolicyInterface` observation as one float32 vector: ``map / 255``
    flattened row-major, then the 4 pose values. Works on one observation or a batch (a
    leading batch axis on both parts)."""
    maps = np.asarray(obs["map"])
    pose = np.asarray(obs["pose"], np.float32)
    if maps.ndim == 4:  # a batch
        flat = maps.reshape(maps.shape[0], -1).astype(np.float32) / 255.0
        return np.concatenate([flat, pose.reshape(pose.shape[0], -1)], axis=1)
    return np.concatenate([maps.ravel().astype(np.float32) / 255.0, pose.ravel()])


class RLlibPolicy:
    """An RLlib RLModule with SB3's ``predict(observation, state, episode_start,
    deterministic)`` on :class:`PolicyInterface` observations.

    Args:
        module: the trained RLModule (torch; continuous actions, a diagonal Gaussian).
        source: where it came from (for messages).
    """

    def __init__(self, module: Any, source: str = "") -> None:
        self.module = module
        self.source = source
        self._dist = module.get_inference_action_dist_cls()

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """The action in -1..1 (the mean with ``deterministic``, else a sample)."""
        import torch

        flat = flatten_observation(observation)
        batch = flat[None] if flat.ndim == 1 else flat
        with torch.no_grad():
            out = self.module.forward_inference({"obs": torch.from_numpy(batch)})
            dist = self._dist.from_logits(out["action_dist_inputs"])
            if deterministic:
                dist = dist.to_deterministic()
            action = dist.sample().numpy().astype(np.float32)
        action = np.clip(action, -1.0, 1.0)
        return (action[0] if flat.ndim == 1 else action), None


def load_rllib_policy(run_dir: Path) -> RLlibPolicy:
    """The policy of an RLlib run folder (module docstring); :class:`ModelLoadError` names
    what is missing."""
    ckpt = Path(run_dir) / "checkpoint"
    module_dir = ckpt / RLLIB_MODULE_PATH
    if not module_dir.is_dir():
        raise ModelLoadError(
            f"RLlib run {run_dir}: no policy module at {module_dir} (a checkpoint written by "
            "`reflex train --engine rllib`)"
        )
    try:
        from ray.rllib.core.rl_module.rl_module import RLModule
    except ImportError as exc:
        raise ModelLoadError(
            f"RLlib run {run_dir}: loading needs Ray RLlib: pip install 'reflex-gym[rllib]'"
        ) from exc
    try:
        module = RLModule.from_checkpoint(str(module_dir.resolve()))
    except Exception as exc:  # RLlib raises many kinds on a bad checkpoint
        raise ModelLoadError(f"RLlib checkpoint {module_dir}: could not be loaded: {exc}") from exc
    return RLlibPolicy(module, source=str(module_dir))
