"""Exploration measures per training episode, for TensorBoard (``reflex train``).

:class:`EpisodeMetrics` follows the ``info`` of each of a vector env's envs step by step and,
when an episode ends, gives its final coverage (share of the reachable free area searched),
its path (metres), T95 (metres driven until 95 % was searched, when it got there), whether it
got there, and its steps. :func:`exploration_metrics_callback` writes them to SB3's logger
(``explore/*`` in TensorBoard, averaged over the episodes that ended between two log dumps),
beside SB3's own scalars. Pure Python apart from the callback, which imports SB3 when made.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["EpisodeMetrics", "exploration_metrics_callback"]


class EpisodeMetrics:
    """Per-env episode bookkeeping (module docstring).

    Args:
        level: the coverage whose path is reported (0.95: T95).
    """

    def __init__(self, level: float = 0.95) -> None:
        self.level = level
        self._t: dict[int, float] = {}
        self._steps: dict[int, int] = {}

    def update(self, env_index: int, info: dict[str, Any], done: bool) -> dict[str, float] | None:
        """Fold one step's ``info`` (``coverage``, ``total_path_m``) of env ``env_index`` in;
        at the end of an episode (``done``) return its measures (and start the next)."""
        coverage = float(info.get("coverage", math.nan))
        path_m = float(info.get("total_path_m", math.nan))
        self._steps[env_index] = self._steps.get(env_index, 0) + 1
        if env_index not in self._t and coverage >= self.level:
            self._t[env_index] = path_m
        if not done:
            return None
        t = self._t.pop(env_index, math.inf)
        steps = self._steps.pop(env_index)
        out = {
            "final_coverage": coverage,
            "path_m": path_m,
            "reached": float(math.isfinite(t)),
            "steps": float(steps),
        }
        if math.isfinite(t):
            out[f"T{round(100 * self.level)}_m"] = t
        return out


def exploration_metrics_callback(level: float = 0.95) -> Any:
    """An SB3 callback that logs :class:`EpisodeMetrics` of every finished training episode
    under ``explore/`` (needs the train extra)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class ExplorationMetrics(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.metrics = EpisodeMetrics(level)
            self.episodes = 0

        def _on_step(self) -> bool:
            infos, dones = self.locals["infos"], self.locals["dones"]
            for i, (info, done) in enumerate(zip(infos, dones, strict=True)):
                ended = self.metrics.update(i, info, bool(done))
                if ended is not None:
                    self.episodes += 1
                    for key, value in ended.items():
                        self.logger.record_mean(f"explore/{key}", value)
                    self.logger.record("explore/episodes", self.episodes)
            return True

    return ExplorationMetrics()
