"""Shared fixtures."""

import pytest

from reflex_gym.world.model import World

from .helpers import square_room


@pytest.fixture
def room() -> World:
    return square_room()
