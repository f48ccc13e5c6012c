import math

from reflex_gym.world.load import load_world
from reflex_gym.world.placement import place_reflectors


def test_place_reflectors_with_a_count():
    world = load_world("thesis-room")
    report = place_reflectors(world, count=5, seed=1)
    assert len(report.reflectors) == 5
    assert math.isfinite(report.worst_gdop) or report.min_visible < 2
