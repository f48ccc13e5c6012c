import math

import numpy as np
import pytest

from reflex_gym.agents import (
    ColourSequenceAgent,
    MapView,
    NearestFrontierAgent,
    RandomAgent,
    make_agent,
)
from reflex_gym.agents.colour_sequence import seal_walls, unsearched_points
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.mapping.clearance import fill_specks
from reflex_gym.mapping.frontiers import frontier_mask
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
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params.radius_m)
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
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params.radius_m)
    b = (0.0, 0.5)  # straight ahead of the robot: candidates at x = -0.5 and x = +0.5
    point, how = agent.observation_point(reach, b)
    assert how == "fewer white" and point[0] < 0

    # a wall between the robot and that candidate: R_out = d1 (nearer b) is tried next
    cells2 = view.cells.copy()
    iy, ix = view.cell_of(-0.35, 0.4)
    cells2[iy - 2 : iy + 3, ix - 4 : ix + 1] = B  # blocks the line to (-0.5, 0.5) only
    view2 = MapView(cells2, 0.0, -1.0, 0.0, RES)
    reach2 = Reachability(view2.cells, view2.frame, view2.robot_xy, agent.params.radius_m)
    assert reach2.occupied_between((0.0, -1.0), (-0.5, 0.5))
    point2, how2 = agent.observation_point(reach2, b)
    assert how2 == "R_out = d1" and point2 == pytest.approx((-0.30, 0.5))

    # a longer wall blocking both: the other candidate
    cells3 = view.cells.copy()
    iy, ix = view.cell_of(-0.25, 0.3)
    cells3[iy - 2 : iy + 3, ix - 8 : ix + 1] = B
    view3 = MapView(cells3, 0.0, -1.0, 0.0, RES)
    point3, how3 = agent.observation_point(
        Reachability(view3.cells, view3.frame, view3.robot_xy, agent.params.radius_m), b
    )
    assert how3 == "other candidate" and point3[0] > 0


def test_reachability_targets_and_nearest_target():
    view = open_room_view(known_half_m=2.0)
    reach = Reachability(view.cells, view.frame, view.robot_xy, 0.32)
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


def room_with_gap_view() -> MapView:
    view = open_room_view(known_half_m=2.0)
    cells = view.cells.copy()
    c = cells.shape[0] // 2
    cells[c - 10 : c + 10, c + 40] = G  # a 1 m gap in the east wall
    return MapView(cells, 0.0, 0.0, 0.0, RES)


def test_predict_signature_batches_and_episode_memory():
    agent = ColourSequenceAgent()
    view = room_with_gap_view()
    obs = {"map": view.cells[None], "pose": np.array([0.0, 0.0, 0.0], np.float32)}
    a, state = agent.predict(obs, None, np.array([True]), True)
    assert state is None and a.shape == (2,) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1)
    batch = {"map": np.stack([obs["map"]] * 3), "pose": np.stack([obs["pose"]] * 3)}
    actions, _ = agent.predict(batch, episode_start=np.array([True, True, True]))
    assert actions.shape == (3, 2) and a[0] > 0.05  # towards the east gap
    assert np.allclose(actions[0], a) and np.allclose(actions[1], a)
    # the robot did not move: the point is blacklisted and another one chosen
    again, _ = agent.predict(batch, episode_start=np.array([False, False, False]))
    assert not np.allclose(again[0], a)
    # an episode start forgets the blacklist
    fresh, _ = agent.predict(batch, episode_start=np.array([True, True, True]))
    assert np.allclose(fresh[0], a)
    with pytest.raises(ValueError, match="finite"):
        agent.predict({"map": obs["map"], "pose": np.array([np.nan, 0, 0], np.float32)})
    with pytest.raises(ValueError, match="map"):
        agent.predict({"map": view.cells, "pose": obs["pose"]})


def test_frontier_agent_goals_are_reachable_and_small_frontiers_ignored():
    cells = room_with_gap_view().cells.copy()  # the gap is a frontier
    c = cells.shape[0] // 2
    cells[c + 40, c - 2 : c + 3] = G  # a 5-pixel hole in the north wall: too small
    view = MapView(cells, 0.0, 0.0, 0.0, RES)
    agent = NearestFrontierAgent()
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params.radius_m)
    clusters = agent.frontiers(reach)
    assert len(clusters) == 1 and clusters[0]["size_m"] >= 0.5
    a, _ = agent.predict(
        {"map": cells[None], "pose": np.zeros(3, np.float32)}, episode_start=[True]
    )
    target = a * view.half_extent_m
    assert reach.is_target(*target) and target[0] > 1.0  # towards the east gap
    with pytest.raises(ValueError, match="min_frontier_size_m"):
        NearestFrontierAgent(min_frontier_size_m=-1)


def test_random_agent_targets():
    view = open_room_view(known_half_m=2.0)
    obs = {"map": view.cells[None], "pose": np.zeros(3, np.float32)}
    reach = Reachability(view.cells, view.frame, view.robot_xy, 0.32)
    agent = RandomAgent(seed=0)
    for _ in range(20):
        a, _ = agent.predict(obs)
        assert reach.is_target(*(a * view.half_extent_m))
    uni = RandomAgent(mode="uniform", seed=0)
    acts = np.array([uni.predict(obs)[0] for _ in range(200)])
    assert acts.min() < -0.8 and acts.max() > 0.8
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("genius")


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


def test_sb3_evaluate_policy_runs_a_scripted_agent():
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    import gymnasium as gym

    import reflex_gym  # noqa: F401

    env = gym.make("reflex_gym/ExploreFast-v0", world="thesis-room", max_episode_steps=3)
    mean, _ = evaluation.evaluate_policy(ColourSequenceAgent(), env, n_eval_episodes=1, warn=False)
    assert mean > 5.0  # square metres searched, minus the path cost
