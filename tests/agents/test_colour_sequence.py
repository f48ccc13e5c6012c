import math

import cv2
import numpy as np
import pytest

from reflex_gym.agents import (
    ColourSequenceAgent,
    MapView,
)
from reflex_gym.agents.colour_sequence import unsearched_points
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.mapping.frontiers import seal_walls
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.mapping.reachability import Reachability

W, G, B = FREE, UNKNOWN, OCCUPIED


RES = 0.05


def row_map(pattern: list[tuple[int, int]], height: int = 5) -> np.ndarray:
    """A (height, N) map whose middle row (observation row ``height // 2``) holds runs
    ``[(value, length), ...]``; the other rows are black (they match no sequence)."""
    line = np.concatenate([np.full(n, v, np.uint8) for v, n in pattern])
    cells = np.full((height, len(line)), B, np.uint8)
    cells[height // 2] = line
    return cells


@pytest.mark.parametrize(
    ("pattern", "expected_col"),
    [
        ([(W, 4), (G, 3), (W, 4)], 6),  # White-Gray-White: the last gray pixel
        ([(W, 4), (G, 3), (B, 4)], 4),  # White-Gray-Black: the first gray pixel
        ([(B, 4), (G, 3), (W, 4)], 6),  # Black-Gray-White: the last gray pixel
        ([(B, 4), (W, 4), (G, 3)], 8),  # Black-White-Gray: the first gray pixel
    ],
)
def test_each_thesis_sequence_marks_the_gray_pixel_touching_the_white(pattern, expected_col):
    cells = row_map(pattern)
    pts = unsearched_points(cells)
    assert [tuple(p) for p in pts] == [(2, expected_col)]


@pytest.mark.parametrize(
    "pattern",
    [
        [(W, 4), (B, 3), (G, 4)],  # behind a wall
        [(G, 4), (W, 3), (B, 4)],  # the mirror of Black-White-Gray is not a thesis sequence
        [(W, 6), (B, 6)],
    ],
)
def test_other_sequences_mark_nothing(pattern):
    assert len(unsearched_points(row_map(pattern))) == 0


def test_vertical_scan_reads_columns_top_down_in_the_north_up_bitmap():
    # column 2, read north to south (observation rows high to low): Black, White, Gray
    cells = np.full((11, 5), B, np.uint8)
    col = [G] * 3 + [W] * 4 + [B] * 4  # observation rows 0..10 (south to north)
    cells[:, 2] = col
    pts = {tuple(p) for p in unsearched_points(cells)}
    # north to south: B (rows 10..7), W (6..3), G (2..0): the first gray going south is row 2
    assert pts == {(2, 2)}


def test_short_white_runs_do_not_count_as_searched():
    cells = row_map([(B, 4), (W, 1), (G, 3)])
    assert len(unsearched_points(cells, min_white_run_px=3)) == 0
    assert len(unsearched_points(cells, min_white_run_px=1)) == 1


def test_seal_walls_closes_a_wall_band_with_holes():
    # a wall band two pixels thick with holes, free space above, unknown below
    cells = np.full((12, 12), W, np.uint8)
    cells[:4] = G
    cells[4] = [B, W, B, B, W, B, W, B, B, W, B, B]
    cells[5] = [W, B, W, B, B, W, B, W, B, B, W, B]
    # without sealing, columns through both holes read White-Gray-...: points behind the wall
    sealed = seal_walls(cells)
    assert (sealed[4:6] == B).all()
    assert len(unsearched_points(sealed)) == 0


def open_room_view(robot_xy=(0.0, 0.0), size=120, known_half_m=2.0) -> MapView:
    """A map with a known free square of +-known_half_m around the map origin, walls
    around it, unknown outside."""
    cells = np.full((size, size), G, np.uint8)
    c = size // 2
    k = int(known_half_m / RES)
    cells[c - k - 1 : c + k + 1, c - k - 1 : c + k + 1] = B
    cells[c - k : c + k, c - k : c + k] = W
    return MapView(cells, robot_xy[0], robot_xy[1], 0.0, RES)


def test_perpendicular_points_and_r_in():
    robot, b = (0.0, 0.0), (0.0, 2.0)  # b straight ahead along y: the slope is infinite
    p1, p2 = ColourSequenceAgent.perpendicular_points(robot, b, 0.5)
    for p in (p1, p2):
        assert math.hypot(p[0] - b[0], p[1] - b[1]) == pytest.approx(0.5)
        # perpendicular: (p - b) . (b - robot) == 0
        assert (p[0] - b[0]) * (b[0] - robot[0]) + (p[1] - b[1]) * (
            b[1] - robot[1]
        ) == pytest.approx(0.0)
    assert p1[0] == pytest.approx(-0.5) and p2[0] == pytest.approx(0.5)

    agent = ColourSequenceAgent()
    view = open_room_view(known_half_m=2.0)
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params)
    assert agent.r_in(reach, (0.0, 0.0)) == pytest.approx(0.20)  # nothing within 20 cm
    # the wall ring is at +-2.0..2.05 m: a point 10-15 cm from it gets a smaller r_in
    r = agent.r_in(reach, (1.875, 0.0))
    assert 0.10 <= r <= 0.151


def test_fewer_white_candidate_and_the_behind_an_obstacle_fallbacks():
    agent = ColourSequenceAgent()
    view = open_room_view(known_half_m=2.0)
    cells = view.cells.copy()
    c = cells.shape[0] // 2
    # the left half of the known square (x < 0) unknown: the candidate there has fewer white
    cells[c - 40 : c + 40, c - 40 : c - 2] = G
    view = MapView(cells, 0.0, -1.0, 0.0, RES)
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params)
    b = (0.0, 0.5)  # straight ahead of the robot: candidates at x = -0.5 and x = +0.5
    point, how = agent.observation_point(reach, b)
    assert how == "fewer white" and point[0] < 0

    # a wall between the robot and that candidate: R_out = d1 (nearer b) is tried next
    cells2 = view.cells.copy()
    iy, ix = view.cell_of(-0.35, 0.4)
    cells2[iy - 2 : iy + 3, ix - 4 : ix + 1] = B  # blocks the line to (-0.5, 0.5) only
    view2 = MapView(cells2, 0.0, -1.0, 0.0, RES)
    reach2 = Reachability(view2.cells, view2.frame, view2.robot_xy, agent.params)
    assert reach2.occupied_between((0.0, -1.0), (-0.5, 0.5))
    point2, how2 = agent.observation_point(reach2, b)
    assert how2 == "R_out = d1" and point2 == pytest.approx((-0.30, 0.5))

    # a longer wall blocking both: the other candidate
    cells3 = view.cells.copy()
    iy, ix = view.cell_of(-0.25, 0.3)
    cells3[iy - 2 : iy + 3, ix - 8 : ix + 1] = B
    view3 = MapView(cells3, 0.0, -1.0, 0.0, RES)
    point3, how3 = agent.observation_point(
        Reachability(view3.cells, view3.frame, view3.robot_xy, agent.params), b
    )
    assert how3 == "other candidate" and point3[0] > 0


@pytest.mark.parametrize("world", ["thesis-room", "thesis-obstacles"])
def test_reference_agent_explores_a_thesis_world_to_a_closed_map(world):
    env = ExploreEnv(world, fidelity="fast")
    agent = ColourSequenceAgent()
    obs, _ = env.reset(seed=0)
    for step in range(15):
        a, _ = agent.predict(obs, episode_start=np.array([step == 0]))
        obs, _, terminated, _, info = env.step(a)
        assert info["collisions"] == 0
        if terminated:
            break
    assert terminated and info["termination"].startswith("occupied map check")
    assert info["coverage"] >= 0.95
    assert step + 1 <= 6


def _explored_by_the_frontier_agent(world: str, seed: int, steps: int):
    """``(env, observation)`` after the frontier agent's first ``steps`` moves (fast
    fidelity): a map partly explored, for the reference agent to decide on."""
    from reflex_gym.agents import NearestFrontierAgent

    env = ExploreEnv(world, fidelity="fast")
    obs, _ = env.reset(seed=seed)
    driver = NearestFrontierAgent()
    for k in range(steps):
        action, _ = driver.predict(obs, None, np.array([k == 0]), True)
        obs, *_ = env.step(action)
    return env, obs


def test_a_target_that_showed_nothing_new_is_not_taken_again():
    # going to a target and seeing nothing new there (fewer than MIN_NEW_CELLS cells) rules
    # that place out for every unsearched point, not only the one it was chosen for: on a
    # 40 m floor the points along an unseen aisle, each nudged to the same reachable cell,
    # sent the robot back across the floor to look from there again and again (here the
    # next point was nudged to the same cell as the first)
    _env, obs = _explored_by_the_frontier_agent("generate:obstacles", seed=9, steps=3)
    agent = ColourSequenceAgent()
    agent.predict(obs, None, np.array([True]), True)
    first = agent.last_explanations[0]["target_xy"]
    # the robot stands at that target and the map is as it was: nothing new seen there
    there = {"map": obs["map"], "pose": np.array([*first, obs["pose"][2]], np.float32)}
    agent.predict(there, None, np.array([False]), True)
    again = agent.last_explanations[0]
    assert "stay" not in again["how"]
    assert math.dist(again["target_xy"], first) > agent.blacklist_radius_m, again


def test_a_target_after_which_only_black_cells_appeared_showed_nothing_new():
    # with the thesis's rule a scan taken again thickens the walls it sees (unknown cells
    # behind a face, free cells in front of it turn black): more cells known, no space
    # searched. That is nothing new: counting known cells, the agent went back to such
    # places, 8 moves without a searched cell until the env's stall rule ended the episode
    # (gen-building-910012, 95.9 %)
    _env, obs = _explored_by_the_frontier_agent("generate:obstacles", seed=9, steps=3)
    agent = ColourSequenceAgent()
    agent.predict(obs, None, np.array([True]), True)
    first = agent.last_explanations[0]["target_xy"]
    cells = obs["map"][0].copy()
    # 100 unknown cells behind the walls' faces turn black (each beside a black cell, away
    # from free space)
    black = cells == 0
    beside = np.zeros_like(black)
    beside[1:-1, 1:-1] = black[:-2, 1:-1] | black[2:, 1:-1] | black[1:-1, :-2] | black[1:-1, 2:]
    free_near = cv2.dilate((cells == 255).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    behind = np.argwhere(beside & (cells == 128) & ~free_near)
    assert len(behind) >= 100
    cells[tuple(behind[:100].T)] = 0
    there = {"map": cells[None], "pose": np.array([*first, obs["pose"][2]], np.float32)}
    agent.predict(there, None, np.array([False]), True)
    again = agent.last_explanations[0]
    assert "stay" not in again["how"]
    assert math.dist(again["target_xy"], first) > agent.blacklist_radius_m, again


def test_with_every_point_skipped_the_agent_looks_from_a_frontier_goal_it_has_not_stood_at():
    # the env counts a frontier cluster as unsearched until the robot has stood at its goal;
    # an agent that has skipped every point (and every goal) would stay until the stall rule
    # ends the episode, so it goes to the nearest such goal instead, once
    from reflex_gym.envs.explore import VISITED_RADIUS_M

    env, obs = _explored_by_the_frontier_agent("generate:building", seed=2, steps=3)
    agent = ColourSequenceAgent()
    agent.predict(obs, None, np.array([True]), True)
    memory = agent._memories[0]
    # everything skipped: a blacklist point every 0.2 m over the map
    half = obs["map"].shape[2] * 0.05 / 2
    grid = np.arange(-half, half, 0.2)
    memory["blacklist"] = [(float(x), float(y)) for x in grid for y in grid]
    agent.predict(obs, None, np.array([False]), True)
    went = agent.last_explanations[0]
    assert went["how"] == "no usable unsearched point: a frontier not looked from"
    goals = [c.goal_xy for c in env.frontier_analysis().clusters if c.goal_xy is not None]
    assert min(math.dist(went["target_xy"], g) for g in goals) < 1e-9
    # a goal by a target that showed nothing new, where the robot never stood (its move
    # there ended short), is still taken: the env counts that cluster open until the robot
    # has stood at its goal (before: the agent stayed until the stall rule ended the
    # episode, gen-building-900000 at 96.2 %)
    memory["fruitless"] = [went["target_xy"]]
    memory["last_point"] = None  # (not "the target did not move the robot": not a failure)
    agent.predict(obs, None, np.array([False]), True)
    assert agent.last_explanations[0]["target_xy"] == went["target_xy"]
    memory["fruitless"] = []
    # once it has stood there, that goal is not taken again
    memory["stood"].append(went["target_xy"])
    agent.predict(obs, None, np.array([False]), True)
    again = agent.last_explanations[0]
    assert (
        math.dist(again["target_xy"], went["target_xy"]) > VISITED_RADIUS_M
        or "stay" in again["how"]
    )


@pytest.mark.parametrize("min_frontier_m, looks", [(0.35, True), (None, False)])
def test_the_reference_agent_looks_through_a_gap_narrower_than_the_envs_frontier(
    min_frontier_m, looks
):
    # a walled 6 m x 6 m room, all seen, with one 0.5 m gap (10 cells) in its east wall to
    # unseen space: its frontier is 0.4 m once the cells touching the jambs count as the
    # wall's band (a gap behind furniture, between shelves). With a 0.35 m minimum frontier
    # the reference agent looks at it; with the env's 0.5 m (its default) it has nothing left
    # and stays
    n, c = 300, 150
    cells = np.full((n, n), UNKNOWN, np.uint8)
    cells[c - 60 : c + 60, c - 60 : c + 60] = FREE
    cells[c - 61, c - 61 : c + 61] = cells[c + 60, c - 61 : c + 61] = OCCUPIED
    cells[c - 61 : c + 61, c - 61] = cells[c - 61 : c + 61, c + 60] = OCCUPIED
    cells[c - 5 : c + 5, c + 60] = FREE  # the gap
    kwargs = {} if min_frontier_m is None else {"min_frontier_m": min_frontier_m}
    agent = ColourSequenceAgent(**kwargs)
    obs = {"map": cells[None], "pose": np.array([-1.0, 0.0, 0.0], np.float32)}
    a, _ = agent.predict(obs, None, np.array([True]), True)
    target = np.asarray(a, float) * n * 0.05 / 2
    how = agent.last_explanations[0]["how"]
    if looks:
        # towards the gap at x = 3 m, y = 0: within a metre of it
        assert math.hypot(target[0] - 3.0, target[1]) < 1.0, (target, how)
    else:
        assert "stay" in how and math.hypot(target[0] + 1.0, target[1]) < 0.05
