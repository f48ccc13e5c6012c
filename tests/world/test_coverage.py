import math

import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import (
    OccupancyGrid,
)
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.coverage import coverage_report
from reflex_gym.world.raster import rasterize_world


def test_coverage_of_a_full_noiseless_survey(room):
    raster = rasterize_world(room)
    sensor = SimulatedS300(room, noise=S300NoiseModel.noiseless())
    g = OccupancyGrid(200, 200, 0.05)
    start = Pose2D(0.0, 0.0, 0.0)
    for th in (0.0, math.pi):
        g.update(
            sensor.scan_at(Pose2D(0.0, 0.0, th)), start.inverse().compose(Pose2D(0.0, 0.0, th))
        )
    cov = coverage_report(g, raster, start)
    assert cov.searched_fraction > 0.97
    assert cov.occupied_precision == 1.0
    assert cov.occupied_recall > 0.97
    assert cov.false_free_fraction < 0.01  # Bresenham steps into wall cells near corners
    assert cov.free_area_m2 == pytest.approx(16.0, rel=0.03)
    empty = coverage_report(OccupancyGrid(200, 200, 0.05), raster, start)
    assert empty.searched_fraction == 0.0 and empty.occupied_recall == 0.0
