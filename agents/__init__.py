"""Exploration policies that see only what the env observes, with SB3's ``predict`` signature.

* :class:`ColourSequenceAgent`: the thesis planner (the reference).
* :class:`NearestFrontierAgent`: the classic frontier baseline (explore_lite's rules).
* :class:`RandomAgent`: random targets, a floor.
* :class:`~reflex_gym.agents.learned.LearnedAgent`: a trained policy behind its observation
  and action interface.

:func:`make_agent` builds one from what a user types: ``reference``, ``frontier``, ``random``,
``learned`` (the policy shipped with the package) or a saved model's path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from reflex_gym.agents.base import MapAgent, MapView
from reflex_gym.agents.colour_sequence import ColourSequenceAgent
from reflex_gym.agents.frontier import NearestFrontierAgent
from reflex_gym.agents.learned import LearnedAgent, ModelLoadError, load_learned_agent
from reflex_gym.agents.random_agent import RandomAgent
from reflex_gym.robot import RobotParameters

__all__ = [
    "AGENTS",
    "ColourSequenceAgent",
    "LearnedAgent",
    "MapAgent",
    "MapView",
    "ModelLoadError",
    "NearestFrontierAgent",
    "RandomAgent",
    "make_agent",
]

#: agent names for the command line
AGENTS: dict[str, type[MapAgent]] = {
    "reference": ColourSequenceAgent,
    "frontier": NearestFrontierAgent,
    "random": RandomAgent,
}


def make_agent(
    spec: str,
    *,
    map_resolution_m: float = 0.05,
    seed: int | None = 0,
    params: RobotParameters | None = None,
) -> MapAgent:
    """An agent from its name or a model's path.

    Args:
        spec: ``reference``, ``frontier`` or ``random`` (the scripted agents), ``learned``
            (the shipped policy), or the path of a saved model (a run folder, or a ``.zip``
            with its ``config.yaml``; :func:`~reflex_gym.agents.learned.load_learned_agent`).
        map_resolution_m: the env's cell size (scripted agents; a learned agent's interface
            says its own).
        seed: seeds the random agent's choices.
        params: the robot.

    Raises:
        ValueError: an unknown name that is not an existing path either (the message lists
            the names); :class:`~reflex_gym.agents.learned.ModelLoadError` for a model that
            cannot be loaded.
    """
    if spec in AGENTS:
        kwargs: dict[str, Any] = {"map_resolution_m": map_resolution_m, "params": params}
        if spec == "random":
            kwargs["seed"] = seed
        return AGENTS[spec](**kwargs)
    if spec != "learned" and not Path(spec).exists():
        raise ValueError(
            f"unknown agent {spec!r}: use one of {', '.join([*AGENTS, 'learned'])} or a saved "
            "model's path"
        )
    return load_learned_agent(spec, params)
