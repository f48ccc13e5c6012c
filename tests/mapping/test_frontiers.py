import numpy as np

from reflex_gym.mapping.frontiers import without_obstacle_interiors


def test_obstacle_interiors_are_not_frontiers():
    cells = np.full((30, 30), 255, np.uint8)
    cells[:, 25:] = 128  # unexplored space reaching the edge: a real frontier
    cells[8:16, 8:16] = 0  # a box ...
    cells[9:15, 9:15] = 128  # ... whose inside nobody sees
    cells[8, 11] = 255  # a hole a grazing beam left in its face
    unknown = cells == 128
    kept = without_obstacle_interiors(unknown, cells == 0)
    assert not kept[9:15, 9:15].any()
    assert kept[:, 25:].all()
    # a pocket bounded by free space is still unexplored
    cells[20:23, 4:7] = 128
    kept = without_obstacle_interiors(cells == 128, cells == 0)
    assert kept[20:23, 4:7].all()
