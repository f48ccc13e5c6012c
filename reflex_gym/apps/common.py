"""What the command modules share: the error type, and reading worlds, poses and noise from
the command line."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence

from reflex_gym.geometry import Pose2D, wrap_angle
from reflex_gym.sim.s300 import S300NoiseModel
from reflex_gym.world.load import load_world
from reflex_gym.world.model import World

__all__ = ["CliError", "load_world_arg", "noise_from_args", "pose_from_args", "thesis_frame"]


class CliError(Exception):
    """An error to report to the user as ``reflex: error: ...`` with exit code 2."""


def load_world_arg(name: str, seed: int = 0) -> World:
    """The world a ``WORLD`` argument names (built-in, world file or ROS map; ``seed`` places
    a ROS map's reflectors)."""
    return load_world(name, seed=seed)


def pose_from_args(values: Sequence[float]) -> Pose2D:
    """``--pose X Y THETA`` (metres, metres, degrees counter-clockwise) as a pose."""
    x, y, theta_deg = (float(v) for v in values)
    if not all(math.isfinite(v) for v in (x, y, theta_deg)):
        raise CliError(f"--pose must be finite numbers, got {list(values)}")
    return Pose2D(x, y, float(wrap_angle(math.radians(theta_deg))))


def noise_from_args(args: argparse.Namespace) -> S300NoiseModel:
    """The scanner noise: ``--noiseless`` or the default model."""
    return S300NoiseModel.noiseless() if args.noiseless else S300NoiseModel()


def thesis_frame(pose: Pose2D) -> tuple[float, float, float]:
    """(X_t cm, Y_t cm, heading deg clockwise) of a REP-103 pose: the thesis's frame, X to the
    right and Y forward of the start (docs/architecture.md, "Frames and units")."""
    return (-100.0 * pose.y_m + 0.0, 100.0 * pose.x_m + 0.0, -math.degrees(pose.heading_rad) + 0.0)
