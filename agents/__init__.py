"""Exploration policies that see only what the env observes, with SB3's ``predict`` signature.

* :class:`ColourSequenceAgent`: the thesis planner (the reference).
* :class:`NearestFrontierAgent`: the classic frontier baseline (explore_lite's rules).
* :class:`RandomAgent`: random targets, a floor.

:func:`make_agent` builds one by name (``reference``, ``frontier``, ``random``).
"""

from __future__ import annotations

from typing import Any

from reflex_gym.agents.base import MapAgent, MapView
from reflex_gym.agents.colour_sequence import ColourSequenceAgent
from reflex_gym.agents.frontier import NearestFrontierAgent
from reflex_gym.agents.random_agent import RandomAgent

__all__ = [
    "AGENTS",
    "ColourSequenceAgent",
    "MapAgent",
    "MapView",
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


def make_agent(name: str, **kwargs: Any) -> MapAgent:
    """A scripted agent by name; ``kwargs`` go to its constructor."""
    if name not in AGENTS:
        raise ValueError(f"unknown agent {name!r}; available: {', '.join(AGENTS)}")
    return AGENTS[name](**kwargs)
