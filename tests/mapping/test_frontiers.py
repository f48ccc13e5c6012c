import numpy as np
import pytest

from reflex_gym.agents import NearestFrontierAgent
from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.frontiers import (
    frontier_clusters,
    reachable_frontier_exists,
    without_obstacle_interiors,
)
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.robot import RobotParameters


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
