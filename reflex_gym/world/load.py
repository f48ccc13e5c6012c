"""Finding worlds by name or file: the built-in worlds, world files and ROS maps."""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

from reflex_gym.world.format import WorldFormatError, load_world_file
from reflex_gym.world.model import World
from reflex_gym.world.rosmap import world_from_ros_map
from reflex_gym.yaml_lines import LineDict, YamlError, load_yaml_with_lines

__all__ = [
    "BUILTIN_WORLDS",
    "DEFAULT_WORLD",
    "UnknownWorldError",
    "builtin_world_path",
    "load_world",
]

#: Built-in worlds, in the order ``reflex world list`` shows them.
BUILTIN_WORLDS = ("thesis-corridor", "thesis-room", "thesis-obstacles", "thesis-localization")
#: The world the main job explores when none is given.
DEFAULT_WORLD = "thesis-corridor"


class UnknownWorldError(LookupError):
    """Neither a built-in world name nor a readable file."""


def builtin_world_path(name: str) -> Path:
    """Path of the data file of built-in world ``name``."""
    if name not in BUILTIN_WORLDS:
        raise UnknownWorldError(
            f"unknown world {name!r}: built-in worlds are {', '.join(BUILTIN_WORLDS)}; "
            "or give a world file (.yaml) or a ROS map_server .yaml"
        )
    return Path(str(resources.files("reflex_gym.world") / "data" / "worlds" / f"{name}.yaml"))


def load_world(name_or_path: str | Path, seed: int = 0, *, place_reflectors: bool = True) -> World:
    """Load a built-in world by name, a world file, or a ROS map_server ``.yaml``.

    A ``.yaml`` with an ``image`` key is read as a map_server map
    (:func:`reflex_gym.world.rosmap.world_from_ros_map`, reflectors placed with ``seed`` when the
    file does not list them and ``place_reflectors`` is true); otherwise as a world file
    (:mod:`reflex_gym.world.format`).
    """
    text = str(name_or_path)
    if text in BUILTIN_WORLDS:
        world = load_world_file(builtin_world_path(text))
        return _as_builtin(world)
    path = Path(text)
    if not path.exists():
        raise UnknownWorldError(
            f"{text!r} is neither a built-in world ({', '.join(BUILTIN_WORLDS)}) nor an existing file"
        )
    try:
        doc = load_yaml_with_lines(path)
    except YamlError as exc:
        raise WorldFormatError(path, exc.line, "yaml", exc.problem) from exc
    if isinstance(doc, LineDict) and "image" in doc and "reflex_world" not in doc:
        return world_from_ros_map(path, place_reflectors=place_reflectors, seed=seed)
    return load_world_file(path)


def _as_builtin(world: World) -> World:
    return dataclasses.replace(world, source=f"builtin:{world.name}")
