"""What the command modules share: the error type, and reading worlds, poses and noise from
the command line."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path

from reflex_gym.geometry import Pose2D, wrap_angle
from reflex_gym.sim.s300 import S300NoiseModel
from reflex_gym.world.load import load_world
from reflex_gym.world.model import World

__all__ = [
    "CliError",
    "finite_float",
    "load_world_arg",
    "noise_from_args",
    "non_negative_float",
    "non_negative_int",
    "output_dir",
    "output_file",
    "pose_from_args",
    "positive_float",
    "positive_int",
    "thesis_frame",
]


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


def _blocking_file(path: Path) -> Path | None:
    """The first existing ancestor of ``path`` that is not a folder, if any."""
    for parent in reversed(path.parents):
        if parent.exists() and not parent.is_dir():
            return parent
    return None


def output_dir(value: str) -> str:
    """argparse type of an output folder (``--out DIR``): refused at once, with the reason,
    when a file stands where the folder or one of its parents must be."""
    path = Path(value)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{value} is a file, not a folder")
    blocker = _blocking_file(path)
    if blocker is not None:
        raise argparse.ArgumentTypeError(f"cannot make folder {value}: {blocker} is a file")
    return value


def output_file(value: str) -> str:
    """argparse type of an output file (``--out FILE``): refused at once when it names a
    folder or a file stands where one of its folders must be."""
    path = Path(value)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{value} is a folder, not a file")
    blocker = _blocking_file(path)
    if blocker is not None:
        raise argparse.ArgumentTypeError(f"cannot write {value}: {blocker} is a file")
    return value


def _integer(value: str) -> int:
    try:
        return int(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a whole number") from None


def _number(value: str) -> float:
    try:
        out = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{value!r} is not a number") from None
    if not math.isfinite(out):
        raise argparse.ArgumentTypeError(f"{value!r} is not a finite number")
    return out


def positive_int(value: str) -> int:
    """argparse type: a whole number of at least 1."""
    out = _integer(value)
    if out < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {out}")
    return out


def non_negative_int(value: str) -> int:
    """argparse type: a whole number of at least 0 (seeds)."""
    out = _integer(value)
    if out < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {out}")
    return out


def positive_float(value: str) -> float:
    """argparse type: a finite number above 0."""
    out = _number(value)
    if out <= 0:
        raise argparse.ArgumentTypeError(f"must be above 0, got {value}")
    return out


def non_negative_float(value: str) -> float:
    """argparse type: a finite number of 0 or more."""
    out = _number(value)
    if out < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
    return out


def finite_float(value: str) -> float:
    """argparse type: a finite number (coordinates)."""
    return _number(value)
