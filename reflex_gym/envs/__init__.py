"""Gymnasium environments and wrappers (the only part of reflex_gym that imports gymnasium)."""

from .explore import ExploreEnv
from .wrappers import DownsampledMap, EgocentricMap, EpisodeRecorder, NormalizedPose

__all__ = ["DownsampledMap", "EgocentricMap", "EpisodeRecorder", "ExploreEnv", "NormalizedPose"]
