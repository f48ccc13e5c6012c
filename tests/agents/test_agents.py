import numpy as np
import pytest

from reflex_gym.agents import (
    ColourSequenceAgent,
    MapView,
    NearestFrontierAgent,
    RandomAgent,
    make_agent,
)
from reflex_gym.mapping.frontiers import LazyFrontierClusters
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.robot import RobotParameters

W, G, B = FREE, UNKNOWN, OCCUPIED


RES = 0.05


def open_room_view(robot_xy=(0.0, 0.0), size=120, known_half_m=2.0) -> MapView:
    """A map with a known free square of +-known_half_m around the map origin, walls
    around it, unknown outside."""
    cells = np.full((size, size), G, np.uint8)
    c = size // 2
    k = int(known_half_m / RES)
    cells[c - k - 1 : c + k + 1, c - k - 1 : c + k + 1] = B
    cells[c - k : c + k, c - k : c + k] = W
    return MapView(cells, robot_xy[0], robot_xy[1], 0.0, RES)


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
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params)
    clusters = agent.frontiers(reach)
    assert len(clusters) == 1 and clusters[0].size_m >= 0.5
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
    reach = Reachability(view.cells, view.frame, view.robot_xy, RobotParameters())
    agent = RandomAgent(seed=0)
    for _ in range(20):
        a, _ = agent.predict(obs)
        assert reach.is_target(*(a * view.half_extent_m))
    uni = RandomAgent(mode="uniform", seed=0)
    acts = np.array([uni.predict(obs)[0] for _ in range(200)])
    assert acts.min() < -0.8 and acts.max() > 0.8
    with pytest.raises(ValueError, match="unknown agent"):
        make_agent("genius")


def test_sb3_evaluate_policy_runs_a_scripted_agent():
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    import gymnasium as gym

    import reflex_gym  # noqa: F401

    env = gym.make("reflex_gym/ExploreFast-v0", world="thesis-room", max_episode_steps=3)
    mean, _ = evaluation.evaluate_policy(ColourSequenceAgent(), env, n_eval_episodes=1, warn=False)
    assert mean > 5.0  # square metres searched, minus the path cost


@pytest.fixture(scope="module")
def building_maps():
    """What a frontier agent has seen after 1, 3 and 6 steps in a generated building."""
    from reflex_gym.envs.explore import ExploreEnv
    from reflex_gym.world.building import building_raster
    from reflex_gym.world.rosmap import world_from_solid

    b = building_raster(4, width_m=24.0, height_m=18.0)
    world = world_from_solid(b.cells != 0, b.frame, b.start, "b4", b.description)
    env = ExploreEnv(world, fidelity="fast", stop_on=("no_frontier", "stall"))
    obs, _ = env.reset(seed=0)
    agent = NearestFrontierAgent()
    out = []
    for k in range(6):
        a, _ = agent.predict(obs, None, np.array([k == 0]), True)
        obs, _, term, trunc, _ = env.step(a)
        if k in (0, 2, 5):
            out.append(obs)
        if term or trunc:
            break
    return out


def test_frontier_agent_ranks_goals_as_the_full_ground_distance_search_does(building_maps):
    agent = NearestFrontierAgent()
    for obs in building_maps:
        pose = obs["pose"].astype(float)
        view = MapView(obs["map"][0], *pose, RES)
        reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params, fill_specks=True)
        clusters = [c for c in agent.frontiers(reach) if c.goal_xy is not None]
        assert len(clusters) >= 2
        # the full search: every goal's ground distance, then the cost, cheapest first
        geo = Reachability(
            view.cells, view.frame, view.robot_xy, agent.params, fill_specks=True
        ).geodesic_m()
        full = []
        for i, c in enumerate(clusters):
            d = float(geo[reach.to_local(*c.goal_xy)])
            if np.isfinite(d):
                full.append((3.0 * d - 1.0 * c.size_m, i, d))
        full.sort()
        memory = agent.new_memory()
        lazy = list(agent._cheapest(reach, clusters, len(clusters), memory))
        assert [(cost, d) for cost, d, _ in lazy] == [(cost, d) for cost, _, d in full]
        assert [clusters.index(c) for _, _, c in lazy] == [i for _, i, _ in full]
        # asking for the cheapest only searches less of the floor than the full search
        few = Reachability(view.cells, view.frame, view.robot_xy, agent.params, fill_specks=True)
        first = next(agent._cheapest(few, clusters, 1, memory))
        assert first[:2] == lazy[0][:2]
        assert few.ground_search().settled.sum() <= np.isfinite(geo).sum()


def test_frontier_agent_finds_goals_only_for_clusters_that_can_be_cheapest(building_maps):
    # the goals of a LazyFrontierClusters, looked at in the order of their cost bounds: the
    # same ranking as every goal found first, from fewer goals
    agent = NearestFrontierAgent()
    looked_at = total = 0
    for obs in building_maps:
        pose = obs["pose"].astype(float)
        view = MapView(obs["map"][0], *pose, RES)
        reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params, fill_specks=True)
        memory = agent.new_memory()
        every = list(agent._cheapest(reach, agent.frontiers(reach), 3, memory))
        found = LazyFrontierClusters(reach)
        bounds = agent._cost_bounds(reach, found)
        lazy = list(agent._cheapest(reach.at(view.robot_xy), found, 3, memory, bounds))
        assert [(cost, d, c.goal_xy) for cost, d, c in lazy] == [
            (cost, d, c.goal_xy) for cost, d, c in every
        ]
        looked_at += len(found._done)
        total += len(found)
        # every bound is at most what the goal costs
        geo = reach.geodesic_m()
        for i in range(len(found)):
            c = found[i]
            if c.goal_xy is not None and np.isfinite(geo[reach.to_local(*c.goal_xy)]):
                assert bounds[i] <= 3.0 * geo[reach.to_local(*c.goal_xy)] - c.size_m
    assert looked_at < total  # 25 of 33 on these maps


def test_frontier_agent_takes_a_big_frontier_further_away_over_a_small_near_one():
    # a walled room 8 m x 8 m: a 0.7 m opening in the west wall about 3 m from the robot's
    # goal for it, a 6 m opening in the east wall about 4 m; cost 3 x distance - size picks
    # the east one, though the search reaches the west one first
    n = 400
    cells = np.full((n, n), UNKNOWN, np.uint8)
    c = n // 2
    cells[c - 80 : c + 80, c - 80 : c + 80] = FREE
    cells[c - 81, c - 81 : c + 81] = cells[c + 80, c - 81 : c + 81] = OCCUPIED
    cells[c - 81 : c + 81, c - 81] = cells[c - 81 : c + 81, c + 80] = OCCUPIED
    cells[c - 7 : c + 7, c - 81] = FREE  # west: 14 cells
    cells[c - 60 : c + 60, c + 80] = FREE  # east: 120 cells
    view = MapView(cells, -0.6, 0.0, 0.0, RES)
    agent = NearestFrontierAgent()
    reach = Reachability(view.cells, view.frame, view.robot_xy, agent.params, fill_specks=True)
    clusters = [c for c in agent.frontiers(reach) if c.goal_xy is not None]
    assert sorted(round(c.size_m, 1) for c in clusters) == [0.6, 5.9]
    ranked = list(agent._cheapest(reach, clusters, 2, agent.new_memory()))
    assert [round(c.size_m, 1) for _, _, c in ranked] == [5.9, 0.6]
    west_d, east_d = ranked[1][1], ranked[0][1]
    assert west_d < east_d  # the west one is nearer, and it was settled first
    a, _ = agent.predict({"map": cells[None], "pose": np.array([-0.6, 0.0, 0.0])}, None, [True])
    assert a[0] * view.half_extent_m > 0.0  # sent east


@pytest.mark.parametrize("radius_m, far", [(1.0, True), (0.0, False)])
def test_reference_agent_tries_elsewhere_after_a_target_that_did_not_move_the_robot(radius_m, far):
    # a long unseen stretch of the east wall and a gap in the west wall; the first target
    # (east) did not move the robot (no room to turn, say): the next is not another point
    # of the same stretch (before: 0.27 m along it, three times, and the env ended the
    # episode as stalled); radius 0 is the old behaviour
    view = open_room_view(known_half_m=2.0)
    cells = view.cells.copy()
    c = cells.shape[0] // 2
    cells[c - 36 : c + 36, c + 40] = G  # 3.6 m of the east wall not seen yet
    cells[c - 10 : c + 10, c - 41] = G  # a 1 m gap in the west wall
    view = MapView(cells, 0.0, 0.0, 0.0, RES)
    agent = ColourSequenceAgent(failed_target_radius_m=radius_m)
    obs = {"map": view.cells[None], "pose": np.array([0.0, 0.0, 0.0], np.float32)}
    half = cells.shape[0] * RES / 2
    first, _ = agent.predict(obs, None, np.array([True]), True)
    second, _ = agent.predict(obs, None, np.array([False]), True)
    moved_m = float(np.hypot(*((second - first) * half)))
    assert (moved_m > 1.0) == far


def test_near_any_is_inclusive_and_takes_no_points():
    from reflex_gym.agents.base import near_any

    points = [(1.0, 0.0), (0.0, 3.0)]
    assert near_any((0.0, 0.0), points, 1.0)  # exactly at the radius counts
    assert not near_any((0.0, 0.0), points, 0.999)
    assert near_any((0.0, 2.5), points, 0.5)
    assert not near_any((0.0, 0.0), None, 10.0)
    assert not near_any((0.0, 0.0), [], 10.0)
