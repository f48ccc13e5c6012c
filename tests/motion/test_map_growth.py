"""On the robot the map grows as the floor is found (no world says how big it is)."""

import numpy as np
import pytest

from reflex_gym.agents import NearestFrontierAgent
from reflex_gym.apps.explore_job import run_exploration
from reflex_gym.apps.flight_recorder import FlightRecorder, replay
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import FREE, MAX_GRID_CELLS, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.motion.robot_system import RobotSystem
from reflex_gym.motion.sensing import MAP_GROW_STEP_M
from reflex_gym.sim.backend import SimBackend
from reflex_gym.world.model import World


def _long_hall(length_m: float = 36.0, width_m: float = 4.0) -> World:
    """A hall ``length_m`` long, the robot 1 m from its west end facing east along it."""
    h = width_m / 2
    ring = np.array([[0, -h], [length_m, -h], [length_m, h], [0, h], [0, -h]], float)
    post = np.array([[20, -0.5], [20.4, -0.5], [20.4, 0.5], [20, 0.5], [20, -0.5]], float)
    return World("hall", "a long hall", (ring, post), start_pose=Pose2D(1.0, 0.0, 0.0))


def test_a_grid_grows_on_every_side_keeping_each_known_cell_in_its_place():
    g = OccupancyGrid(40, 40, 0.05)
    g.mark_free_rectangle(0.3, -0.2, 0.4, 0.6, 0.3)
    g.cells[g.cell_of(-0.5, 0.7)] = OCCUPIED
    before = g.cells.copy()
    version = g.version
    points = [(x, y) for x in np.linspace(-0.95, 0.95, 9) for y in np.linspace(-0.95, 0.95, 9)]
    was = [before[g.cell_of(*p)] for p in points]
    g.grow(16)
    assert g.shape == (72, 72) and g.cell_of(0.0, 0.0) == (36, 36)  # the frame at the centre
    assert [g.cells[g.cell_of(*p)] for p in points] == was
    assert (g.cells[16:56, 16:56] == before).all()
    assert (g.cells[:16] == UNKNOWN).all() and (g.cells[:, 56:] == UNKNOWN).all()
    assert g.version == version + 1 and g.changed_since(version) is None
    for bad in (-1, 1.5, (MAX_GRID_CELLS - 72) // 2 + 1):
        with pytest.raises(ValueError, match="pad_cells"):
            g.grow(bad)


def test_the_map_grows_as_a_long_hall_is_found_and_keeps_what_it_knew():
    world = _long_hall()
    rs = RobotSystem(SimBackend(world, seed=0), fidelity="fast", map_size_cells=160, grow_map=True)
    g = rs.grid
    # the first scan saw 30 m down the hall: the 8 m grid grew (by 10 m a side, in 16 cells)
    # until it held the scan, which went into it again each time (before: cut at 4 m)
    step = 16 * int(np.ceil(MAP_GROW_STEP_M / 0.05 / 16))
    assert g.shape[0] > 160 and (g.shape[0] - 160) % (2 * step) == 0
    assert rs.sensing.map_growths == (g.shape[0] - 160) // (2 * step) >= 3
    start = rs.robot_pose_map()
    assert (start.x_m, start.y_m) == pytest.approx((0.0, 0.0), abs=1e-9)  # the frame stays
    to_map = rs.map_in_world.inverse()

    def cell(x: float, y: float) -> int:
        """The map's cell at world point (x, y)."""
        return g.cells[g.cell_of(*to_map.transform_points(np.array([[x, y]]))[0])]

    # the post's near face, 19 m down the hall, and the free hall before it
    assert cell(12.0, 0.0) == FREE and any(cell(20.0 + d, 0.0) == OCCUPIED for d in (0, 0.03))
    snapshot = {p: cell(*p) for p in [(x, 0.5) for x in range(2, 31, 2)]}
    assert rs.move_to((4.0, 0.0)).reached
    # past the post, 31 m down the hall, seen from the new place
    assert cell(31.0, 1.5) == FREE
    known_then = {p: v for p, v in snapshot.items() if v != UNKNOWN}
    assert len(known_then) >= 5 and all(cell(*p) == v for p, v in known_then.items())
    # nothing known within the growth margin of the edge
    rows, cols = g.known_window(margin_cells=0)
    assert rows.start >= 40 and cols.start >= 40
    assert g.shape[0] - rows.stop >= 40 and g.shape[1] - cols.stop >= 40


def test_on_the_robot_the_env_follows_the_growing_map_and_the_log_replays_it(tmp_path):
    # the simulator as the robot's backend: no world for the env, so no size to start from
    env = ExploreEnv(
        backend=SimBackend(_long_hall(), seed=0),
        environment_area_m2=36.0 * 4.0,
        fidelity="fast",
        map_size_cells=160,
        render_mode="rgb_array",
    )
    log = tmp_path / "run.mcap"
    summary = run_exploration(
        env, NearestFrontierAgent(), tmp_path / "run", seed=0, max_steps=3,
        recorder=FlightRecorder(log),
    )  # fmt: skip
    assert summary["steps"] >= 1
    n = env.system.grid.shape[0]
    assert n > 160 and env.map_size_cells == n
    assert env.half_extent_m == pytest.approx(n * 0.05 / 2)
    obs = env._obs()
    assert obs["map"].shape == (1, n, n) and env.observation_space.contains(obs)
    result = replay(log)
    assert result.grid.shape == env.system.grid.shape
    assert (result.grid.cells == env.system.grid.cells).all()
    assert result.pose_mismatches == 0
    # the step pictures line up the map from before a growth with the grown grid
    assert (tmp_path / "run" / "trajectory.png").exists()
