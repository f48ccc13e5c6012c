"""The ``reflex`` command line: the parser tree and the error handling.

Subcommands (``reflex COMMAND --help`` for each), each in its own module:

* ``reflex explore [--world W] [--agent A]``: explore a world end to end, the main job
  (:mod:`~reflex_gym.apps.explore_command`);
* ``reflex world list|show|generate|check|place`` (:mod:`~reflex_gym.apps.world_commands`);
* ``reflex scan`` / ``reflex map``: the simulated S300, maps from known poses
  (:mod:`~reflex_gym.apps.sim_commands`);
* ``reflex localize``: the thesis's localization experiment
  (:mod:`~reflex_gym.apps.localize_command`);
* ``reflex train`` / ``reflex evaluate``: learned explorers
  (:mod:`~reflex_gym.apps.train_commands`);
* ``reflex s300 record|decode|view``: bring-up tools for a real scanner
  (:mod:`~reflex_gym.apps.s300_commands`);
* ``reflex deploy`` / ``reflex rehearse`` / ``reflex emulate s300``: the robot
  (:mod:`~reflex_gym.apps.robot_commands`).

``WORLD`` is a built-in name, a world file (``.yaml``) or a ROS map_server ``.yaml``.
Poses on the command line are metres and degrees (counter-clockwise), world frame. Errors a
user can cause are printed as ``reflex: error: ...`` with exit status 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from reflex_gym import __version__
from reflex_gym.apps import (
    base_commands,
    explore_command,
    localize_command,
    replay_command,
    robot_commands,
    s300_commands,
    sim_commands,
    train_commands,
    world_commands,
)
from reflex_gym.apps.common import CliError
from reflex_gym.hardware.arduino.base import ArduinoError
from reflex_gym.mapping.map_files import MapFormatError
from reflex_gym.world.format import WorldFormatError
from reflex_gym.world.load import UnknownWorldError

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="reflex", description="reflex-gym: S300 + reflectors exploration"
    )
    p.add_argument("--version", action="version", version=f"reflex-gym {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in (
        explore_command,
        world_commands,
        sim_commands,
        localize_command,
        train_commands,
        s300_commands,
        robot_commands,
        base_commands,
        replay_command,
    ):
        module.add_parsers(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``reflex`` console script; returns the exit code."""
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, or a refused option (argparse printed why)
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command, for saved configs
    try:
        return int(args.func(args))
    except (
        CliError,
        WorldFormatError,
        UnknownWorldError,
        MapFormatError,
        ValueError,
        ConnectionError,  # a serial port that cannot be opened or was lost (S300, Arduino)
        TimeoutError,  # a device that does not answer
        ArduinoError,
    ) as exc:
        print(f"reflex: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("reflex: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except OSError as exc:  # a file that cannot be written or read: disk full, permissions
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"reflex: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
