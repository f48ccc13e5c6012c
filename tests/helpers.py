"""Small worlds with closed-form answers, shared by the tests."""

from __future__ import annotations

import os

import numpy as np
import pytest

from reflex_gym.agents import ColourSequenceAgent
from reflex_gym.geometry import Pose2D
from reflex_gym.hardware.arduino.simavr import firmware_built
from reflex_gym.mapping.occupancy import FREE, OCCUPIED
from reflex_gym.world.model import Reflector, World
from reflex_gym.world.raster import rasterize_world


def square_room(half_m: float = 2.0, reflectors: tuple[Reflector, ...] = ()) -> World:
    """An empty square room [-half, half]^2 with the start at the origin."""
    h = half_m
    ring = np.array([[-h, -h], [h, -h], [h, h], [-h, h], [-h, -h]], dtype=float)
    return World(
        name="square",
        description="test room",
        walls=(ring,),
        reflectors=reflectors,
        start_pose=Pose2D(0.0, 0.0, 0.0),
    )


def fill_map_from_truth(rs, world: World) -> np.ndarray:
    """Fill the map of robot system ``rs`` with ``world``'s ground truth, as if explored: its
    free space reachable from the start FREE, its walls OCCUPIED, the rest as it was. Returns
    the world-frame centres (N, 2) of the map's cells, row-major."""
    truth = rasterize_world(world, robot_radius_m=0.2)
    g = rs.sensing.grid
    iy, ix = np.mgrid[0 : g.shape[0], 0 : g.shape[1]]
    wxy = rs.map_in_world.transform_points(
        np.column_stack(g.frame.centre_of(iy.ravel(), ix.ravel()))
    )
    ty, tx = truth.frame.cells_of(wxy)
    inside = (ty >= 0) & (ty < truth.shape[0]) & (tx >= 0) & (tx < truth.shape[1])
    cells = g.cells.ravel()
    free = np.zeros(len(cells), bool)
    occ = np.zeros(len(cells), bool)
    free[inside] = truth.free_connected[ty[inside], tx[inside]]
    occ[inside] = truth.occupied[ty[inside], tx[inside]]
    cells[free], cells[occ] = FREE, OCCUPIED
    g.cells[...] = cells.reshape(g.shape)
    g.version += 1
    return wxy


def square_room_ranges(
    x: float, y: float, heading: float, angles: np.ndarray, half_m: float
) -> np.ndarray:
    """Closed-form range from (x, y) along heading + angles to the walls of ``square_room``."""
    a = heading + angles
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (half_m - x) / c, np.where(c < 0, (-half_m - x) / c, np.inf))
        ty = np.where(s > 0, (half_m - y) / s, np.where(s < 0, (-half_m - y) / s, np.inf))
    return np.minimum(tx, ty)


#: marks tests that run the real firmware in simavr; CI builds the firmware and sets
#: REFLEX_REQUIRE_FIRMWARE=1, so there they fail instead of skipping when the build is missing
needs_firmware = pytest.mark.skipif(
    not firmware_built() and not os.environ.get("REFLEX_REQUIRE_FIRMWARE"),
    reason="firmware not built: make -C hardware/firmware firmware harness",
)


class InterruptedAgent(ColourSequenceAgent):
    """The reference agent, with Ctrl-C pressed during its second decision."""

    def decide(self, view, memory):
        if len(self.decision_times_s) >= 1:
            raise KeyboardInterrupt
        return super().decide(view, memory)
