import math

from reflex_gym.world.building import generate_building
from reflex_gym.world.load import load_world
from reflex_gym.world.placement import place_reflectors


def test_place_reflectors_with_a_count():
    world = load_world("thesis-room")
    report = place_reflectors(world, count=5, seed=1)
    assert len(report.reflectors) == 5
    assert math.isfinite(report.worst_gdop) or report.min_visible < 2


def test_placement_covers_a_generated_building():
    world = generate_building(3)  # 594 m^2, 2,900 pixel-edge segments
    report = place_reflectors(world, seed=0)
    assert report.ok, report.summary()
    assert report.min_visible >= 3 and report.p95_gdop <= 3.0
