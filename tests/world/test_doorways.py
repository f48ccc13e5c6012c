"""Doors on a map: as wide as they are, or narrowed by occupied marks in the opening."""

import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.world.building import building_raster
from reflex_gym.world.doorways import doorway_reports


def _truth_map(seed: int):
    """The floor of ``seed`` and a map of it drawn from its raster, in the world frame."""
    b = building_raster(seed)
    f = b.frame
    grid = OccupancyGrid(f.width_cells, f.height_cells, f.resolution_m, f.origin_x_m, f.origin_y_m)
    grid.cells[:] = np.choose(b.cells, [FREE, OCCUPIED, UNKNOWN]).astype(np.uint8)
    return b, grid


def test_a_map_drawn_from_the_floor_shows_every_door_open_and_every_mark_true():
    b, grid = _truth_map(900000)
    reports = doorway_reports(grid, Pose2D(0.0, 0.0, 0.0), b)
    assert len(reports) == len(b.doors) >= 10
    for r in reports:
        assert r.seen and r.occupied_in_opening == 0 and r.narrowed_m == 0.0
        assert r.free_width_m == pytest.approx(r.door.width_m, abs=1e-9)
        assert r.occupied_near == r.occupied_near_true > 0  # the jambs' wall cells
        assert not r.driven_through
    # a door a wall's end overlaps by a cell is drawn that much narrower: so is its map
    b, grid = _truth_map(900002)
    r = doorway_reports(grid, Pose2D(0.0, 0.0, 0.0), b)[5]
    assert r.true_width_m == pytest.approx(r.door.width_m - 0.05) and r.narrowed_m == 0.0


def test_a_cell_marked_in_the_opening_narrows_the_door_and_is_counted_wrong():
    b, grid = _truth_map(900000)
    d = b.doors[0]
    assert d.along == "x"
    # a grazing beam's mark one cell in from the left jamb, on the opening's middle line
    y = (d.y0 + d.y1) / 2
    grid.cells[grid.cell_of(d.x0 + 0.075, y)] = OCCUPIED
    # and the robot's path through the door
    path = [((d.x0 + d.x1) / 2, d.y0 - 0.5 + k * 0.01) for k in range(101)]
    r = doorway_reports(grid, Pose2D(0.0, 0.0, 0.0), b, path)[0]
    assert r.occupied_in_opening == 1 and r.occupied_near == r.occupied_near_true + 1
    # the free run now starts after the marked cell: 2 cells (0.10 m) narrower
    assert r.narrowed_m == pytest.approx(0.10, abs=0.011)
    assert r.driven_through
    unseen = grid.cells.copy()
    grid.cells[:] = UNKNOWN
    r = doorway_reports(grid, Pose2D(0.0, 0.0, 0.0), b)[0]
    assert not r.seen and r.free_width_m == 0.0
    grid.cells[:] = unseen


def test_the_map_frame_may_lie_anywhere_in_the_world():
    # the same map in a frame turned a quarter and shifted by whole cells (so its cells are
    # the floor's, resampled exactly): the same reports
    b, grid = _truth_map(900003)
    grid.cells[
        grid.cell_of((b.doors[2].x0 + b.doors[2].x1) / 2, (b.doors[2].y0 + b.doors[2].y1) / 2)
    ] = OCCUPIED
    f = b.frame
    frame = Pose2D(f.origin_x_m + 3.0, f.origin_y_m - 2.0, np.pi / 2)  # the map frame in the world
    moved = OccupancyGrid(1800, 1800, 0.05)
    iy, ix = np.mgrid[0 : moved.shape[0], 0 : moved.shape[1]]
    world = frame.transform_points(np.column_stack(moved.frame.centre_of(iy.ravel(), ix.ravel())))
    ty, tx = grid.frame.cells_of(world)
    inside = (ty >= 0) & (ty < grid.shape[0]) & (tx >= 0) & (tx < grid.shape[1])
    flat = moved.cells.reshape(-1)
    flat[inside] = grid.cells[ty[inside], tx[inside]]
    assert inside.sum() == grid.cells.size  # every cell of the floor's map moved over
    a = doorway_reports(grid, Pose2D(0.0, 0.0, 0.0), b)
    c = doorway_reports(moved, frame, b)
    assert c == a
    assert sum(r.occupied_in_opening for r in c) == 1 and c[2].occupied_in_opening == 1
