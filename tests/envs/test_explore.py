import math

import gymnasium as gym
import numpy as np
import pytest

from reflex_gym.envs import DownsampledMap, EgocentricMap, EpisodeRecorder, NormalizedPose
from reflex_gym.envs.explore import AREA_PER_STEP_M2, MIN_STEP_BUDGET, ExploreEnv
from reflex_gym.world.extent import map_reach_m
from reflex_gym.world.generate import generate_world


def test_reset_observation_and_info():
    env = ExploreEnv("thesis-room", fidelity="full", map_size_cells=400)
    obs, info = env.reset(seed=1)
    assert obs["map"].dtype == np.uint8 and set(np.unique(obs["map"])) <= {0, 128, 255}
    assert obs["pose"].dtype == np.float32 and obs["pose"].shape == (3,)
    # the look-around drove 1 m and turned clockwise by 90 degrees
    assert obs["pose"][2] == pytest.approx(-np.pi / 2, abs=0.1)
    assert 0.2 < info["coverage"] < 1.0 and info["step_reason"] == "look-around done"
    assert info["localization"] in ("ok", "degraded")


def test_step_moves_and_rewards_new_area():
    env = ExploreEnv("thesis-room", fidelity="fast", map_size_cells=400)
    env.reset(seed=0)
    target = np.array([3.0, -1.0], np.float32) / env.half_extent_m
    obs, reward, _term, trunc, info = env.step(target)
    assert info["reached"], info["step_reason"]
    assert np.hypot(obs["pose"][0] - 3.0, obs["pose"][1] + 1.0) < 0.2
    terms = info["reward_terms"]
    assert reward == pytest.approx(sum(terms.values()))
    assert terms["area"] == pytest.approx(info["new_searched_m2"]) and terms["path"] < 0
    assert info["path_length_m"] > 1.0 and info["collisions"] == 0 and not trunc
    # the true path is recorded (points at least 1 cm apart): as long as the distance driven
    path = np.array(env.trajectory)
    assert len(path) > 20
    assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(info["total_path_m"], rel=0.05)


def test_bad_actions_are_rejected():
    env = ExploreEnv("thesis-room", fidelity="fast", map_size_cells=200)
    env.reset(seed=0)
    for bad in ([np.nan, 0.0], [0.0, np.inf]):
        with pytest.raises(ValueError, match="finite"):
            env.step(np.array(bad, np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    # an unreachable target ends the step without moving, with the reason
    before = env.system.backend.odometry.pose
    _, _, _, _, info = env.step(np.array([0.95, 0.95], np.float32))
    assert (
        not info["reached"]
        and "target" in info["step_reason"]
        and env.system.backend.odometry.pose == before
    )


def test_wrappers_give_sb3_sized_images(tmp_path):
    base = ExploreEnv("thesis-room", fidelity="fast", map_size_cells=400, render_mode="rgb_array")
    for wrapper in (DownsampledMap, EgocentricMap):
        env = NormalizedPose(wrapper(base, size=64))
        obs, _ = env.reset(seed=0)
        assert obs["map"].shape == (1, 64, 64) and obs["map"].dtype == np.uint8
        assert env.observation_space["map"].shape == (1, 64, 64)
        assert obs["pose"].shape == (4,) and np.all(np.abs(obs["pose"]) <= 1)
        assert env.observation_space.contains(obs)
    ego = EgocentricMap(base, size=64, extent_m=8.0)
    obs, _ = ego.reset(seed=0)
    # the robot stands in known free space: the centre of the egocentric window is white
    assert obs["map"][0, 30:34, 30:34].mean() > 200
    rec = EpisodeRecorder(base, tmp_path)
    rec.reset(seed=0)
    rec.step(np.array([0.15, -0.05], np.float32))
    frame = base.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    red = (frame[..., 0] > 200) & (frame[..., 1] < 50) & (frame[..., 2] < 50)
    assert red.sum() > 50  # the trajectory is drawn
    rec.close()
    assert rec.paths and rec.paths[0].stat().st_size > 1000


def test_async_vector_env():
    envs = gym.make_vec(
        "reflex_gym/ExploreFast-v0",
        num_envs=2,
        vectorization_mode="async",
        world="thesis-room",
        map_size_cells=200,
    )
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs["map"].shape == (2, 1, 200, 200)
        _, rew, _, _, _ = envs.step(np.zeros((2, 2), np.float32))
        assert rew.shape == (2,)
    finally:
        envs.close()


def test_map_statistics_are_cached_only_while_nothing_changed():
    env = ExploreEnv("thesis-room", fidelity="fast", map_size_cells=400)
    env.reset(seed=0)
    v0 = env.system.grid.version
    _, _, _, _, refused = env.step(np.array([0.95, 0.95], np.float32))
    assert not refused["reached"] and env.system.grid.version == v0  # a refused target maps nothing
    _, _, _, _, again = env.step(np.array([0.9, 0.9], np.float32))
    assert (
        again["coverage"] == refused["coverage"]
        and again["occupied_check"] == refused["occupied_check"]
    )
    _, _, _, _, moved = env.step(np.array([3.0, -1.0], np.float32) / env.half_extent_m)
    assert moved["reached"] and env.system.grid.version > v0
    fresh = env.unwrapped._coverage(env.system.grid).searched_fraction
    assert moved["coverage"] == fresh and moved["coverage"] > refused["coverage"]


def test_human_render_mode_shows_the_rgb_picture_in_a_matplotlib_window(monkeypatch):
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.setattr(plt, "pause", lambda s: None)  # no event loop under Agg
    env = ExploreEnv("thesis-room", fidelity="fast", map_size_cells=400, render_mode="human")
    env.reset(seed=0)
    fig, _, artist = env._window
    shown = np.asarray(artist.get_array())
    ref = ExploreEnv("thesis-room", fidelity="fast", map_size_cells=400, render_mode="rgb_array")
    ref.reset(seed=0)
    assert np.array_equal(shown, ref.render())  # the same picture as rgb_array
    assert env.render() is None
    env.close()
    assert not plt.fignum_exists(fig.number)


def test_human_render_mode_without_matplotlib_says_what_to_install(monkeypatch):
    import builtins

    real_import = builtins.__import__

    def no_matplotlib(name, *a, **k):
        if name.startswith("matplotlib"):
            raise ImportError("no matplotlib")
        return real_import(name, *a, **k)

    monkeypatch.setattr(builtins, "__import__", no_matplotlib)
    with pytest.raises(ImportError, match=r"reflex-gym\[plot\]"):
        ExploreEnv("thesis-room", fidelity="fast", render_mode="human")


def test_a_stay_turns_the_robot_round_and_counts_as_a_stay():
    env = ExploreEnv("thesis-room", fidelity="fast", stop_on=("no_frontier", "stall"))
    obs, _ = env.reset(seed=0)
    before = env.system.robot_pose_map()
    obs, _, _, _, info = env.step(np.asarray(obs["pose"][:2]) / env.half_extent_m)
    after = env.system.robot_pose_map()
    assert info["step_reason"] == "stay: the target is where the robot stands (turned round)"
    assert not info["reached"]
    turned = abs((after.heading_rad - before.heading_rad + np.pi) % (2 * np.pi) - np.pi)
    assert turned > np.radians(170)  # it looks at the quarter behind it
    assert env._stays == 1 and env.stop_points  # a stay, and where it scanned from


def test_a_stays_turn_round_keeps_the_way_back():
    # the K-turn of a stay moves the robot (1.26 m here); it was not one of the moves the
    # way back follows, so the stops before it no longer led from where the robot stood:
    # after a stay in a pocket the env found no way out and ended the episode ("no
    # reachable unsearched area left" at 68.6 % on gen-building-900010)
    env = ExploreEnv("thesis-room", fidelity="fast", stop_on=("no_frontier", "stall"))
    env.reset(seed=0)
    start = env.system.robot_pose_map()
    target = np.array([start.x_m + 1.5, start.y_m + 0.3], np.float32) / env.half_extent_m
    obs, _, _, _, info = env.step(target)
    assert info["reached"]
    before = env.system.robot_pose_map()
    obs, _, _, _, info = env.step(np.asarray(obs["pose"][:2]) / env.half_extent_m)
    after = env.system.robot_pose_map()
    assert info["step_reason"].startswith("stay")
    assert math.dist((before.x_m, before.y_m), (after.x_m, after.y_m)) > 0.5
    back = env.system.mover.retrace_points()
    assert math.dist(back[0], (before.x_m, before.y_m)) < 0.05  # the turn, driven back
    assert math.dist(back[-1], (start.x_m, start.y_m)) < 0.05  # and the move before it


def test_the_map_holds_the_world_and_a_size_that_cuts_it_warns():
    floor = generate_world("building", 4, place=False)  # 39 m long
    env = ExploreEnv(floor, fidelity="fast")
    reach = map_reach_m(floor, env.params.sensor_mount)
    assert reach > 20.0
    assert env.map_size_cells * env.map_resolution_m / 2 >= reach + 1.0
    assert env.map_size_cells % 32 == 0
    assert ExploreEnv("thesis-room", fidelity="fast").map_size_cells == 800  # the thesis's
    with pytest.warns(UserWarning, match="cuts world 'gen-building-4' off"):
        ExploreEnv(floor, fidelity="fast", map_size_cells=800)
    with pytest.raises(ValueError, match="map_size_cells"):
        ExploreEnv("thesis-room", map_size_cells=3)


def test_the_step_budget_follows_the_reachable_area():
    env = ExploreEnv("thesis-room", fidelity="fast")
    env.reset(seed=0)
    assert env.step_budget() == MIN_STEP_BUDGET  # a small room: the registered ids' 60
    floor = ExploreEnv(generate_world("building", 3, place=False), fidelity="fast")
    floor.reset(seed=0)
    area = floor.coverage_report().free_area_m2
    assert area > 400
    assert floor.step_budget() == math.ceil(area / AREA_PER_STEP_M2)


def test_render_frames_have_one_size_and_record_video_writes_them(tmp_path):
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    env = gym.make("reflex_gym/ExploreFast-v0", world="thesis-corridor", render_mode="rgb_array")
    env = RecordVideo(env, str(tmp_path), episode_trigger=lambda e: True, disable_logger=True)
    env.reset(seed=0)
    sizes = {env.render().shape}
    for _ in range(4):
        _, _, term, trunc, _ = env.step(np.array([0.05, 0.05], np.float32))
        sizes.add(env.render().shape)
        if term or trunc:
            break
    env.close()
    assert sizes == {(640, 640, 3)}  # the known window grew; the frames did not
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_generated_worlds_are_drawn_from_the_listed_kinds():
    """``generate:rooms,building`` draws both kinds (and a map that holds a building),
    ``generate:any`` only the three small kinds; a kind not known is refused by name."""
    from reflex_gym.envs.explore import DEFAULT_MAP_SIZE_CELLS

    mixed = ExploreEnv("generate:rooms,building", fidelity="fast", world_seeds=(0, 1000))
    assert mixed.map_size_cells > DEFAULT_MAP_SIZE_CELLS
    seen = set()
    for seed in range(6):
        mixed.reset(seed=seed)
        seen.add(mixed.world.source.split(":")[1])
    assert seen == {"rooms", "building"}
    small = ExploreEnv("generate:any", fidelity="fast")
    assert small.map_size_cells == DEFAULT_MAP_SIZE_CELLS
    kinds = set()
    for seed in range(12):
        small.reset(seed=seed)
        kinds.add(small.world.source.split(":")[1])
    assert kinds <= {"rooms", "corridor", "obstacles"} and len(kinds) >= 2
    with pytest.raises(ValueError, match="'house' is no world kind"):
        ExploreEnv("generate:rooms,house")


def _pocket_env() -> ExploreEnv:
    """A 6 m x 4 m room (x 0..6) with a 0.7 m corridor west of it (x -3..0), the map filled
    in from the ground truth except a strip along the room's south wall (unseen: a
    frontier); after its look-around, the robot driven into the corridor, whose sides the
    map then shows 0.5 m apart (posts seen on arrival), its way back along the corridor's
    middle line."""
    from reflex_gym.geometry import Pose2D
    from reflex_gym.mapping.occupancy import OCCUPIED, UNKNOWN
    from reflex_gym.world.model import World

    from ..helpers import fill_map_from_truth

    walls = (np.array([[0, 2], [0, 0.35], [-3, 0.35], [-3, -0.35], [0, -0.35], [0, -2],
                       [6, -2], [6, 2], [0, 2]], float),)  # fmt: skip
    world = World("pocket", "", walls, start_pose=Pose2D(3.5, 0.5, 0.0))
    env = ExploreEnv(world, fidelity="fast", stop_on=("no_frontier", "stall"))
    env.reset(seed=0)
    rs = env.system
    g = rs.sensing.grid
    wxy = fill_map_from_truth(rs, world)
    to_map = rs.map_in_world.inverse()

    def m(x: float, y: float) -> tuple[float, float]:
        return tuple(float(v) for v in to_map.transform_points(np.array([[x, y]]))[0])

    assert rs.move_to(m(-1.4, 0.0)).reached
    here = rs.robot_pose_map()
    # the way back: along the corridor's middle line to the room, a stop every 0.6 m (the
    # stops of the move in wander by up to 0.13 m, which posts 0.25 m off the middle put in
    # the body's way: the mover could not drive back, and the env counted the room all the
    # same)
    rs.mover.recent_routes.clear()
    way_in = [m(2.0, 0.0), m(0.6, 0.0), m(-0.2, 0.0), m(-0.8, 0.0), (here.x_m, here.y_m)]
    rs.mover.recent_routes.append(way_in)
    for x in np.arange(-2.9, -0.05, 0.05):
        for y in (-0.25, 0.25):
            g.cells[g.cell_of(*m(x, y))] = OCCUPIED
    unseen = (wxy[:, 0] > 2.0) & (wxy[:, 0] < 4.0) & (wxy[:, 1] > -1.95) & (wxy[:, 1] < -1.2)
    g.cells.ravel()[unseen] = UNKNOWN
    g.version += 1
    return env


def test_in_a_pocket_the_frontiers_beyond_its_narrowed_way_in_still_count(monkeypatch):
    # the robot's own part of the map is the corridor: no goal there, and none beyond it
    # reachable from where it stands; it can drive back to the room (Mover.retrace_route),
    # so the frontier in the room counts (before: "no reachable unsearched area left" at
    # 36 % on gen-building-900012)
    import reflex_gym.envs.explore as explore

    env = _pocket_env()
    assert env.system.mover.retrace_points()  # the stops of the move into the corridor
    stats = env._map_statistics()
    assert all(c.goal_xy is None for c in stats["clusters"])  # none from where it stands
    assert stats["frontier_reachable"]
    env2 = _pocket_env()
    monkeypatch.setattr(explore, "goals_from_earlier_stops", lambda *a, **k: iter(()))
    assert not env2._map_statistics()["frontier_reachable"]


def test_a_way_back_that_narrowed_on_the_map_does_not_count_for_the_ending():
    # the pocket above with an obstacle seen since on the corridor's middle line, between
    # the robot and the room: the mover cannot drive back (retrace_route: None), so the
    # room's frontier is not reachable either (before: the env counted the whole way back,
    # the agent was sent there and the mover refused three times, "stalled" at 91 % on the
    # office map at 0.1 m per pixel)
    from reflex_gym.mapping.occupancy import OCCUPIED

    env = _pocket_env()
    rs = env.system
    back = rs.mover.retrace_points()
    g = rs.grid
    to_map = rs.map_in_world.inverse()
    room = tuple(float(v) for v in to_map.transform_points(np.array([[3.0, 0.5]]))[0])
    assert back and rs.mover.drivable_retrace_points() == back  # the way back is clear
    assert rs.mover.retrace_route(room) is not None
    block = tuple(float(v) for v in to_map.transform_points(np.array([[-1.0, 0.0]]))[0])
    g.cells[g.cell_of(*block)] = OCCUPIED
    g.version += 1
    assert rs.mover.drivable_retrace_points() == []
    assert rs.mover.retrace_route(room) is None
    assert not env._map_statistics()["frontier_reachable"]


@pytest.mark.parametrize("n_cells", [800, 1568, 1664, 1056, 961, 1200])
def test_downsampling_only_the_known_part_gives_cv2s_bytes(n_cells):
    # downsample_map resizes the blocks round the known window alone: the same bytes as
    # cv2's area resize of the whole map, for map sizes that split into blocks and not
    import cv2

    from reflex_gym.envs.wrappers import downsample_map

    rng = np.random.default_rng(n_cells)
    for _ in range(8):
        cells = np.full((n_cells, n_cells), 128, np.uint8)
        y0, x0 = (int(v) for v in rng.integers(0, n_cells - 40, 2))
        bh, bw = (int(v) for v in rng.integers(5, n_cells // 2, 2))
        block = rng.choice(np.array([0, 128, 255], np.uint8), (bh, bw), p=[0.2, 0.3, 0.5])
        cells[y0 : y0 + bh, x0 : x0 + bw] = block[: n_cells - y0, : n_cells - x0]
        want = cv2.resize(cells[::-1], (64, 64), interpolation=cv2.INTER_AREA)
        got = downsample_map(cells[None], 64)
        assert got.shape == (1, 64, 64) and got.dtype == np.uint8
        np.testing.assert_array_equal(got[0], want)
    blank = np.full((1, n_cells, n_cells), 128, np.uint8)  # nothing known yet
    np.testing.assert_array_equal(downsample_map(blank, 64), np.full((1, 64, 64), 128, np.uint8))
