import pytest

from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.mapping.termination import occupied_map_check


def test_occupied_map_check_closed_and_open_maps():
    g = OccupancyGrid(100, 100, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[:] = UNKNOWN
    g.cells[10:60, 10:70] = OCCUPIED
    g.cells[11:59, 11:69] = FREE  # a 2.9 m x 2.4 m room, closed by a 1-cell wall
    area = 2.9 * 2.4
    closed = occupied_map_check(g, area)
    assert closed.complete and closed.black_fraction > 0.95 and "closed" in closed.reason
    g.cells[30:40, 69] = FREE  # a 50 cm door onto unknown space: 5 % of the outline
    g.cells[30:40, 70:75] = UNKNOWN
    door = occupied_map_check(g, area)
    assert door.complete and 0.85 < door.black_fraction < 0.97
    g.cells[11:59, 69] = FREE  # the whole east wall missing: 2.4 m of the 10.6 m outline
    g.cells[11:59, 70:75] = UNKNOWN
    opened = occupied_map_check(g, area)
    assert not opened.complete and 0.70 < opened.black_fraction < 0.85 and "open" in opened.reason
    wrong = occupied_map_check(g, 2 * area)
    assert not wrong.complete and "vs environment" in wrong.reason
    assert not occupied_map_check(OccupancyGrid(50, 50), 10.0).complete
    with pytest.raises(ValueError):
        occupied_map_check(g, 0.0)


def test_occupied_map_check_needs_black_edges():
    g = OccupancyGrid(100, 100, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[11:59, 11:69] = FREE  # searched but bordered by unknown, not walls
    r = occupied_map_check(g, 2.9 * 2.4)
    assert not r.complete and r.black_fraction < 0.1 and "open" in r.reason
