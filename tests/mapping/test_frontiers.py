import math

import numpy as np
import pytest

from reflex_gym.agents import NearestFrontierAgent
from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.frontiers import (
    FrontierCluster,
    LazyFrontierClusters,
    frontier_clusters,
    goals_nearest,
    open_cluster_exists,
    reachable_frontier_exists,
    without_obstacle_interiors,
)
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.robot import RobotParameters, SpaceNeeds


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


def test_the_shadow_of_a_table_on_the_wall_behind_it_is_unexplored_space():
    # a table 0.7 m from a wall: the strip between them is unknown, bounded by black on its
    # two long sides (75 % of its border) and open to the room at both ends; it is not the
    # inside of an obstacle (before: it was dropped, and episodes ended with it unseen)
    cells = np.full((60, 60), 255, np.uint8)
    cells[50, :] = 0  # the wall
    cells[34:36, 15:46] = 0  # the table
    cells[36:50, 15:46] = 128  # its shadow
    kept = without_obstacle_interiors(cells == 128, cells == 0)
    assert kept[36:50, 15:46].all()
    frame = GridFrame.centred(60, 60, RES)
    reach = Reachability(cells, frame, (0.0, -1.2), RobotParameters(), fill_specks=True)
    x_ends = sorted(round(c.frontier_xy[0], 2) for c in frontier_clusters(reach))
    assert x_ends == [round(frame.centre_of(0, 14)[0], 2), round(frame.centre_of(0, 46)[0], 2)]
    # closed at one end, it is open along 12 cells of the other (fewer than 10 without a
    # black neighbour would make it an obstacle's inside)
    cells[36:50, 14] = 0
    assert without_obstacle_interiors(cells == 128, cells == 0)[36:50, 15:46].all()
    cells[36:50, 46] = 0
    cells[41:44, 46] = 255  # a 3-cell hole in a box's face
    assert not without_obstacle_interiors(cells == 128, cells == 0)[36:50, 15:46].any()


RES = 0.05
W, G, B = 255, 128, 0


def room_with_opening(opening_m: float, beyond: str = "unknown") -> tuple[np.ndarray, GridFrame]:
    """A known free 4 x 4 m room around the map origin, walled, with an opening of
    ``opening_m`` in its east wall; unknown space beyond."""
    n = 140
    cells = np.full((n, n), G, np.uint8)
    c, k = n // 2, 40  # the room spans cells c-k .. c+k-1 (+-2 m)
    cells[c - k - 1 : c + k + 1, c - k - 1 : c + k + 1] = B
    cells[c - k : c + k, c - k : c + k] = W
    half = int(round(opening_m / RES / 2))
    cells[c - half : c + half, c + k] = W  # the opening, one wall cell thick
    return cells, GridFrame.centred(n, n, RES)


def clusters(cells, frame, robot_xy=(0.0, 0.0)):
    reach = Reachability(cells, frame, robot_xy, RobotParameters(), fill_specks=True)
    return reach, frontier_clusters(reach)


def test_a_wide_opening_is_a_frontier_with_a_reachable_goal():
    cells, frame = room_with_opening(1.2)
    reach, found = clusters(cells, frame)
    assert len(found) == 1
    (c,) = found
    assert c.size_m == pytest.approx(1.2, abs=0.1)  # the opening's cells
    assert c.frontier_xy[0] == pytest.approx(2.0, abs=0.06)  # in the east wall
    assert c.goal_xy is not None and reach.is_target(*c.goal_xy)
    assert np.hypot(c.goal_xy[0] - c.frontier_xy[0], c.goal_xy[1] - c.frontier_xy[1]) <= 1.0
    assert 1.0 < c.distance_m < 2.5  # along the ground from the origin
    assert reachable_frontier_exists(reach)


def test_a_frontier_too_small_or_with_no_goal_leaves_nothing_reachable():
    cells, frame = room_with_opening(0.3)  # a crack: shorter than the 0.5 m clusters
    reach, found = clusters(cells, frame)
    assert found == [] and not reachable_frontier_exists(reach)
    # an opening seen across a gap the robot cannot pass: its goal is out of reach
    cells, frame = room_with_opening(1.2)
    c = cells.shape[0] // 2
    cells[c - 40 : c + 40, c + 10] = B  # a wall across the room ...
    cells[c - 5 : c + 5, c + 10] = W  # ... with a 0.5 m gap: the robot (0.64 m) does not fit
    reach, found = clusters(cells, frame)
    # no goal near it; a view point on this side of the gap that sees it through the gap
    assert len(found) == 1 and found[0].goal_xy is not None
    goal = found[0].goal_xy
    assert goal[0] < 0.5 and reach.is_target(*goal)
    assert reachable_frontier_exists(reach)
    # once the robot has stopped and looked from there, nothing is left
    assert not reachable_frontier_exists(reach, visited_xy=[goal])
    # without view points (``view_m`` no larger than the approach), no goal at all
    assert all(f.goal_xy is None for f in frontier_clusters(reach, view_m=0.0))


def test_a_long_frontier_gets_a_goal_from_its_end_when_its_middle_is_out_of_reach():
    cells, frame = room_with_opening(0.0)
    c = cells.shape[0] // 2
    cells[c - 40 : c + 40, c + 40] = W  # the whole east wall open: a 4 m frontier
    cells[c - 40 : c + 15, c + 10 : c + 40] = B  # furniture fills the east part but the north
    reach, found = clusters(cells, frame)
    (long,) = [f for f in found if f.size_m > 0.7]
    assert long.goal_xy is not None and reach.is_target(*long.goal_xy)
    assert long.goal_xy[1] > 0.75  # north of the furniture, by the open end


def test_the_env_and_the_frontier_agent_agree_on_what_is_left():
    for opening_m, expect in ((1.2, True), (0.3, False)):
        cells, frame = room_with_opening(opening_m)
        reach, _ = clusters(cells, frame)
        agent = NearestFrontierAgent()
        agent.predict({"map": cells[None], "pose": np.zeros(3, np.float32)})
        stays = agent.last_explanations[0]["how"] == "no reachable frontier: stay"
        assert reachable_frontier_exists(reach) is expect and stays is (not expect)


def test_a_frontier_whose_goal_the_robot_scanned_from_does_not_count():
    cells, frame = room_with_opening(1.2)
    reach, (c,) = clusters(cells, frame)
    assert reachable_frontier_exists(reach)
    near = (c.goal_xy[0] + 0.3, c.goal_xy[1])
    assert not reachable_frontier_exists(reach, visited_xy=[near], visited_radius_m=0.5)
    assert reachable_frontier_exists(reach, visited_xy=[near], visited_radius_m=0.2)


def test_a_goal_never_lies_on_the_far_side_of_a_wall():
    # the robot's corridor (2 m wide) and, beyond a one-cell wall, a passage 0.4 m wide it
    # cannot enter, whose east side is unexplored: the nearest cell the robot can reach is
    # 0.9 m from that frontier, but behind the wall; looking from there shows nothing of it
    # (before: that cell was the cluster's goal, the robot went there, and the frontier
    # stayed unseen in the buildings suite)
    n, c = 140, 70
    cells = np.full((n, n), G, np.uint8)
    cells[c - 41 : c + 42, c - 41 : c + 10] = B
    cells[c - 40 : c + 41, c - 40 : c] = W  # the corridor, cols c-40 .. c-1
    cells[c - 40 : c + 41, c + 1 : c + 9] = W  # the passage, cols c+1 .. c+8
    cells[c - 40 : c + 41, c + 9] = G  # its east side: unexplored
    frame = GridFrame.centred(n, n, RES)
    reach, found = clusters(cells, frame, robot_xy=frame.centre_of(c, c - 20))
    (side,) = [f for f in found if f.frontier_xy[0] > frame.centre_of(0, c)[0]]
    assert reach.nearest_target(*side.frontier_xy, 1.0) is not None  # the cell behind the wall
    assert side.goal_xy is None
    assert not reachable_frontier_exists(reach)


def room_with_passage(length_m: float) -> tuple[np.ndarray, GridFrame]:
    """A known free 4 x 4 m room around the map origin, walled, with a 0.8 m door in its
    east wall, and beyond it a known free passage as wide, ``length_m`` long, walled along
    its sides, unexplored at its far end."""
    n = 240
    cells = np.full((n, n), G, np.uint8)
    c, k = n // 2, 40
    cells[c - k - 1 : c + k + 1, c - k - 1 : c + k + 1] = B
    cells[c - k : c + k, c - k : c + k] = W
    end = c + k + 1 + int(round(length_m / RES))
    cells[c - 9 : c + 9, c + k : end] = B
    cells[c - 8 : c + 8, c + k : end] = W
    return cells, GridFrame.centred(n, n, RES)


def test_a_frontier_seen_down_a_passage_gets_a_goal_the_robot_drives_into_and_backs_out_of():
    # the passage's far end is 1.9 m from the nearest place to turn: no goal within the
    # approach, and (with view points of at most 1.5 m) none in view; the robot can still
    # drive straight into the passage from the room, look and back out
    cells, frame = room_with_passage(1.4)
    reach = Reachability(cells, frame, (0.0, 0.0), RobotParameters(), fill_specks=True)
    (end,) = frontier_clusters(reach, view_m=1.5, drive_in_m=0.0)
    assert end.goal_xy is None
    (end,) = frontier_clusters(reach, view_m=1.5)
    assert end.goal_xy is not None
    gx, gy = end.goal_xy
    assert 2.0 < gx < end.frontier_xy[0] - 0.3 and abs(gy) < 0.15  # in the passage, ahead
    assert not reach.is_target(gx, gy)  # no room to turn there: drive in, back out
    ly, lx = reach.to_local(gx, gy)
    assert reach.connected[ly, lx]
    turn_here = reach.nearest_target(gx, gy, 1.0)
    assert turn_here is not None and math.dist(turn_here, end.goal_xy) <= 1.0
    drive = DriveCheck.from_reachability(reach, SpaceNeeds.of(RobotParameters()), 0.0)
    assert drive(end.goal_xy)
    # with view points of 4 m (the default) a place to turn in the room that sees the far
    # end comes first
    (end,) = frontier_clusters(reach)
    assert end.goal_xy is not None and reach.is_target(*end.goal_xy)
    # a passage too long to back out of: more than 1 m past the last place to turn
    cells, frame = room_with_passage(2.6)
    reach = Reachability(cells, frame, (0.0, 0.0), RobotParameters(), fill_specks=True)
    (end,) = frontier_clusters(reach, view_m=1.5)
    assert end.goal_xy is None


def test_drive_in_goals_are_offered_where_the_robot_cannot_turn():
    # the robot stands by the room's west wall, where it has no room to turn (it drove
    # there, or into a doorway): the passage's far end keeps its drive-in goal, the same as
    # from the middle of the room (it was None there, and the env ended the episode with
    # "nothing reachable left" whenever the robot stopped in such a place)
    cells, frame = room_with_passage(1.4)
    params = RobotParameters()
    middle = Reachability(cells, frame, (0.0, 0.0), params, fill_specks=True)
    (from_middle,) = frontier_clusters(middle, view_m=1.5)
    by_wall = Reachability(cells, frame, (-1.68, 0.0), params, fill_specks=True)
    ry, rx = by_wall.robot_cell
    assert by_wall.connected[ry, rx] and not by_wall.turnable[ry, rx]
    (end,) = frontier_clusters(by_wall, view_m=1.5)
    assert end.goal_xy is not None and end.goal_xy == from_middle.goal_xy
    # and the robot system can get there from by the wall (out along it, turn, drive in)
    drive = DriveCheck.from_reachability(by_wall, SpaceNeeds.of(params), math.pi / 2)
    assert drive(end.goal_xy)


def test_open_cluster_exists_asks_about_the_nearest_goals_first_with_the_same_answer():
    def cluster(goal):
        return FrontierCluster(
            1.0, goal or (0.0, 0.0), goal or (0.0, 0.0), goal, 1.0, np.zeros((0, 2))
        )

    clusters = [cluster((9.0, 0.0)), cluster(None), cluster((1.0, 1.0)), cluster((-3.0, 0.0))]
    for reachable in ({(9.0, 0.0)}, {(1.0, 1.0)}, set()):
        asked: list[tuple[float, float]] = []

        def drivable(xy, reachable=reachable, asked=asked):
            asked.append(xy)
            return xy in reachable

        plain = open_cluster_exists(clusters, drivable=lambda xy, r=reachable: xy in r)
        near = open_cluster_exists(clusters, drivable=drivable, nearest_first_to=(0.0, 0.0))
        assert near == plain == bool(reachable)
        # nearest first, each goal at most once, stopping at the first drivable one
        order = [(1.0, 1.0), (-3.0, 0.0), (9.0, 0.0)]
        assert asked == order[: order.index(next(iter(reachable))) + 1] if reachable else order


def test_cluster_statistics_match_opencv():
    # the one-pass statistics frontier_clusters uses are cv2's, cell for cell and bit for bit
    import cv2

    from reflex_gym.mapping.frontiers import _cluster_members

    rng = np.random.default_rng(3)
    for _ in range(20):
        mask = (rng.random((37, 53)) < 0.3).astype(np.uint8)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        members, first, boxes, cents = _cluster_members(labels, n)
        for k in range(1, n):
            cells = members[first[k] : first[k + 1]]
            expected = np.flatnonzero(labels.ravel() == k)  # row-major
            assert np.array_equal(cells, expected)
            assert len(cells) == stats[k, cv2.CC_STAT_AREA]
            y0, y1, x0, x1 = boxes[k]
            assert (x0, y0) == (stats[k, cv2.CC_STAT_LEFT], stats[k, cv2.CC_STAT_TOP])
            assert (x1 - x0, y1 - y0) == (stats[k, cv2.CC_STAT_WIDTH], stats[k, cv2.CC_STAT_HEIGHT])
            assert tuple(cents[k]) == tuple(centroids[k])


def test_obstacle_against_the_array_edge():
    # an unknown region reaching the array's edge leads outside and is kept; the same box
    # closed on that side too is an obstacle's inside
    cells = np.full((20, 20), 255, np.uint8)
    cells[0:6, 5:15] = 0
    cells[0:5, 6:14] = 128  # its inside reaches row 0: leads outside, kept
    kept = without_obstacle_interiors(cells == 128, cells == 0)
    assert kept[0:5, 6:14].all()
    cells[0, 5:15] = 0  # closed at the top too: an interior now
    kept = without_obstacle_interiors(cells == 128, cells == 0)
    assert not kept.any()


def _interiors_by_dilation(unknown, occupied, min_open_cells=10):
    """without_obstacle_interiors written out with numpy and cv2 alone: each known cell with
    an unknown 8-neighbour is border of the region of the largest label round it (a 3 x 3
    dilation of the labels)."""
    import cv2

    n, labels = cv2.connectedComponents(unknown.astype(np.uint8), connectivity=8)
    if n <= 1:
        return unknown
    near_black = cv2.dilate(occupied.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    largest = cv2.dilate(labels.astype(np.float32), np.ones((3, 3), np.uint8)).astype(int)
    border = (largest > 0) & (labels == 0)
    total = np.bincount(largest[border], minlength=n)
    black = np.bincount(largest[border & occupied], minlength=n)
    n_open = np.bincount(largest[border & ~near_black], minlength=n)
    interior = (total > 0) & (black >= 0.5 * total) & (n_open < min_open_cells)
    edge = np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]])
    interior[edge] = False
    interior[0] = False
    return (labels != 0) & ~interior[labels]


@pytest.mark.parametrize("seed", range(6))
def test_obstacle_interiors_match_the_definition_on_random_maps(seed):
    rng = np.random.default_rng(seed)
    h, w = int(rng.integers(20, 70)), int(rng.integers(20, 70))
    cells = np.full((h, w), 255, np.uint8)
    for _ in range(int(rng.integers(3, 12))):  # boxes with unseen insides, some holed
        y, x = int(rng.integers(0, h - 4)), int(rng.integers(0, w - 4))
        bh, bw = int(rng.integers(4, 14)), int(rng.integers(4, 14))
        cells[y : y + bh, x : x + bw] = 0
        cells[y + 1 : y + bh - 1, x + 1 : x + bw - 1] = 128
        if rng.random() < 0.5:
            cells[y, x + int(rng.integers(1, max(bw - 1, 2)))] = 255
    cells[rng.random((h, w)) < 0.03] = 128  # specks and unseen bits
    unknown, occupied = cells == 128, cells == 0
    np.testing.assert_array_equal(
        without_obstacle_interiors(unknown, occupied), _interiors_by_dilation(unknown, occupied)
    )


@pytest.fixture(scope="module")
def explored_building():
    """The reachability of what a frontier agent has mapped of a generated building after 4
    steps (many clusters, some far away and behind doors)."""
    from reflex_gym.envs.explore import ExploreEnv
    from reflex_gym.world.building import building_raster
    from reflex_gym.world.rosmap import world_from_solid

    b = building_raster(4, width_m=24.0, height_m=18.0)
    env = ExploreEnv(world_from_solid(b.cells != 0, b.frame, b.start, "b4", b.description))
    obs, _ = env.reset(seed=0)
    agent = NearestFrontierAgent()
    for k in range(4):
        obs, *_ = env.step(agent.predict(obs, None, np.array([k == 0]), True)[0])
    h, w = obs["map"].shape[1:]
    x, y = (float(v) for v in obs["pose"][:2])
    frame = GridFrame.centred(h, w, 0.05)
    return Reachability(obs["map"][0], frame, (x, y), RobotParameters(), fill_specks=True)


def test_lazy_clusters_are_the_clusters_whatever_is_asked_first(explored_building):
    reach = explored_building
    every = frontier_clusters(reach, ground_distance=False)
    assert len(every) >= 8
    found = LazyFrontierClusters(reach)
    assert len(found) == len(every)
    order = np.random.default_rng(1).permutation(len(every))
    for i in order:  # asked in any order: the same cluster, goal and cells
        got, want = found[int(i)], every[int(i)]
        assert (got.size_m, got.centroid_xy, got.frontier_xy, got.goal_xy) == (
            want.size_m, want.centroid_xy, want.frontier_xy, want.goal_xy,
        )  # fmt: skip
        np.testing.assert_array_equal(found.cells(int(i)), want.cells)
    np.testing.assert_allclose(found.sizes_m(), [c.size_m for c in every])
    with pytest.raises(IndexError):
        found[len(every)]


def test_goals_nearest_finds_few_goals_for_the_nearest_and_ranks_as_a_sort(explored_building):
    reach = explored_building
    every = frontier_clusters(reach, ground_distance=False)
    for xy in [reach.robot_xy, (reach.robot_xy[0] + 6.0, reach.robot_xy[1] - 3.0)]:
        ranked = sorted(
            (math.hypot(c.goal_xy[0] - xy[0], c.goal_xy[1] - xy[1]), i)
            for i, c in enumerate(every)
            if c.goal_xy is not None
        )
        found = LazyFrontierClusters(reach)
        # a bound is at most the straight distance to the goal
        bounds = found.distance_bounds_m(*xy)
        for d, i in ranked:
            assert bounds[i] <= d
        got = list(goals_nearest(found, xy, lambda c: True))
        assert [c.goal_xy for c in got] == [every[i].goal_xy for _, i in ranked]
        # only the nearest: fewer goals looked for
        fresh = LazyFrontierClusters(reach)
        first = next(goals_nearest(fresh, xy, lambda c: True))
        assert first.goal_xy == every[ranked[0][1]].goal_xy
        assert len(fresh._done) < len(every)
        # a list gives the same order; kept clusters only
        keep = {every[i].goal_xy for _, i in ranked[::2]}
        assert [
            c.goal_xy for c in goals_nearest(every, xy, lambda c, keep=keep: c.goal_xy in keep)
        ] == [every[i].goal_xy for _, i in ranked[::2]]


@pytest.mark.parametrize("seed", range(3))
def test_frontier_cells_are_free_off_the_wall_band_with_an_unknown_4_neighbour(seed):
    from reflex_gym.mapping.frontiers import _frontier_parts

    rng = np.random.default_rng(seed)
    cells = rng.choice(np.array([0, 128, 255], np.uint8), size=(57, 83), p=[0.1, 0.3, 0.6])
    frontier, unknown = _frontier_parts(cells, specks_filled=True)
    free = cells == 255
    occupied = cells == 0
    near_black = occupied.copy()  # the occupied cells and their 8-neighbours
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            shifted = np.zeros_like(occupied)
            shifted[
                max(dy, 0) : occupied.shape[0] + min(dy, 0),
                max(dx, 0) : occupied.shape[1] + min(dx, 0),
            ] = occupied[
                max(-dy, 0) : occupied.shape[0] + min(-dy, 0),
                max(-dx, 0) : occupied.shape[1] + min(-dx, 0),
            ]
            near_black |= shifted
    beside = np.zeros_like(unknown)
    beside[1:] |= unknown[:-1]
    beside[:-1] |= unknown[1:]
    beside[:, 1:] |= unknown[:, :-1]
    beside[:, :-1] |= unknown[:, 1:]
    np.testing.assert_array_equal(frontier, free & ~near_black & beside)
