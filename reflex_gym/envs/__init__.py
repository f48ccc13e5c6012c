"""Gymnasium environments and wrappers (the only part of reflex_gym that imports gymnasium)."""

from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.envs.wrappers import DownsampledMap, EgocentricMap, EpisodeRecorder, NormalizedPose

__all__ = ["DownsampledMap", "EgocentricMap", "EpisodeRecorder", "ExploreEnv", "NormalizedPose"]
