"""The kinematic fidelity: the thesis's moves put in closed form, with their time and path."""

import math

import numpy as np
import pytest

from reflex_gym.agents import make_agent
from reflex_gym.backend import Base
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import FREE, OCCUPIED
from reflex_gym.motion.kinematic import KinematicMover
from reflex_gym.motion.robot_system import RobotSystem
from reflex_gym.motion.sensing import SensingClock
from reflex_gym.motion.turns import Move, moves_fit
from reflex_gym.robot import RobotParameters, body_displacement
from reflex_gym.sim.backend import SimBackend
from reflex_gym.sim.base import SimulatedBase
from reflex_gym.world.model import World

from ..helpers import square_room


def _kinematic(world: World) -> RobotSystem:
    return RobotSystem(SimBackend(world, seed=0), fidelity="kinematic")


def test_a_base_placed_in_a_wall_stays_where_it_was_and_counts_the_contact():
    base = SimulatedBase(square_room(2.0))
    assert base.place(Pose2D(1.0, 0.5, 0.3), duration_s=2.0, distance_m=1.1, steer_angle_rad=0.1)
    assert base.pose.x_m == pytest.approx(1.0) and base.pose.heading_rad == pytest.approx(0.3)
    assert (base.time_s, base.distance_m, base.steer_angle_rad) == (2.0, 1.1, 0.1)
    # the body's front (0.25 m ahead of the centre) would be in the wall at x = 2: it stops
    # where it touches, with that share of the time and path
    assert not base.place(Pose2D(1.9, 0.5, 0.0), duration_s=1.0, distance_m=0.9, steer_angle_rad=0)
    stop = base.pose
    assert 1.0 < stop.x_m < 1.9 and (base.collisions, base.last_error) == (1, "collision")
    share = (stop.x_m - 1.0) / 0.9
    assert base.time_s == pytest.approx(2.0 + share) and base.distance_m == pytest.approx(
        1.1 + 0.9 * share
    )
    assert stop.heading_rad == pytest.approx(0.3 * (1 - share))
    assert not base.space.shape_query(base.shape)
    # the front corner nearest the wall within 2 cm of it (a 64th of the way)
    c, s = math.cos(stop.heading_rad), math.sin(stop.heading_rad)
    front_x = stop.x_m + 0.25 * c + 0.2 * abs(s)
    assert 2.0 - 0.03 < front_x < 2.0
    assert base.place(Pose2D(0.0, 0.0, 0.0), duration_s=0.0, distance_m=0.0, steer_angle_rad=0)
    assert base.last_error == "" and base.pose == Pose2D(0.0, 0.0, 0.0)
    for kwargs in (
        {"duration_s": -1.0, "distance_m": 0.0, "steer_angle_rad": 0.0},
        {"duration_s": 0.0, "distance_m": math.nan, "steer_angle_rad": 0.0},
        {"duration_s": 0.0, "distance_m": 0.0, "steer_angle_rad": 1.0},  # past the lock
    ):
        with pytest.raises(ValueError):
            base.place(Pose2D(0.0, 0.0, 0.0), **kwargs)


class _NoPlacement:
    """A base with the Base commands only (as the robot's): it cannot be placed."""

    def __init__(self, base: SimulatedBase) -> None:
        self._base = base

    def __getattr__(self, name):
        if name == "place":
            raise AttributeError(name)
        return getattr(self._base, name)


def test_kinematic_fidelity_needs_a_base_that_can_be_placed():
    backend = SimBackend(square_room(2.0), seed=0)
    backend.base = _NoPlacement(backend.sim_base)
    assert isinstance(backend.base, Base)
    with pytest.raises(ValueError, match="place"):
        SensingClock(backend, fidelity="kinematic")
    with pytest.raises(ValueError, match="fidelity"):
        ExploreEnv("thesis-room", fidelity="kinematical")


def test_a_straight_drive_takes_its_length_at_the_cruising_speed_scanning_as_it_goes():
    rs = _kinematic(square_room(3.0))
    p = rs.params
    start = rs.robot_pose_map()
    t0, d0, scans0 = rs.time_s, rs.backend.odometry.distance_m, rs.scans_taken
    assert rs.mover.drive_to((start.x_m + 1.0, start.y_m)) == "reached"
    end = rs.robot_pose_map()
    assert (end.x_m - start.x_m, end.y_m - start.y_m) == pytest.approx((1.0, 0.0), abs=1e-9)
    assert end.heading_rad == pytest.approx(start.heading_rad, abs=1e-12)
    assert rs.time_s - t0 == pytest.approx(1.0 / p.drive_speed_m_s)
    assert rs.backend.odometry.distance_m - d0 == pytest.approx(1.0)
    # a scan every 0.12 m (9 stretches): 8 to look ahead, and one where it stopped
    assert rs.scans_taken - scans0 == 9
    # the swept cells are free, and the trajectory follows the drive
    g = rs.grid
    assert g.cells[g.cell_of(start.x_m + 0.5, start.y_m)] == FREE
    assert rs.trajectory[-1] == pytest.approx((end.x_m, end.y_m))


def test_each_k_turn_move_costs_its_steering_and_driving_time_and_ends_where_its_plan_does():
    rs = _kinematic(square_room(1.4))  # a 2.8 m room: a K-turn to face the other way
    mover = rs.mover
    p = rs.params
    drive_move = mover._drive_move
    seen = []

    def recorded(move: Move, err):
        before = rs.robot_pose_map()
        t0, steer0 = rs.time_s, rs.backend.odometry.steer_angle_rad
        ok = drive_move(move, err)
        seen.append((move, before, rs.robot_pose_map(), rs.time_s - t0, steer0, err))
        return ok

    mover._drive_move = recorded
    assert mover.turn_to(math.pi) == "turned"
    assert len(seen) >= 3 and rs.backend.odometry.collisions == 0
    assert abs(math.remainder(rs.robot_pose_map().heading_rad - math.pi, 2 * math.pi)) <= (
        math.radians(2.0)
    )
    for k, (move, before, after, dt, steer0, err) in enumerate(seen):
        phi = move.steer * p.max_steer_rad
        v = p.drive_speed_m_s if move.direction > 0 else p.reverse_speed_m_s
        steer_s = abs(phi - steer0) / p.steer_rate_rad_s
        planned = before.compose(
            Pose2D(*body_displacement(p, move.direction * move.length_m, phi, 1.0))
        )
        if k < len(seen) - 1:  # driven whole: its plan's end, its time
            assert dt == pytest.approx(steer_s + move.length_m / v)
            assert (after.x_m, after.y_m, after.heading_rad) == pytest.approx(
                (planned.x_m, planned.y_m, planned.heading_rad), abs=1e-9
            )
        else:  # the last ends on the tick the heading is within half the tolerance, or whole
            assert steer_s < dt <= steer_s + move.length_m / v + 1e-9
            assert err(after) <= math.radians(2.0)


def test_a_contact_behind_the_robot_stops_it_where_it_fitted_and_is_marked():
    # a post 10 cm behind the body, in the quarter the scanner cannot see
    post = np.array([[-0.45, -0.05], [-0.35, -0.05], [-0.35, 0.05], [-0.45, 0.05], [-0.45, -0.05]])
    world = World("post", "", (square_room(2.0).walls[0], post), start_pose=Pose2D(0, 0, 0))
    rs = _kinematic(world)
    g = rs.grid
    post_cells = [g.cell_of(-0.4, y) for y in (-0.025, 0.025)]
    assert all(g.cells[c] != OCCUPIED for c in post_cells)  # unseen
    reason = rs.mover.drive_to((-0.6, 0.0), backward=True)
    assert reason == "collision while driving" and rs.backend.odometry.collisions == 1
    # it stopped where the body's rear (0.25 m behind the centre) met the post at x -0.35
    here = rs.robot_pose_map()
    assert -0.35 < here.x_m - 0.25 < -0.35 + 0.01
    assert any(g.cells[c] == OCCUPIED for c in post_cells)
    assert not rs.mover.segment_is_safe((here.x_m, here.y_m), (-1.0, 0.0))


def _seen_occupied(rs: RobotSystem, xy: tuple[float, float]) -> None:
    """A scan's beam ends in the cell of ``xy`` (map frame): that cell is seen occupied."""
    g = rs.grid
    x, y = g.cell_centre(*g.cell_of(*xy))
    g.update_ranges(np.array([0.04]), np.array([0.0]), Pose2D(x - 0.04, y, 0.0))
    assert g.cells[g.cell_of(x, y)] == OCCUPIED


def test_the_rest_of_a_turn_is_checked_again_only_when_an_obstacle_appears_within_its_reach():
    rs = _kinematic(square_room(2.0))
    mover, g = rs.mover, rs.grid
    here = rs.robot_pose_map()
    rest = [Move(0, 1, 0.15)]  # 15 cm straight ahead: the body's front to 0.40 m
    clearance = rs.sensing._clearance
    rs.clearance()

    def computed() -> int:
        return clearance.full_updates + clearance.partial_updates

    before = computed()
    # cells turning free (the footprint) cannot narrow anything: no check
    g.mark_free_rectangle(here.x_m, here.y_m, here.heading_rad, 0.7, 0.5)
    assert mover._rest_fits(rest, 0.01)
    # an obstacle seen far from where the rest of the turn goes: no check either
    _seen_occupied(rs, (here.x_m - 1.5, here.y_m + 1.4))
    assert mover._rest_fits(rest, 0.01)
    assert computed() == before
    # one in its way: the rest is checked on the map as it is now, and does not fit
    _seen_occupied(rs, (here.x_m + 0.36, here.y_m))
    assert not mover._rest_fits(rest, 0.01)
    assert computed() == before + 1
    assert not moves_fit(
        rs.clearance(), (g.origin_x_m, g.origin_y_m), g.resolution_m, rs.params, here, rest, 0.01
    )


@pytest.mark.parametrize("world", ["thesis-room", "thesis-corridor"])
def test_kinematic_and_fast_fidelity_explore_the_thesis_worlds_alike(world):
    got = {}
    for fidelity in ("fast", "kinematic"):
        env = ExploreEnv(world, fidelity=fidelity, stop_on=("no_frontier", "stall"))
        agent = make_agent("reference")
        obs, info = env.reset(seed=0)
        steps, path = 0, info["path_length_m"]
        for k in range(40):
            a, _ = agent.predict(obs, None, np.array([k == 0]), True)
            obs, _, term, trunc, info = env.step(a)
            steps += 1
            path += info["path_length_m"]
            assert info["collisions"] == 0
            if term or trunc:
                break
        got[fidelity] = (info["coverage"], steps, path, info["sim_time_s"], info["termination"])
    (cf, sf, pf, tf, ef), (ck, sk, pk, tk, ek) = got["fast"], got["kinematic"]
    assert cf >= 0.98 and ck >= 0.98
    assert ef == ek == "no reachable unsearched area left"
    assert abs(sf - sk) <= 1
    assert pk == pytest.approx(pf, rel=0.2) and tk == pytest.approx(tf, rel=0.2)


def test_a_kinematic_mover_refuses_a_spacing_longer_than_the_body():
    backend = SimBackend(square_room(2.0), seed=0)
    sensing = SensingClock(backend, fidelity="kinematic")
    with pytest.raises(ValueError, match="scan_spacing_m"):
        KinematicMover(sensing, backend.base, backend.odometry, scan_spacing_m=0.6)
    fast = SensingClock(SimBackend(square_room(2.0), seed=0), fidelity="fast")
    with pytest.raises(ValueError, match="kinematic"):
        KinematicMover(fast, backend.base, backend.odometry)
    assert RobotParameters().length_m == 0.5
