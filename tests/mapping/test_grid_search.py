import math

import numpy as np
import pytest

from reflex_gym.mapping.grid_search import ground_distance_cells


def test_ground_distance_is_the_search_astar_uses():
    ok = np.ones((5, 5), bool)
    ok[1:4, 2] = False  # a wall in the middle column, open at the top and bottom rows
    d = ground_distance_cells(ok, (2, 0))
    assert d[2, 1] == 1.0 and d[2, 2] == np.inf
    # around the wall: up 1, diagonal 1 (the corner at (1, 2) may not be cut), along the top
    # row 2, down 2
    assert d[0, 1] == pytest.approx(1 + math.sqrt(2))
    assert d[2, 3] == pytest.approx(5 + math.sqrt(2))
    ok[:, 2] = False
    assert np.isinf(ground_distance_cells(ok, (2, 0))[:, 3:]).all()
