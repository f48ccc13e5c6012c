import numpy as np
import pytest

from reflex_gym.agents import (
    MapView,
)
from reflex_gym.mapping.clearance import fill_specks
from reflex_gym.mapping.frontiers import frontier_mask
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.robot import RobotParameters

W, G, B = FREE, UNKNOWN, OCCUPIED


RES = 0.05
#: a robot a cell across: reachability of single cells
TINY = RobotParameters(length_m=0.02, width_m=0.02, wheelbase_m=0.01)


def test_fill_specks_and_frontier_mask():
    cells = np.full((9, 9), W, np.uint8)
    cells[4, 4] = G  # a speck
    cells[:, 7:] = G  # real unknown space
    filled = fill_specks(cells)
    assert filled[4, 4] == W and (filled[:, 7:] == G).all()
    f = frontier_mask(filled)
    assert f[:, 6].all() and not f[:, :6].any()


def open_room_view(robot_xy=(0.0, 0.0), size=120, known_half_m=2.0) -> MapView:
    """A map with a known free square of +-known_half_m around the map origin, walls
    around it, unknown outside."""
    cells = np.full((size, size), G, np.uint8)
    c = size // 2
    k = int(known_half_m / RES)
    cells[c - k - 1 : c + k + 1, c - k - 1 : c + k + 1] = B
    cells[c - k : c + k, c - k : c + k] = W
    return MapView(cells, robot_xy[0], robot_xy[1], 0.0, RES)


def test_reachability_targets_and_nearest_target():
    view = open_room_view(known_half_m=2.0)
    reach = Reachability(view.cells, view.frame, view.robot_xy, RobotParameters())
    assert reach.is_target(0.5, 0.5)
    assert not reach.is_target(1.9, 0.0)  # too close to the wall for the body
    assert not reach.is_target(3.0, 0.0)  # unknown
    t = reach.nearest_target(1.95, 0.0, within_m=0.6)
    assert t is not None and reach.is_target(*t)
    assert 1.5 <= t[0] <= 1.65 and abs(t[1]) < 0.06  # the nearest cell with room: 2.0 - 0.37
    assert reach.nearest_target(3.5, 0.0, within_m=0.5) is None
    geo = reach.geodesic_m()
    ly, lx = reach.to_local(1.0, 0.0)
    assert geo[ly, lx] == pytest.approx(1.0, abs=0.06)


def test_reachable_cells_are_exactly_those_with_a_finite_ground_distance():
    """The robot does not squeeze between two cells touching at a corner: the reachable set
    and the ground-distance search agree (a cluster's goal is never at infinite distance)."""
    cells = np.full((20, 20), B, np.uint8)
    cells[:10, :10] = W  # where the robot stands ...
    cells[10:, 10:] = W  # ... and a room touching it at one corner only
    view = MapView(cells, -0.25, -0.25, 0.0, RES)  # the map frame at the grid's centre
    reach = Reachability(cells, view.frame, view.robot_xy, TINY, margin_m=0.0)
    assert reach.traversable[15, 15] and reach.traversable[2, 2]
    finite = np.isfinite(reach.geodesic_m()) & reach.traversable
    assert np.array_equal(reach.reachable, finite)
    assert not reach.reachable[15, 15] and reach.reachable[2, 2]


def test_reachability_admits_exactly_the_cells_the_robot_system_does():
    """Where the robot may stand and turn (and where its strip passes) is decided on the
    exact clearance the robot system plans with, which the reachability keeps for the drive
    check (``clearance_m``): no cell one admits and the other refuses."""
    from reflex_gym.mapping.clearance import clearance_from_cells
    from reflex_gym.robot import SpaceNeeds

    rng = np.random.default_rng(3)
    cells = np.full((160, 160), W, np.uint8)
    cells[[0, -1], :] = B
    cells[:, [0, -1]] = B
    for _ in range(40):  # posts and stretches of wall
        y, x = rng.integers(5, 150, 2)
        cells[y : y + rng.integers(1, 9), x : x + rng.integers(1, 9)] = B
    view = MapView(cells, 0.1, 0.1, 0.0, RES)
    params = RobotParameters()
    reach = Reachability(cells, view.frame, view.robot_xy, params)
    needs = SpaceNeeds.of(params)
    clr = clearance_from_cells(reach.cells, RES, (slice(None), slice(None)))
    free = reach.cells == FREE
    np.testing.assert_allclose(reach.clearance_m, clr, rtol=0, atol=1e-6)
    assert np.array_equal(reach.turnable, (reach.clearance_m >= needs.turn_m) & free)
    strip = (reach.clearance_m >= needs.drive_m) & free
    ry, rx = reach.robot_cell
    far = np.ones_like(strip)
    far[ry - 8 : ry + 9, rx - 8 : rx + 9] = False  # away from the robot's own free disk
    assert np.array_equal(reach.passable & far, strip & far)


def test_the_nearest_cell_of_a_box_is_the_one_argmin_over_its_cells_gives():
    from reflex_gym.mapping.reachability import _nearest_in_box

    rng = np.random.default_rng(3)
    for _ in range(3000):
        h, w = (int(v) for v in rng.integers(1, 20, 2))
        mask = rng.random((h, w)) < rng.choice([0.02, 0.2, 0.6])
        y0, x0 = int(rng.integers(0, h)), int(rng.integers(0, w))
        y1, x1 = int(rng.integers(y0 + 1, h + 1)), int(rng.integers(x0 + 1, w + 1))
        ly, lx = int(rng.integers(-4, h + 4)), int(rng.integers(-4, w + 4))
        ys, xs = np.nonzero(mask[y0:y1, x0:x1])
        want = (-1, -1)
        if len(ys):  # the first nearest in row-major order
            i = int(np.argmin((ys + y0 - ly) ** 2 + (xs + x0 - lx) ** 2))
            want = (int(ys[i]) + y0, int(xs[i]) + x0)
        got = _nearest_in_box(mask, y0, y1, x0, x1, ly, lx)
        assert (int(got[0]), int(got[1])) == want


def test_the_robot_systems_clearance_gives_the_same_reachability():
    # the env hands Reachability the robot system's capped clearance map instead of having
    # it computed again: the same cells are passable, turnable and reachable, the same
    # frontier clusters get the same goals, and the clearance agrees up to the cap
    from reflex_gym.agents import NearestFrontierAgent
    from reflex_gym.envs.explore import ExploreEnv
    from reflex_gym.mapping.clearance import CLEARANCE_CAP_M
    from reflex_gym.mapping.frontiers import frontier_clusters

    params = RobotParameters()
    env = ExploreEnv("generate:building", fidelity="fast")
    agent = NearestFrontierAgent()
    obs, _ = env.reset(seed=5)
    for i in range(4):
        action, _ = agent.predict(obs, None, np.array([i == 0]), True)
        obs, *_ = env.step(action)
        grid, pose = env.system.grid, env.system.robot_pose_map()
        xy = (pose.x_m, pose.y_m)
        plain = Reachability(grid.cells, grid.frame, xy, params, fill_specks=True)
        cached = Reachability(
            grid.cells,
            grid.frame,
            xy,
            params,
            fill_specks=True,
            clearance_m=env.system.clearance(),
        )
        for name in ("passable", "turnable", "connected", "reachable"):
            assert np.array_equal(getattr(plain, name), getattr(cached, name)), (i, name)
        np.testing.assert_array_equal(
            np.minimum(plain.clearance_m, CLEARANCE_CAP_M), cached.clearance_m
        )
        assert [c.goal_xy for c in frontier_clusters(plain)] == [
            c.goal_xy for c in frontier_clusters(cached)
        ]
    with pytest.raises(ValueError, match="shape"):
        Reachability(grid.cells, grid.frame, (0.0, 0.0), params, clearance_m=np.zeros((3, 3)))


def test_the_same_map_from_another_place_is_a_new_reachability_there():
    # Reachability.at (the way back asks it for every earlier stop) shares what does not
    # depend on the robot's place and answers as one made from scratch at the new place
    from reflex_gym.envs.explore import ExploreEnv

    params = RobotParameters()
    env = ExploreEnv("generate:rooms", fidelity="fast")
    env.reset(seed=2)
    grid, pose = env.system.grid, env.system.robot_pose_map()
    here = Reachability(grid.cells, grid.frame, (pose.x_m, pose.y_m), params, fill_specks=True)
    before = (here.robot_cell, here.passable.copy(), here.reachable.copy())
    free = np.argwhere(here.turnable)
    rng = np.random.default_rng(0)
    for ly, lx in free[rng.choice(len(free), 5, replace=False)]:
        xy = here.to_map(int(ly), int(lx))
        moved = here.at(xy)
        fresh = Reachability(grid.cells, grid.frame, xy, params, fill_specks=True)
        assert moved.robot_xy == fresh.robot_xy and moved.robot_cell == fresh.robot_cell
        for name in ("cells", "clearance_m", "passable", "turnable", "connected", "reachable"):
            assert np.array_equal(getattr(moved, name), getattr(fresh, name)), name
        np.testing.assert_array_equal(moved.geodesic_m(), fresh.geodesic_m())
    # the reachability it was made from is as it was
    assert here.robot_cell == before[0]
    assert np.array_equal(here.passable, before[1]) and np.array_equal(here.reachable, before[2])
