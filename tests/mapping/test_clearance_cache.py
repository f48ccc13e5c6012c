import math

import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.clearance import (
    CLEARANCE_CAP_M,
    ClearanceCache,
    ObservedMap,
    clearance_from_cells,
    clearance_map,
    fill_specks,
)
from reflex_gym.mapping.occupancy import OCCUPIED, OccupancyGrid, known_window
from reflex_gym.scan import S300_ANGLES_RAD
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.load import load_world


def _scans(world_name: str, poses: list[Pose2D]):
    s300 = SimulatedS300(load_world(world_name))
    for p in poses:
        yield p, s300.scan_at(p, 0.0).ranges_m


@pytest.mark.parametrize("rule", ["evidence", "thesis"])
def test_changed_since_holds_every_changed_cell_and_a_repeat_scan_changes_nothing(rule):
    grid = OccupancyGrid(400, 400, 0.05, rule=rule)
    poses = [Pose2D(-1.0, 0.5, 0.0), Pose2D(0.5, 0.5, 1.0), Pose2D(1.5, -0.5, 2.5)]
    start = grid.version
    history = [grid.cells.copy()]
    for pose, ranges in _scans("thesis-room", poses):
        grid.update_ranges(ranges, S300_ANGLES_RAD, pose)
        history.append(grid.cells.copy())
        last = (pose, ranges)
    assert grid.version == start + 3
    for k in range(3):
        r0, r1, c0, c1 = grid.changed_since(start + k)
        ys, xs = np.nonzero(history[k] != history[-1])
        assert len(ys) and r0 <= ys.min() and ys.max() <= r1 and c0 <= xs.min() and xs.max() <= c1
    # the same scan again changes no cell: the version stays (caches stay valid). With the
    # thesis's rule at once; with the evidence rule once the counts have settled: a repeat
    # adds the same hits and passes to each cell, so whether its hits outweigh its passes
    # changes at most once, and after a while never
    pose, ranges = last
    repeats = 0
    while True:
        before = grid.version
        grid.update_ranges(ranges, S300_ANGLES_RAD, pose)
        if grid.version == before:
            break
        repeats += 1
        assert repeats < 200
    if rule == "thesis":
        assert repeats == 0
    start = grid.version - 3 - repeats
    with pytest.raises(ValueError, match="not older"):
        grid.changed_since(grid.version)
    # a change made by hand that bumps the version: not known
    grid.cells[10, 10] = 0
    grid.version += 1
    assert grid.changed_since(start) is None


def test_the_cache_gives_the_capped_clearance_of_a_full_recomputation():
    grid = OccupancyGrid(400, 400, 0.05)
    cache = ClearanceCache(grid)
    rng = np.random.default_rng(0)
    poses = [Pose2D(-2.0, 0.5, 0.0)] + [
        Pose2D(
            float(rng.uniform(-2.5, 2.5)), float(rng.uniform(0.5, 3.0)), float(rng.uniform(-3, 3))
        )
        for _ in range(12)
    ]
    for pose, ranges in _scans("thesis-room", poses):
        # a narrow fan: each scan changes a small part of the map
        keep = np.abs(S300_ANGLES_RAD) < math.radians(20)
        grid.update_ranges(ranges[keep], S300_ANGLES_RAD[keep], pose)
        full = np.minimum(clearance_map(grid), CLEARANCE_CAP_M)
        got = cache()
        assert got.max() <= CLEARANCE_CAP_M
        np.testing.assert_allclose(got, full, rtol=0, atol=1e-6)
    assert cache.partial_updates > 0 and cache.full_updates >= 1
    # unchanged map: the same array, no work
    before = (cache.partial_updates, cache.full_updates)
    assert cache() is got and (cache.partial_updates, cache.full_updates) == before


def test_an_update_writes_in_place_only_when_no_one_holds_the_previous_map():
    grid = OccupancyGrid(400, 400, 0.05)
    cache = ClearanceCache(grid)
    poses = [Pose2D(-2.0, 0.5, 0.0), Pose2D(-1.0, 1.0, 0.5), Pose2D(1.0, 2.0, 2.0)]
    poses += [Pose2D(0.5, 0.8, -1.0), Pose2D(2.0, 1.5, 3.0)]
    keep = np.abs(S300_ANGLES_RAD) < math.radians(20)
    scans = list(_scans("thesis-room", poses))
    pose, ranges = scans[0]
    grid.update_ranges(ranges, S300_ANGLES_RAD, pose)  # the whole room: later fans are small
    cache()
    for pose, ranges in scans[1:3]:  # nothing held: the same array, written in place
        before = (cache.in_place_updates, cache.partial_updates, id(cache()))
        grid.update_ranges(ranges[keep], S300_ANGLES_RAD[keep], pose)
        got = cache()
        np.testing.assert_allclose(
            got, np.minimum(clearance_map(grid), CLEARANCE_CAP_M), rtol=0, atol=1e-6
        )
        assert cache.partial_updates == before[1] + 1
        assert cache.in_place_updates == before[0] + 1 and id(got) == before[2]
        del got
    for pose, ranges in scans[3:]:  # a caller keeps the map (or a view of it): a new array
        held = cache()
        view = held[100:300, 100:300]
        snapshot = held.copy()
        del held
        n = (cache.in_place_updates, cache.partial_updates)
        grid.update_ranges(ranges[keep], S300_ANGLES_RAD[keep], pose)
        got = cache()
        assert (cache.in_place_updates, cache.partial_updates) == (n[0], n[1] + 1)
        assert got.base is not view.base
        np.testing.assert_array_equal(view, snapshot[100:300, 100:300])
        np.testing.assert_allclose(
            got, np.minimum(clearance_map(grid), CLEARANCE_CAP_M), rtol=0, atol=1e-6
        )
        del got, view


def test_the_cache_says_where_the_free_space_may_have_narrowed_since_it_last_computed():
    g = OccupancyGrid(100, 100, 0.05)
    g.mark_free_rectangle(0.0, 0.0, 0.0, 3.0, 3.0)
    cache = ClearanceCache(g)
    h, w = g.shape
    assert cache.narrowed_box() == (0, h - 1, 0, w - 1)  # nothing computed yet
    before = cache().copy()
    assert cache.narrowed_box() is None
    # cells turning free only widen the passable space
    g.mark_free_rectangle(1.7, 0.0, 0.0, 0.4, 0.4)
    assert cache.narrowed_box() is None
    assert (cache() >= before).all()
    # a beam's hit: the box of the new obstacle cell, 2 cells wider (the 3 x 3 closing)
    iy, ix = g.cell_of(0.52, 0.02)
    x, y = g.cell_centre(iy, ix)
    # (the beam ends 1 cm before the cell's centre: its hit, half a cell further, is there)
    g.update_ranges(np.array([0.29]), np.array([0.0]), Pose2D(x - 0.3, y, 0.0))
    assert g.cells[iy, ix] == OCCUPIED
    assert g.occupied_since(g.version - 1) == (iy, iy, ix, ix)
    assert cache.narrowed_box() == (iy - 2, iy + 2, ix - 2, ix + 2)
    after = cache()
    assert after[iy, ix] == 0.0
    # away from that box every clearance is still at least what it was
    far = np.ones(g.shape, bool)
    cap = int(np.ceil(cache.cap_m / g.resolution_m)) + 3
    far[iy - cap : iy + cap + 1, ix - cap : ix + cap + 1] = False
    assert (after[far] >= before[far]).all()
    assert cache.narrowed_box() is None
    # a change made outside the grid's updates: anywhere
    g.cells[10, 10] = OCCUPIED
    g.version += 1
    assert cache.narrowed_box() == (0, h - 1, 0, w - 1)
    assert g.occupied_since(g.version - 1) is None


def test_a_full_recomputation_reuses_the_array_only_when_no_one_holds_it():
    grid = OccupancyGrid(400, 400, 0.05)
    cache = ClearanceCache(grid)
    scans = list(
        _scans(
            "thesis-room", [Pose2D(-2.0, 0.5, 0.0), Pose2D(1.0, 2.0, 2.0), Pose2D(0.0, 1.0, 1.0)]
        )
    )
    pose, ranges = scans[0]
    grid.update_ranges(ranges, S300_ANGLES_RAD, pose)
    first_id = id(cache())
    # a change the grid's log does not know: a full recomputation, into the same array
    pose, ranges = scans[1]
    grid.update_ranges(ranges, S300_ANGLES_RAD, pose)
    grid.version += 1
    got = cache()
    assert cache.full_updates == 2 and id(got) == first_id
    np.testing.assert_allclose(
        got, np.minimum(clearance_map(grid), CLEARANCE_CAP_M), rtol=0, atol=1e-6
    )
    # held by a caller: the next full recomputation makes a new array, the held one stays
    held, snapshot = got, got.copy()
    del got
    pose, ranges = scans[2]
    grid.update_ranges(ranges, S300_ANGLES_RAD, pose)
    grid.version += 1
    got = cache()
    assert cache.full_updates == 3 and got is not held
    np.testing.assert_array_equal(held, snapshot)
    np.testing.assert_allclose(
        got, np.minimum(clearance_map(grid), CLEARANCE_CAP_M), rtol=0, atol=1e-6
    )
    # the grid grown: a new array of the new shape
    del got, held
    grid.grow(20)
    got = cache()
    assert got.shape == grid.cells.shape
    np.testing.assert_allclose(
        got, np.minimum(clearance_map(grid), CLEARANCE_CAP_M), rtol=0, atol=1e-6
    )


def test_assign_records_the_box_of_the_cells_that_differ_and_of_those_made_occupied():
    grid = OccupancyGrid(64, 48, 0.05)
    cells = grid.cells.copy()
    cells[10:12, 20:23] = 255
    cells[30, 5] = 0
    v = grid.version
    changes = grid.assign(cells)
    assert changes.changed == (10, 30, 5, 22) and changes.occupied == (30, 30, 5, 5)
    assert changes.unknown[0] > changes.unknown[1]
    assert changes.newly_free == 6  # the 2 x 3 cells seen free; the black one is not
    assert grid.version == v + 1
    assert np.array_equal(grid.cells, cells) and grid.cells is not cells
    assert grid.changed_since(v) == (10, 30, 5, 22)
    assert grid.occupied_since(v) == (30, 30, 5, 5)
    # the same cells again: no new version; only frees: an empty occupied box
    assert grid.assign(cells) is None
    assert grid.version == v + 1
    cells[40, 63] = 255  # the last cell of the array: past the 8-cell words
    grid.assign(cells)
    assert grid.changed_since(v + 1) == (40, 40, 63, 63)
    r0, r1, c0, c1 = grid.occupied_since(v + 1)
    assert r0 > r1 and c0 > c1
    cells[10, 20] = 128
    assert grid.assign(cells).unknown == (10, 10, 20, 20)
    with pytest.raises(ValueError, match="uint8 of the grid's shape"):
        grid.assign(cells[:-1])
    with pytest.raises(ValueError, match="uint8 of the grid's shape"):
        grid.assign(cells.astype(np.int16))


@pytest.mark.parametrize("width", [400, 397])  # rows of whole 8-cell words, and not
def test_observed_map_follows_maps_that_come_whole(width):
    # maps as an agent sees them, one after another: each one's capped clearance, filled
    # specks and known window those of a computation from scratch, whatever changed (scans,
    # a cell turned back to unknown, every wall gone), computed again only round the change
    # when the change is small
    grid = OccupancyGrid(width, 400, 0.05)
    observed = ObservedMap()
    rng = np.random.default_rng(3)
    poses = [Pose2D(-2.0, 0.5, 0.0)] + [
        Pose2D(
            float(rng.uniform(-2.5, 2.5)), float(rng.uniform(0.5, 3.0)), float(rng.uniform(-3, 3))
        )
        for _ in range(8)
    ]
    keep = np.abs(S300_ANGLES_RAD) < math.radians(20)
    for k, (pose, ranges) in enumerate(_scans("thesis-room", poses)):
        grid.update_ranges(ranges[keep], S300_ANGLES_RAD[keep], pose)
        cells = grid.cells.copy()
        if k == 5:
            cells[cells == OCCUPIED] = 255  # every wall gone at once
        if k == 6:
            known = np.argwhere(cells != 128)
            cells[tuple(known[0])] = 128  # the first known cell unknown again
        specks = np.argwhere(cells == 255)
        cells[tuple(specks[len(specks) // 3] + 1)] = 128  # a speck to fill, maybe
        before = observed._grid.cells.copy() if k else np.full_like(cells, 128)
        observed.update(cells, 0.05)
        # the cells seen free that were unknown (free ones turned black do not count)
        assert observed.newly_free == np.count_nonzero((cells == 255) & (before == 128))
        # from scratch (a window's distance transform may round the last bit differently)
        full = np.minimum(clearance_from_cells(cells, 0.05), CLEARANCE_CAP_M)
        np.testing.assert_allclose(observed.clearance(), full, rtol=0, atol=1e-6)
        np.testing.assert_array_equal(observed.filled(), fill_specks(cells))
        assert observed.known_window(3) == known_window(cells, 3)
    assert observed.updates["partial"] > 0 and observed.updates["full"] >= 1
    # another shape or cell size: computed afresh
    small = np.full((50, 60), 128, np.uint8)
    small[10:20, 5:9] = 255
    small[10, 5:9] = 0
    observed.update(small, 0.1)
    assert observed.newly_free == 36  # afresh: every free cell
    observed.update(small, 0.1)
    assert observed.newly_free == 0  # the same map: nothing seen
    np.testing.assert_allclose(
        observed.clearance(),
        np.minimum(clearance_from_cells(small, 0.1), CLEARANCE_CAP_M),
        rtol=0,
        atol=1e-6,
    )
    assert observed.known_window(2) == known_window(small, 2)
    with pytest.raises(RuntimeError, match="update"):
        ObservedMap().clearance()
