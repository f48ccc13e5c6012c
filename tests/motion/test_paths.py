import itertools
import math

import numpy as np

from reflex_gym.mapping.occupancy import FREE, OCCUPIED, OccupancyGrid
from reflex_gym.motion.paths import plan_path


def test_plan_path_goes_around_a_wall():
    g = OccupancyGrid(120, 120, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[:] = FREE
    g.cells[0, :] = g.cells[-1, :] = g.cells[:, 0] = g.cells[:, -1] = OCCUPIED
    g.cells[0:80, 60] = OCCUPIED  # a wall from the bottom, open at the top
    path = plan_path(g, (1.0, 1.0), (5.0, 1.0), robot_radius_m=0.3)
    assert path is not None and path[0] == (1.0, 1.0) and path[-1] == (5.0, 1.0)
    assert max(y for _, y in path) > 4.0  # went over the wall's end at y = 4 m
    # every leg keeps the robot's radius from the wall
    clear = []
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        for t in np.linspace(0, 1, 50):
            x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
            dx = max(3.0 - x, 0.0, x - 3.05)  # distance to the wall, cells [3.0, 3.05] x [0, 4.0]
            dy = max(y - 4.0, 0.0)
            clear.append(math.hypot(dx, dy) > 0.3)
    assert all(clear)
    g.cells[:, 60] = OCCUPIED
    assert plan_path(g, (1.0, 1.0), (5.0, 1.0), robot_radius_m=0.3) is None
