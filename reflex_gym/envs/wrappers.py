"""Observation wrappers for learning (SB3's default CNN wants uint8 images of >= 36 x 36).

* :class:`DownsampledMap`: the whole map shrunk to ``size x size`` (area averaging, so a
  cell's value is the mean of the three states it covers); the pose is kept.
* :class:`EgocentricMap`: a ``size x size`` window of ``extent_m`` around the robot, rotated
  so the robot faces up; outside the map is unknown (128).
* :class:`NormalizedPose`: pose as ``[x / half_extent, y / half_extent, cos, sin]``.
* :class:`EpisodeRecorder`: writes ``render()`` frames of each episode to an MP4 file.

Image observations are ``(1, size, size)`` (channel first, as SB3's ``CnnPolicy`` expects).
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import gymnasium as gym
import numpy as np
from gymnasium import spaces

__all__ = ["DownsampledMap", "EgocentricMap", "EpisodeRecorder", "NormalizedPose"]


def _with_map_space(env: gym.Env, size: int) -> spaces.Dict:
    sub = dict(env.observation_space.spaces)
    sub["map"] = spaces.Box(0, 255, (1, size, size), np.uint8)
    return spaces.Dict(sub)


class DownsampledMap(gym.ObservationWrapper):
    """The map area-averaged to ``(1, size, size)`` uint8."""

    def __init__(self, env: gym.Env, size: int = 64) -> None:
        super().__init__(env)
        if size < 36:
            raise ValueError("size must be >= 36 for SB3's CNN")
        self.size = size
        self.observation_space = _with_map_space(env, size)

    def observation(self, obs: dict) -> dict:
        small = cv2.resize(
            obs["map"][0][::-1], (self.size, self.size), interpolation=cv2.INTER_AREA
        )
        return {**obs, "map": small[None].astype(np.uint8)}


class EgocentricMap(gym.ObservationWrapper):
    """A window of ``extent_m`` x ``extent_m`` around the robot, robot facing up."""

    def __init__(self, env: gym.Env, size: int = 64, extent_m: float = 16.0) -> None:
        super().__init__(env)
        if size < 36:
            raise ValueError("size must be >= 36 for SB3's CNN")
        self.size = size
        self.extent_m = extent_m
        self.observation_space = _with_map_space(env, size)

    def observation(self, obs: dict) -> dict:
        grid_res = self.unwrapped.map_resolution_m
        h, w = obs["map"].shape[1:]
        x, y, th = (float(v) for v in obs["pose"])
        # map cell coordinates of the robot (column, row with rows growing with y)
        cx = x / grid_res + w / 2.0
        cy = y / grid_res + h / 2.0
        scale = self.size / (self.extent_m / grid_res)
        # output pixel (u, v): v grows downwards; robot at the centre facing up (-v)
        rot = math.pi / 2 - th
        c, s = math.cos(rot), math.sin(rot)
        m = np.array([[c * scale, -s * scale, 0.0], [-s * scale, -c * scale, 0.0]])
        m[:, 2] = np.array([self.size / 2, self.size / 2]) - m[:, :2] @ np.array([cx, cy])
        out = cv2.warpAffine(
            obs["map"][0],
            m,
            (self.size, self.size),
            flags=cv2.INTER_AREA,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=128,
        )
        return {**obs, "map": out[None].astype(np.uint8)}


class NormalizedPose(gym.ObservationWrapper):
    """``pose`` as ``[x / half_extent, y / half_extent, cos(heading), sin(heading)]``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        sub = dict(env.observation_space.spaces)
        sub["pose"] = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = spaces.Dict(sub)

    def observation(self, obs: dict) -> dict:
        half = self.unwrapped.half_extent_m
        x, y, th = (float(v) for v in obs["pose"])
        pose = np.clip(
            np.array([x / half, y / half, math.cos(th), math.sin(th)], np.float32), -1, 1
        )
        return {**obs, "pose": pose}


class EpisodeRecorder(gym.Wrapper):
    """Writes each episode's ``render()`` frames to ``folder/episode-N.mp4`` (needs
    ``render_mode="rgb_array"``)."""

    def __init__(self, env: gym.Env, folder: str | Path, fps: int = 2) -> None:
        super().__init__(env)
        if env.render_mode != "rgb_array":
            raise ValueError("EpisodeRecorder needs an env made with render_mode='rgb_array'")
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.fps = fps
        self.episode = -1
        self.frames: list[np.ndarray] = []
        self.paths: list[Path] = []

    def _flush(self) -> None:
        if not self.frames:
            return
        h = max(f.shape[0] for f in self.frames)
        w = max(f.shape[1] for f in self.frames)
        path = self.folder / f"episode-{self.episode}.mp4"
        writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), self.fps, (w, h))
        for f in self.frames:
            canvas = np.full((h, w, 3), 128, np.uint8)
            canvas[: f.shape[0], : f.shape[1]] = f
            writer.write(cv2.cvtColor(canvas, cv2.COLOR_RGB2BGR))
        writer.release()
        self.paths.append(path)
        self.frames = []

    def reset(self, **kwargs):
        self._flush()
        self.episode += 1
        out = self.env.reset(**kwargs)
        self.frames.append(self.env.render())
        return out

    def step(self, action):
        out = self.env.step(action)
        self.frames.append(self.env.render())
        if out[2] or out[3]:
            self._flush()
        return out

    def close(self) -> None:
        self._flush()
        super().close()
