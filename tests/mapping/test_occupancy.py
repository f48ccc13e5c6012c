import math

import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    OccupancyGrid,
    bresenham_cells,
)
from reflex_gym.scan import Scan


def small_grid(**kw):
    return OccupancyGrid(20, 20, 0.1, origin_x_m=0.0, origin_y_m=0.0, **kw)


def thesis_grid(**kw):
    """A grid with the thesis's update rule (Bresenham lines, sticky hits)."""
    return small_grid(rule="thesis", **kw)


def test_default_grid_is_the_thesis_map():
    g = OccupancyGrid()
    assert g.shape == (800, 800) and g.resolution_m == 0.05
    assert (g.cells == UNKNOWN).all()
    assert g.cell_of(0.0, 0.0) == (400, 400)  # map origin at the centre
    assert (int(OCCUPIED), int(UNKNOWN), int(FREE)) == (0, 128, 255)


def test_single_beam_marks_known_cells():
    g = thesis_grid()
    g.update_ranges(np.array([0.5]), np.array([0.0]), Pose2D(0.05, 0.05, 0.0))
    free = {tuple(c) for c in np.argwhere(g.cells == FREE)}
    occ = {tuple(c) for c in np.argwhere(g.cells == OCCUPIED)}
    assert free == {(0, 0), (0, 1), (0, 2), (0, 3), (0, 4)}
    assert occ == {(0, 5)}


def test_heading_rotates_beams_eq_3_12_3_13():
    g = thesis_grid()
    # beam at +90 deg in the sensor frame with the sensor turned -90 deg: points along +x
    g.update_ranges(np.array([0.5]), np.array([math.pi / 2]), Pose2D(0.05, 0.05, -math.pi / 2))
    assert {tuple(c) for c in np.argwhere(g.cells == OCCUPIED)} == {(0, 5)}


def test_no_return_clears_to_max_range_and_marks_nothing():
    g = small_grid()
    g.update_ranges(np.array([np.inf]), np.array([0.0]), Pose2D(0.05, 0.05, 0.0), max_range_m=0.75)
    # end point x = 0.05 + 0.75 = 0.80 m lies in cell 8, which a no-return line includes
    assert {tuple(c) for c in np.argwhere(g.cells == FREE)} == {(0, i) for i in range(9)}
    assert not (g.cells == OCCUPIED).any()


def test_full_scan_matches_reference_bresenham():
    rng = np.random.default_rng(0)
    ranges = np.round(rng.uniform(0.2, 12.0, 541), 2)
    ranges[::37] = np.inf
    scan = Scan(ranges, np.zeros(541, bool))
    pose = Pose2D(0.37, -0.81, 0.6)
    g = OccupancyGrid(400, 400, 0.05, rule="thesis")
    g.update(scan, pose, max_range_m=10.0)
    expected = np.full((400, 400), UNKNOWN, np.uint8)
    c0 = g.cell_of(pose.x_m, pose.y_m)
    hits = []
    for r, a in zip(ranges, scan.angles_rad, strict=True):
        hit = r <= 10.0
        rr = r if hit else 10.0
        end = g.cell_of(
            pose.x_m + rr * math.cos(pose.heading_rad + a),
            pose.y_m + rr * math.sin(pose.heading_rad + a),
        )
        line = bresenham_cells(c0[1], c0[0], end[1], end[0])
        if hit:
            line = line[:-1]
            hits.append(end)
        for x, y in line:
            if 0 <= x < 400 and 0 <= y < 400:
                expected[y, x] = FREE
    for iy, ix in hits:
        if 0 <= ix < 400 and 0 <= iy < 400:
            expected[iy, ix] = OCCUPIED
    assert np.array_equal(g.cells, expected)


def test_the_thesis_rule_keeps_occupied_cells_by_default():
    for sticky, expected in ((True, OCCUPIED), (False, FREE)):
        g = thesis_grid(sticky_occupied=sticky)
        g.update_ranges(np.array([0.5]), np.array([0.0]), Pose2D(0.05, 0.05, 0.0))
        g.update_ranges(np.array([1.0]), np.array([0.0]), Pose2D(0.05, 0.05, 0.0))
        assert g.cells[0, 5] == expected
        assert g.cells[0, 10] == OCCUPIED


def test_a_hit_is_not_erased_by_a_neighbouring_beam_of_the_same_scan():
    g = thesis_grid(sticky_occupied=False)
    # beam 0 ends at cell (0, 5); beam 1 passes through it to (0, 9)
    g.update_ranges(np.array([0.5, 0.9]), np.array([0.0, 0.0]), Pose2D(0.05, 0.05, 0.0))
    assert g.cells[0, 5] == OCCUPIED


def test_bad_pose_is_refused():
    with pytest.raises(ValueError, match="finite"):
        small_grid().update_ranges(np.array([1.0]), np.array([0.0]), Pose2D(math.nan, 0, 0))


def test_mark_free_rectangle_marks_exactly_the_cell_centres_inside():
    grid = OccupancyGrid(100, 100, 0.05)
    grid.cells[50, 50] = OCCUPIED
    cx, cy, th, length, width = 0.12, -0.03, math.radians(30.0), 0.5, 0.4
    v0 = grid.version
    n = grid.mark_free_rectangle(cx, cy, th, length, width)
    iy, ix = np.mgrid[0:100, 0:100]
    px = grid.origin_x_m + (ix + 0.5) * 0.05 - cx
    py = grid.origin_y_m + (iy + 0.5) * 0.05 - cy
    inside = (np.abs(np.cos(th) * px + np.sin(th) * py) <= length / 2) & (
        np.abs(-np.sin(th) * px + np.cos(th) * py) <= width / 2
    )
    assert inside[50, 50]  # the occupied cell lies inside and is kept
    assert grid.cells[50, 50] == OCCUPIED
    expected_free = inside.copy()
    expected_free[50, 50] = False
    np.testing.assert_array_equal(grid.cells == FREE, expected_free)
    assert n == expected_free.sum() and 60 < n < 90  # 0.2 m^2 / 0.0025 m^2 = 80 cells
    assert grid.version == v0 + 1
    assert grid.mark_free_rectangle(cx, cy, th, length, width) == 0
    assert grid.version == v0 + 1  # nothing changed, no new version
    with pytest.raises(ValueError, match="finite"):
        grid.mark_free_rectangle(float("nan"), 0.0, 0.0, 0.5, 0.4)


def test_mark_free_rectangle_may_clear_occupied_cells_inside():
    grid = OccupancyGrid(100, 100, 0.05)
    grid.cells[50, 50] = OCCUPIED  # inside the rectangle
    grid.cells[50, 60] = OCCUPIED  # 0.5 m off: outside
    n = grid.mark_free_rectangle(0.0, 0.0, 0.0, 0.3, 0.3, clear_occupied=True)
    assert grid.cells[50, 50] == FREE and grid.cells[50, 60] == OCCUPIED
    assert n == 36  # the 6 x 6 cell centres inside, the occupied one among them
