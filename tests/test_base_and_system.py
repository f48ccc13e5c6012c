import dataclasses
import itertools
import math

import numpy as np
import pytest

from reflex_gym.backend import Base
from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.grid_search import ground_distance_cells
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.mapping.termination import occupied_map_check
from reflex_gym.motion.paths import plan_path
from reflex_gym.motion.robot_system import RobotSystem
from reflex_gym.robot import RobotParameters
from reflex_gym.sim.backend import SimBackend, StartPoseError
from reflex_gym.sim.base import SimulatedBase
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.load import load_world

from .helpers import square_room

P = RobotParameters()


def test_robot_parameters_derived_values():
    assert P.max_speed_m_s == pytest.approx(math.pi * 0.10 * 160 / 60)
    assert P.min_turn_radius_m == pytest.approx(0.35 / math.tan(math.radians(30)))
    assert P.lock_to_lock_s == pytest.approx(1.5)
    with pytest.raises(ValueError, match="drive_speed_m_s"):
        RobotParameters(drive_speed_m_s=2.0)
    with pytest.raises(ValueError, match="width_m"):
        RobotParameters(width_m=float("nan"))


def test_base_drives_straight_and_turns_on_the_kinematic_circle():
    base = SimulatedBase(square_room(half_m=5.0), pose=Pose2D(0, 0, 0))
    assert isinstance(base, Base)
    base.set_drive(0.5)
    base.advance(2.0)
    assert base.pose.x_m == pytest.approx(0.5 * P.max_speed_m_s * 2.0, abs=1e-6)
    assert base.pose.y_m == pytest.approx(0.0, abs=1e-9) and base.collisions == 0
    # full left lock: the front axle runs on a circle of the minimum radius; one lap returns
    base.reset(Pose2D(0, 0, 0))
    base.set_steer(1)
    base.advance(2.0)
    st = base.status()
    assert st.left_limit and not st.right_limit and not st.centred and st.steering == 0
    base.set_drive(0.3)
    base.advance(2 * math.pi * P.min_turn_radius_m / (0.3 * P.max_speed_m_s))
    assert (base.pose.x_m, base.pose.y_m) == pytest.approx((0.0, 0.0), abs=1e-6)
    assert base.pose.heading_rad == pytest.approx(0.0, abs=1e-6)


def test_steering_motor_timing_and_homing():
    base = SimulatedBase(square_room(), pose=Pose2D(0, 0, 0))
    base.set_steer(-1)
    base.advance(0.5)  # 40 deg/s for 0.5 s: 20 degrees, not yet at the lock
    assert math.degrees(base.steer_angle_rad) == pytest.approx(-20.0)
    assert not base.status().right_limit
    base.advance(1.0)
    assert base.status().right_limit and math.degrees(base.steer_angle_rad) == pytest.approx(-30.0)
    base.home_steering()
    assert base.status().homing
    base.advance(1.0)  # 30 degrees at 40 deg/s: 0.75 s
    st = base.status()
    assert not st.homing and st.centred
    assert abs(base.steer_angle_rad) <= P.home_tolerance_rad / 2 + 1e-12
    with pytest.raises(ValueError):
        base.set_steer(2)
    with pytest.raises(ValueError):
        base.set_drive(float("nan"))


def test_collision_is_counted_and_stops_the_drive():
    base = SimulatedBase(square_room(half_m=2.0), pose=Pose2D(0, 0, 0))
    base.set_drive(0.5)
    base.advance(5.0)
    assert base.collisions >= 1
    assert base.status().last_error == "collision" and base.status().drive == 0.0
    # the body stopped at the wall: its front at x = 2 m
    assert base.pose.x_m + P.length_m / 2 == pytest.approx(2.0, abs=0.02)


def test_occupied_map_check_closed_and_open_maps():
    g = OccupancyGrid(100, 100, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[:] = UNKNOWN
    g.cells[10:60, 10:70] = OCCUPIED
    g.cells[11:59, 11:69] = FREE  # a 2.9 m x 2.4 m room, closed by a 1-cell wall
    area = 2.9 * 2.4
    closed = occupied_map_check(g, area)
    assert closed.complete and closed.black_fraction > 0.95 and "closed" in closed.reason
    g.cells[30:40, 69] = FREE  # a 50 cm door onto unknown space: 5 % of the outline
    g.cells[30:40, 70:75] = UNKNOWN
    door = occupied_map_check(g, area)
    assert door.complete and 0.85 < door.black_fraction < 0.97
    g.cells[11:59, 69] = FREE  # the whole east wall missing: 2.4 m of the 10.6 m outline
    g.cells[11:59, 70:75] = UNKNOWN
    opened = occupied_map_check(g, area)
    assert not opened.complete and 0.70 < opened.black_fraction < 0.85 and "open" in opened.reason
    wrong = occupied_map_check(g, 2 * area)
    assert not wrong.complete and "vs environment" in wrong.reason
    assert not occupied_map_check(OccupancyGrid(50, 50), 10.0).complete
    with pytest.raises(ValueError):
        occupied_map_check(g, 0.0)


def test_occupied_map_check_needs_black_edges():
    g = OccupancyGrid(100, 100, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[11:59, 11:69] = FREE  # searched but bordered by unknown, not walls
    r = occupied_map_check(g, 2.9 * 2.4)
    assert not r.complete and r.black_fraction < 0.1 and "open" in r.reason


def test_plan_path_goes_around_a_wall():
    g = OccupancyGrid(120, 120, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[:] = FREE
    g.cells[0, :] = g.cells[-1, :] = g.cells[:, 0] = g.cells[:, -1] = OCCUPIED
    g.cells[0:80, 60] = OCCUPIED  # a wall from the bottom, open at the top
    path = plan_path(g, (1.0, 1.0), (5.0, 1.0), robot_radius_m=0.3)
    assert path is not None and path[0] == (1.0, 1.0) and path[-1] == (5.0, 1.0)
    assert max(y for _, y in path) > 4.0  # went over the wall's end at y = 4 m
    # every leg keeps the robot's radius from the wall
    clear = []
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        for t in np.linspace(0, 1, 50):
            x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
            dx = max(3.0 - x, 0.0, x - 3.05)  # distance to the wall, cells [3.0, 3.05] x [0, 4.0]
            dy = max(y - 4.0, 0.0)
            clear.append(math.hypot(dx, dy) > 0.3)
    assert all(clear)
    g.cells[:, 60] = OCCUPIED
    assert plan_path(g, (1.0, 1.0), (5.0, 1.0), robot_radius_m=0.3) is None


def test_robot_system_lookaround_and_move_in_full_and_fast_fidelity():
    world = load_world("thesis-room")
    for fidelity in ("full", "fast"):
        rs = RobotSystem(
            SimBackend(
                world,
                physics_dt_s=0.04 if fidelity == "full" else 0.1,
                seed=0,
                noise=S300NoiseModel(),
            ),
            fidelity=fidelity,
        )
        r = rs.initial_lookaround()
        assert r.reached and r.collisions == 0
        pose = rs.robot_pose_map()
        # forward 1 m and a clockwise quarter turn
        assert pose.heading_rad == pytest.approx(-math.pi / 2, abs=math.radians(5))
        assert 1.6 < r.path_length_m < 2.6
        assert r.duration_s == pytest.approx(rs.time_s)
        target = (3.0, -1.0)
        m = rs.move_to(target)
        assert m.reached, m.reason
        end = rs.backend.odometry.pose
        assert math.hypot(end.x_m - 3.0, end.y_m + 1.0) < 0.2  # world frame = map frame here
        assert m.collisions == 0 and m.duration_s > 2 * rs.stop_s
        if fidelity == "full":
            assert rs.localization_status in ("ok", "degraded")
            truth = rs.odometry_sensor_pose_map()
            est = rs.sensor_pose_map()
            assert math.hypot(truth.x_m - est.x_m, truth.y_m - est.y_m) < 0.03


def test_bad_targets_end_the_move_without_moving():
    rs = RobotSystem(
        SimBackend(load_world("thesis-room"), physics_dt_s=0.1, seed=0), fidelity="fast"
    )
    before = rs.backend.odometry.pose
    for target, why in (
        ((100.0, 0.0), "outside the map"),
        ((-0.98, 0.0), "not in known free space"),
    ):
        r = rs.move_to(target)
        assert not r.reached and why in r.reason and r.path_length_m == 0.0
    assert rs.backend.odometry.pose == before


def test_sensor_mount_offset_is_honoured():
    params = RobotParameters(sensor_mount=Pose2D(0.15, 0.0, 0.0))
    world = load_world("thesis-room")
    rs = RobotSystem(SimBackend(world, params, seed=0), fidelity="full")
    assert rs.odometry_sensor_pose_map() == Pose2D(
        0.0, 0.0, 0.0
    )  # the map frame is the first sensor pose
    robot = rs.backend.odometry.pose
    assert (robot.x_m, robot.y_m) == pytest.approx(
        (world.start_pose.x_m - 0.15, world.start_pose.y_m)
    )
    sensor = SimulatedS300(world)
    assert sensor.sensor_pose(world.start_pose) == world.start_pose


def test_a_start_pose_inside_an_obstacle_is_refused_with_its_coordinates():
    box = np.array([[1.5, -0.5], [2.5, -0.5], [2.5, 0.5], [1.5, 0.5]])
    world = dataclasses.replace(
        square_room(half_m=4.0), obstacles=(box,), start_pose=Pose2D(2.0, 0.0, 0.0)
    )
    with pytest.raises(StartPoseError, match=r"x 2\.00 m, y 0\.00 m"):
        SimBackend(world)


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
