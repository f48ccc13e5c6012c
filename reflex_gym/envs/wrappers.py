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

from reflex_gym.mapping.occupancy import UNKNOWN, known_window
from reflex_gym.render import write_video

__all__ = [
    "DownsampledMap",
    "EgocentricMap",
    "EpisodeRecorder",
    "NormalizedPose",
    "downsample_map",
    "egocentric_map",
    "normalize_pose",
]


def _with_map_space(env: gym.Env, size: int) -> spaces.Dict:
    sub = dict(env.observation_space.spaces)
    sub["map"] = spaces.Box(0, 255, (1, size, size), np.uint8)
    return spaces.Dict(sub)


def downsample_map(map_chw: np.ndarray, size: int) -> np.ndarray:
    """``(1, H, W)`` map -> ``(1, size, size)`` uint8, north up, area-averaged (cv2's
    ``INTER_AREA``).

    Only the known part is resampled: ``H`` cells map onto ``size`` pixels in blocks of
    ``H / g`` cells and ``size / g`` pixels (``g = gcd(H, size)``), each block's weights the
    same, so the blocks round the known window are resized alone, to the same bytes, and
    the rest, all unknown, is 128 (a 40 m map's 1568 x 1568 cells: 1.3 ms instead of 4.9)."""
    cells = map_chw[0]
    h, w = cells.shape
    ph, pw = h // math.gcd(h, size), w // math.gcd(w, size)  # cells per block
    qh, qw = size * ph // h, size * pw // w  # pixels per block
    rows, cols = known_window(cells, margin_cells=0)
    # the known rows counted in the north-up image (rows flipped)
    b0, b1 = (h - rows.stop) // ph, -(-(h - rows.start) // ph)
    c0, c1 = cols.start // pw, -(-cols.stop // pw)
    small = np.full((size, size), UNKNOWN, np.uint8)
    crop = cells[::-1][b0 * ph : b1 * ph, c0 * pw : c1 * pw]
    small[b0 * qh : b1 * qh, c0 * qw : c1 * qw] = cv2.resize(
        crop, ((c1 - c0) * qw, (b1 - b0) * qh), interpolation=cv2.INTER_AREA
    )
    return small[None]


def egocentric_map(
    map_chw: np.ndarray, pose: np.ndarray, size: int, extent_m: float, resolution_m: float
) -> np.ndarray:
    """``(1, size, size)`` uint8 window of ``extent_m`` around the robot at ``pose``
    (``[x_m, y_m, heading_rad]``, map frame), robot at the centre facing up; outside the
    map is unknown (128)."""
    h, w = map_chw.shape[1:]
    x, y, th = (float(v) for v in pose[:3])
    # map cell coordinates of the robot (column, row with rows growing with y)
    cx = x / resolution_m + w / 2.0
    cy = y / resolution_m + h / 2.0
    scale = size / (extent_m / resolution_m)
    # output pixel (u, v): v grows downwards; robot at the centre facing up (-v)
    rot = math.pi / 2 - th
    c, s = math.cos(rot), math.sin(rot)
    m = np.array([[c * scale, -s * scale, 0.0], [-s * scale, -c * scale, 0.0]])
    m[:, 2] = np.array([size / 2, size / 2]) - m[:, :2] @ np.array([cx, cy])
    out = cv2.warpAffine(
        map_chw[0],
        m,
        (size, size),
        flags=cv2.INTER_AREA,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=128,
    )
    return out[None].astype(np.uint8)


def normalize_pose(pose: np.ndarray, half_extent_m: float) -> np.ndarray:
    """``[x / half_extent, y / half_extent, cos(heading), sin(heading)]``, float32."""
    x, y, th = (float(v) for v in pose[:3])
    return np.clip(
        np.array([x / half_extent_m, y / half_extent_m, math.cos(th), math.sin(th)], np.float32),
        -1,
        1,
    )


class DownsampledMap(gym.ObservationWrapper):
    """The map area-averaged to ``(1, size, size)`` uint8 (north up)."""

    def __init__(self, env: gym.Env, size: int = 64) -> None:
        super().__init__(env)
        if size < 36:
            raise ValueError("size must be >= 36 for SB3's CNN")
        self.size = size
        self.observation_space = _with_map_space(env, size)

    def observation(self, obs: dict) -> dict:
        return {**obs, "map": downsample_map(obs["map"], self.size)}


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
        res = self.unwrapped.map_resolution_m
        return {
            **obs,
            "map": egocentric_map(obs["map"], obs["pose"], self.size, self.extent_m, res),
        }


class NormalizedPose(gym.ObservationWrapper):
    """``pose`` as ``[x / half_extent, y / half_extent, cos(heading), sin(heading)]``."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        sub = dict(env.observation_space.spaces)
        sub["pose"] = spaces.Box(-1.0, 1.0, (4,), np.float32)
        self.observation_space = spaces.Dict(sub)

    def observation(self, obs: dict) -> dict:
        return {**obs, "pose": normalize_pose(obs["pose"], self.unwrapped.half_extent_m)}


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
        path = self.folder / f"episode-{self.episode}.mp4"
        write_video(self.frames, path, self.fps)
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
