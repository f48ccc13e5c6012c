import math

import numpy as np
import pytest

from reflex_gym.mapping.grid_search import GroundDistanceSearch, ground_distance_cells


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


def _rooms(seed: int, n: int = 60) -> np.ndarray:
    """A random grid of crossable cells: boxes knocked out of an open square."""
    rng = np.random.default_rng(seed)
    ok = np.ones((n, n), bool)
    for _ in range(25):
        y, x = rng.integers(0, n, 2)
        ok[y : y + rng.integers(1, 12), x : x + rng.integers(1, 12)] = False
    ok[n // 2, n // 2] = True
    return ok


@pytest.mark.parametrize("seed", range(4))
def test_a_ground_distance_search_grown_in_steps_settles_the_costs_of_the_full_search(seed):
    ok = _rooms(seed)
    start = (30, 30)
    full = ground_distance_cells(ok, start)
    search = GroundDistanceSearch(ok, start)
    for limit in (0.0, 3.5, 10.0, 22.25, 40.0):
        search.expand(limit)
        settled = search.settled
        # settled: exactly the cells the full search gives a cost up to the limit
        np.testing.assert_array_equal(settled, full <= limit)
        np.testing.assert_array_equal(search.cost_cells[settled], full[settled])
        # every cell not settled yet costs at least what the search says
        assert (full[~settled] >= search.frontier_cells).all()
    search.expand()
    np.testing.assert_array_equal(search.cost_cells, full)
    assert search.frontier_cells == math.inf


def test_the_bucket_search_at_bucket_edges_with_a_wide_wavefront():
    """Limits on the buckets' edges (whole costs) and on diagonal costs, a start on a cell
    it may not cross, and a front of thousands of cells (the buckets grow): the same costs
    as the full search, settled exactly up to each limit."""
    ok = np.ones((300, 300), bool)
    ok[150, 150] = False  # the start: it may start there, not come back
    ok[100:110, 50:250] = False
    full = ground_distance_cells(ok, (150, 150))
    search = GroundDistanceSearch(ok, (150, 150))
    for limit in (0.0, 1.0, math.sqrt(2.0), 2.0, 3 * math.sqrt(2.0), 7.0, 7.0 + 1e-12, 120.0):
        search.expand(limit)
        np.testing.assert_array_equal(search.settled, full <= limit)
        np.testing.assert_array_equal(search.cost_cells[search.settled], full[full <= limit])
        assert (full[~search.settled] >= search.frontier_cells).all()
    search.expand()
    np.testing.assert_array_equal(search.cost_cells, full)
    assert np.isfinite(full).sum() > 80_000


def test_a_ground_distance_search_from_nowhere_reaches_nothing():
    search = GroundDistanceSearch(np.ones((4, 4), bool), None)
    search.expand()
    assert np.isinf(search.cost_cells).all() and not search.settled.any()
    with pytest.raises(ValueError, match="outside"):
        GroundDistanceSearch(np.ones((4, 4), bool), (4, 0))


@pytest.mark.parametrize("seed", range(3))
def test_astar_in_a_reused_workspace_finds_the_fresh_search_path_and_leaves_it_clean(seed):
    from reflex_gym.mapping.grid_search import SearchWorkspace, astar_path, weighted_search

    ok = _rooms(seed)
    cost = (1.0 + 4.0 * np.random.default_rng(seed).random(ok.shape)).astype(np.float32)
    ws = SearchWorkspace(ok.shape)
    free = np.argwhere(ok)
    rng = np.random.default_rng(seed + 10)
    for _ in range(12):
        goal = tuple(int(v) for v in free[rng.integers(len(free))])
        path = astar_path(ok, cost, (30, 30), goal, ws)
        _, parent, found = weighted_search(ok, cost, 30, 30, goal[0], goal[1])
        want = []
        i = goal[0] * ok.shape[1] + goal[1]
        while found and i >= 0:
            want.append(i)
            i = parent[i]
        assert path.tolist() == want
        assert np.isinf(ws.g).all() and (ws.parent == -1).all() and not ws.closed.any()
    # the same workspace serves a smaller grid of another shape (a known window that moved)
    sub_ok, sub_cost = np.ascontiguousarray(ok[5:, 3:]), np.ascontiguousarray(cost[5:, 3:])
    free = np.argwhere(sub_ok)
    for _ in range(6):
        goal = tuple(int(v) for v in free[rng.integers(len(free))])
        fresh = astar_path(sub_ok, sub_cost, (25, 27), goal)
        assert astar_path(sub_ok, sub_cost, (25, 27), goal, ws).tolist() == fresh.tolist()
        assert np.isinf(ws.g).all() and (ws.parent == -1).all() and not ws.closed.any()
    with pytest.raises(ValueError, match="workspace"):
        astar_path(np.pad(ok, 1), np.pad(cost, 1), (0, 0), (1, 1), ws)


def test_the_shared_workspace_grows_with_the_window():
    from reflex_gym.mapping import grid_search
    from reflex_gym.mapping.grid_search import SearchWorkspace

    grid_search._SHARED.workspace = None  # as in a fresh thread
    a = SearchWorkspace.shared((100, 100))
    assert a.capacity >= 100 * 100
    assert SearchWorkspace.shared((90, 110)) is a  # 9,900 cells fit: the same arrays
    b = SearchWorkspace.shared((200, 200))
    assert b is not a and b.capacity >= 200 * 200
    assert SearchWorkspace.shared((100, 100)) is b


@pytest.mark.parametrize("seed", range(4))
def test_view_cell_is_the_nearest_allowed_cell_in_sight_the_first_in_row_major_among_equals(seed):
    from reflex_gym.mapping.grid_search import line_avoids, view_cell

    rng = np.random.default_rng(seed)
    h, w = 60, 70
    free = rng.random((h, w)) > 0.15
    allowed = free & (rng.random((h, w)) > 0.7)
    for _ in range(20):
        ty, tx = int(rng.integers(0, h)), int(rng.integers(0, w))
        radius = float(rng.uniform(2.0, 25.0))
        # by brute force: every allowed cell in range that sees the target, by (d^2, row, col)
        seen = [
            ((y - ty) ** 2 + (x - tx) ** 2, y, x)
            for y in range(h)
            for x in range(w)
            if allowed[y, x]
            and (y - ty) ** 2 + (x - tx) ** 2 <= radius * radius
            and line_avoids(free, False, y, x, ty, tx)
        ]
        want = min(seen)[1:] if seen else (-1, -1)
        assert tuple(int(v) for v in view_cell(free, allowed, ty, tx, radius)) == want
    with pytest.raises(ValueError, match="radius_cells"):
        view_cell(free, allowed, 3, 3, math.inf)


def test_the_exact_strip_tests_the_cells_the_segment_passes_not_the_line_between_cell_centres():
    # a door 12 cells (0.60 m) wide in a wall along a row; the cells with 0.21 m of
    # clearance (the way back's need) are its middle four, x 1.40-1.60 m. A stretch from
    # x = 1.56 to 1.605 m crosses the wall's row in that band; its far end lies in the cell
    # beyond (centre 1.625 m), so the line between the end cells' centres crosses the row in
    # the cell beside the band (0.175 m). The way back was refused such a door on
    # gen-building-900000 (fast fidelity, the reference agent shut in after 10 moves, 24.3 %).
    from reflex_gym.geometry import GridFrame
    from reflex_gym.mapping.clearance import clearance_from_cells
    from reflex_gym.mapping.grid_search import exact_strip_is_clear, strip_is_clear
    from reflex_gym.mapping.occupancy import FREE, OCCUPIED
    from reflex_gym.robot import RETRACE_MARGIN_M, RobotParameters, SpaceNeeds

    res = 0.05
    cells = np.full((60, 60), FREE, dtype=np.uint8)
    cells[30, :24] = OCCUPIED
    cells[30, 36:] = OCCUPIED  # the door: columns 24-35, x from 1.20 to 1.80 m
    frame = GridFrame(60, 60, res, 0.0, 0.0)
    clr = clearance_from_cells(cells, res)
    needs = SpaceNeeds.of(RobotParameters()).tight(RETRACE_MARGIN_M).along_heading()
    a, b = (1.56, 1.28), (1.605, 1.74)
    assert clr[30, 31] >= needs.drive_m > clr[30, 32]
    cell_a, cell_b = frame.cell_of(*a), frame.cell_of(*b)
    assert not strip_is_clear(clr, cell_a, cell_b, needs, res, front=False)
    assert exact_strip_is_clear(clr, frame, a, b, needs, front=False)
    # a segment that does pass beside the band is refused, and one through the wall
    assert not exact_strip_is_clear(clr, frame, (1.63, 1.28), (1.63, 1.74), needs, front=False)
    assert not exact_strip_is_clear(clr, frame, (0.5, 1.28), (0.5, 1.74), needs, front=False)
    # its front beyond the end is the same rectangle as strip_is_clear's
    assert exact_strip_is_clear(clr, frame, (1.5, 0.5), (1.5, 1.2), needs, front=True)
    # (0.5 m: the body's half length and 1 cm beyond the end reach the wall's row at 1.50 m)
    assert not exact_strip_is_clear(clr, frame, (0.5, 0.5), (0.5, 1.27), needs, front=True)
    assert exact_strip_is_clear(clr, frame, (0.5, 0.5), (0.5, 1.27), needs, front=False)
    ends = frame.cell_of(0.5, 0.5), frame.cell_of(0.5, 1.27)
    assert not strip_is_clear(clr, *ends, needs, res, front=True)
    assert strip_is_clear(clr, *ends, needs, res, front=False)
