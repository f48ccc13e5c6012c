import math

import cv2
import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.grid_search import strip_is_clear
from reflex_gym.motion.turns import facing_error, moves_fit, plan_partial_turn, plan_turn
from reflex_gym.robot import RobotParameters, SpaceNeeds
from reflex_gym.sim.base import SimulatedBase
from reflex_gym.world.model import World

P = RobotParameters()


def box_clearance(width_m: float, height_m: float, res: float = 0.05):
    n = int(6 / res)
    free = np.zeros((n, n), np.uint8)
    c = n // 2
    hw, hh = int(round(width_m / res / 2)), int(round(height_m / res / 2))
    free[c - hh : c + hh, c - hw : c + hw] = 1
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return (np.maximum(dist - 0.5, 0) * res).astype(np.float32), (-3.0, -3.0)


def drive_plan(plan, width_m, height_m):
    """Execute a plan on the simulated base in a walled box; return the base."""
    hx, hy = width_m / 2, height_m / 2
    ring = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
    base = SimulatedBase(World("box", "", (ring,)), P, pose=Pose2D(0, 0, 0))
    for m in plan:
        base.stop()
        if m.steer == 0:
            base.home_steering()
        else:
            base.set_steer(m.steer)
        base.advance(2.0)
        v = P.drive_speed_m_s if m.direction > 0 else P.reverse_speed_m_s
        base.set_drive(m.direction * v / P.max_speed_m_s)
        base.advance(m.length_m / v)
        base.set_drive(0.0)
    return base


def test_half_turn_in_a_room_and_the_plan_drives_without_collision():
    clr, origin = box_clearance(2.0, 2.0)
    err = facing_error(math.pi, None)
    plan = plan_turn(clr, origin, 0.05, P, Pose2D(0, 0, 0), err)
    assert plan is not None and len(plan) > 1
    assert any(m.direction < 0 for m in plan)  # a real K-turn: a 2 m room is too small for a U-turn
    base = drive_plan(plan, 2.0, 2.0)
    assert base.collisions == 0
    assert err(base.pose) < math.radians(3.0)


def test_u_turn_in_open_space_needs_no_reversing():
    clr, origin = box_clearance(5.5, 5.5)
    plan = plan_turn(clr, origin, 0.05, P, Pose2D(0, 0, 0), facing_error(math.pi, None))
    assert plan is not None and all(m.direction > 0 for m in plan)


def test_no_turn_where_the_body_does_not_fit():
    # a corridor narrower than the body's diagonal (0.64 m): the car cannot turn round
    clr, origin = box_clearance(4.0, 0.6)
    assert (
        plan_turn(clr, origin, 0.05, P, Pose2D(0, 0, 0), facing_error(math.pi, None), margin_m=0.0)
        is None
    )


def test_already_facing_and_facing_a_point():
    clr, origin = box_clearance(3.0, 3.0)
    assert plan_turn(clr, origin, 0.05, P, Pose2D(0, 0, 0), facing_error(0.01, None)) == []
    err = facing_error(None, (0.0, 1.0))  # a point to the left: turn about 90 degrees
    plan = plan_turn(clr, origin, 0.05, P, Pose2D(0, 0, 0), err)
    assert plan is not None and err(Pose2D(0, 0, 0)) > math.radians(80)


def _room_with_a_door(door_x_m: float, res: float = 0.05):
    """A 2.4 m square room with a 0.8 m wide corridor leaving its top wall at ``door_x_m``."""
    n = int(8 / res)
    free = np.zeros((n, n), np.uint8)
    c = n // 2

    def box(x0, y0, x1, y1):
        free[
            c + round(y0 / res) : c + round(y1 / res), c + round(x0 / res) : c + round(x1 / res)
        ] = 1

    box(-1.2, -1.2, 1.2, 1.2)
    box(door_x_m - 0.4, 1.1, door_x_m + 0.4, 3.5)
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return (np.maximum(dist - 0.5, 0) * res).astype(np.float32), (-4.0, -4.0)


def test_a_turn_towards_a_door_ends_where_the_drive_through_it_can_start():
    """The K-turn to face a point in the corridor ends on a spot from which the straight
    drive there keeps its strip clear; a turn that only faces the point ends beside the
    door for these rooms (the robot then cannot drive on: the bug on real floors)."""
    needs = SpaceNeeds.of(P)
    for door_x in (0.0, 0.4, -0.7):
        clr, origin = _room_with_a_door(door_x)
        target = (door_x, 3.0)
        err = facing_error(None, target)

        def cell(x, y, origin=origin):
            return (
                int(math.floor((y - origin[1]) / 0.05)),
                int(math.floor((x - origin[0]) / 0.05)),
            )

        ends = {}
        for then in (None, target):
            plan = plan_turn(
                clr, origin, 0.05, P, Pose2D(0, 0, 0), err, margin_m=0.01, max_nodes=12000,
                then_drive_to=then, needs=needs,
            )  # fmt: skip
            assert plan is not None
            base = drive_plan(plan, 2.4, 2.4)
            assert base.collisions == 0 and err(base.pose) < math.radians(3.0)
            e = base.pose
            ends[then is not None] = strip_is_clear(
                clr, cell(e.x_m, e.y_m), cell(*target), needs, 0.05, front=False,
                start_free_m=needs.body_radius_m,
            )  # fmt: skip
        assert ends[True], door_x
        assert not ends[False], door_x


def test_moves_fit_checks_a_plan_from_where_the_robot_is():
    clr, origin = box_clearance(2.0, 2.0)
    err = facing_error(math.pi, None)
    plan = plan_turn(clr, origin, 0.05, P, Pose2D(0, 0, 0), err, margin_m=0.03)
    assert plan is not None
    assert moves_fit(clr, origin, 0.05, P, Pose2D(0, 0, 0), plan, 0.03)
    # it starts by backing: the same moves from 10 cm further back, or turned 10 degrees,
    # graze a wall
    assert not moves_fit(clr, origin, 0.05, P, Pose2D(-0.1, 0, 0), plan, 0.0)
    assert not moves_fit(clr, origin, 0.05, P, Pose2D(0, 0, math.radians(10)), plan, 0.0)
    assert moves_fit(clr, origin, 0.05, P, Pose2D(0, 0, 0), [], 0.03)


def test_a_partial_turn_turns_as_far_as_the_known_space_allows():
    # known free: a strip 0.75 m deep along a wall ahead (what a robot that stands facing
    # the wall knows, its scanner blind behind it), the rest unknown: no whole quarter turn
    # fits (0.8 m would take one)
    res = 0.05
    n = 120
    free = np.zeros((n, n), np.uint8)
    c = n // 2
    free[c - 20 : c + 20, c - 6 : c + 9] = 1  # x from -0.3 to +0.45 m, y +-1 m
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    clr = (np.maximum(dist - 0.5, 0) * res).astype(np.float32)
    origin = (-c * res, -c * res)
    err = facing_error(-math.pi / 2, None)
    start = Pose2D(0.0, 0.0, 0.0)
    assert plan_turn(clr, origin, res, P, start, err, margin_m=0.01, max_nodes=12000) is None
    moves = plan_partial_turn(clr, origin, res, P, start, err, margin_m=0.01)
    assert moves
    assert moves_fit(clr, origin, res, P, start, moves, 0.01)
    end = drive_plan(moves, 20.0, 20.0).pose  # open space: only the kinematics
    assert err(start) - err(end) >= math.radians(10.0)
    # it demands its gain: 1.2 rad is more than the strip allows
    assert err(start) - err(end) < math.radians(60.0)
    assert (
        plan_partial_turn(clr, origin, res, P, start, err, margin_m=0.01, min_gain_rad=1.2) is None
    )
    # where a whole turn fits, the partial plan is that turn
    big, big_origin = box_clearance(5.5, 5.5)
    whole = plan_turn(big, big_origin, res, P, start, err, max_nodes=12000)
    assert plan_partial_turn(big, big_origin, res, P, start, err, max_nodes=12000) == whole
