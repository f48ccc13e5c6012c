import math

import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.motion.robot_system import RobotSystem
from reflex_gym.motion.turns import Move, facing_error
from reflex_gym.robot import RobotParameters, SpaceNeeds
from reflex_gym.sim.backend import SimBackend
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.load import load_world
from reflex_gym.world.model import World

from ..helpers import fill_map_from_truth, square_room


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
            # every localized scan is counted by its status, with the largest error seen
            counts = rs.sensing.localization_counts
            assert set(counts) <= {"ok", "degraded"} and counts.get("ok", 0) > 100
            assert sum(counts.values()) <= rs.sensing.scans_taken
            assert 0.0 < rs.sensing.max_localization_error_m < 0.05
        else:
            assert rs.sensing.localization_counts == {}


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


def test_the_pose_is_worked_out_once_per_tick_and_follows_the_robot_as_it_moves():
    params = RobotParameters(sensor_mount=Pose2D(0.15, 0.05, 0.1))
    rs = RobotSystem(SimBackend(load_world("thesis-room"), params, seed=0), fidelity="fast")
    sensing = rs.sensing
    first = sensing.robot_pose_map()
    assert sensing.robot_pose_map() is first  # nothing moved: the same pose, not worked out again
    assert sensing.odometry_sensor_pose_map() is sensing.odometry_sensor_pose_map()
    rs.backend.base.set_drive(0.5)
    sensing.advance(1.0)
    rs.backend.base.set_drive(0.0)
    moved = sensing.robot_pose_map()
    truth = sensing._to_map.compose(rs.backend.odometry.pose)
    assert moved is not first and moved.x_m > first.x_m + 0.1
    assert (moved.x_m, moved.y_m, moved.heading_rad) == pytest.approx(
        (truth.x_m, truth.y_m, truth.heading_rad), abs=1e-12
    )
    sensor, expected = sensing.odometry_sensor_pose_map(), moved.compose(params.sensor_mount)
    assert (sensor.x_m, sensor.y_m, sensor.heading_rad) == pytest.approx(
        (expected.x_m, expected.y_m, expected.heading_rad), abs=1e-12
    )


@pytest.mark.parametrize("fidelity", ["fast", "full"])
def test_cells_wholly_under_the_body_are_never_obstacles(fidelity):
    """A cell drawn occupied under the robot (a door's jamb marked a cell into the opening)
    is cleared by the footprint; a cell beside the body, or within the localization margin
    of its outline in full fidelity, is kept."""
    rs = RobotSystem(
        SimBackend(load_world("thesis-room"), physics_dt_s=0.1, seed=0), fidelity=fidelity
    )
    rs.initial_lookaround()
    pose = rs.robot_pose_map()
    grid = rs.sensing.grid
    c, s = math.cos(pose.heading_rad), math.sin(pose.heading_rad)

    def cell_at(along, across):
        return grid.cell_of(pose.x_m + along * c - across * s, pose.y_m + along * s + across * c)

    inside, near_edge, beside = cell_at(0.1, 0.1), cell_at(0.0, 0.16), cell_at(0.0, 0.35)
    for cell in (inside, near_edge, beside):
        grid.cells[cell] = 0  # OCCUPIED
    rs.sensing._footprint_pose = None  # the next footprint update is due
    rs.sensing.clear_footprint()
    assert grid.cells[inside] == 255 and grid.cells[beside] == 0
    # 16 cm off the centre line: inside the 20 cm half width less half a cell (fast), but
    # within 5 cm of the outline for a localized pose (full)
    assert grid.cells[near_edge] == (255 if fidelity == "fast" else 0)


@pytest.mark.parametrize(
    "side_m, speed_factor", [(1.9, 1.1), (1.9, 1.25), (2.0, 1.25), (1.8, 1.25)]
)
def test_a_k_turn_driven_off_its_plan_is_planned_again_and_never_touches_a_wall(
    side_m, speed_factor
):
    # the base drives faster than commanded (a worn encoder, a light load): each timed move
    # of a K-turn in a tight room ends off the plan; the rest of the plan is checked from
    # where the robot is before each move (before: a collision in each of these rooms)
    backend = SimBackend(square_room(side_m / 2), physics_dt_s=0.1, seed=0)
    set_drive = backend.base.set_drive
    backend.base.set_drive = lambda v: set_drive(v * speed_factor)
    rs = RobotSystem(backend, fidelity="fast")
    reason = rs.mover.turn_to(math.pi)
    assert backend.odometry.collisions == 0
    if side_m >= 1.9:
        assert reason == "turned"
        assert abs(math.remainder(rs.robot_pose_map().heading_rad - math.pi, 2 * math.pi)) < 0.05


_IN_THE_CORRIDOR = Pose2D(-0.6, 0, math.pi)


def _known_corridor_system(width_m: float, start: Pose2D = _IN_THE_CORRIDOR) -> RobotSystem:
    """A corridor ``width_m`` wide from x = -3 to 0 opening into a 3 m x 3 m room, the
    robot at ``start`` (by default in the corridor at x = -0.6 facing its dead end), and the
    map filled in from the ground truth (as if explored)."""
    h = width_m / 2
    walls = (np.array([[0, 1.5], [0, h], [-3, h], [-3, -h], [0, -h], [0, -1.5], [3, -1.5],
                       [3, 1.5], [0, 1.5]], float),)  # fmt: skip
    world = World("corridor", "", walls, start_pose=start)
    rs = RobotSystem(SimBackend(world, physics_dt_s=0.1, seed=0), fidelity="fast")
    fill_map_from_truth(rs, world)
    return rs


def _first_turn_finds_no_room(rs: RobotSystem) -> list[Pose2D]:
    """Make the mover's first turn, where the robot stands, find no room (as in a tight
    spot); the later ones turn as usual. Returns the list of the poses each turn began at."""
    turn_to = rs.mover.turn_to
    calls: list[Pose2D] = []

    def tight_here(*args, **kwargs):
        calls.append(rs.robot_pose_map())
        return "no room to turn" if len(calls) == 1 else turn_to(*args, **kwargs)

    rs.mover.turn_to = tight_here
    return calls


def test_where_no_turn_fits_the_robot_first_drives_straight_to_where_one_does():
    rs = _known_corridor_system(0.7)
    target = tuple(rs.map_in_world.inverse().transform_points(np.array([[1.2, 0.8]]))[0])
    calls = _first_turn_finds_no_room(rs)
    start = rs.robot_pose_map()
    report = rs.move_to(target)
    # before: the move ended at once with "no room to turn"
    assert report.reached, report.reason
    assert report.collisions == 0
    # then the escape leg (straight back along the heading: nothing to turn), and the next
    # turn after backing out of the corridor into the room
    assert len(calls) >= 3 and calls[1] == start
    backed = calls[2]
    assert abs(math.remainder(backed.heading_rad - start.heading_rad, 2 * math.pi)) < 0.05
    assert 0.2 < math.hypot(backed.x_m - start.x_m, backed.y_m - start.y_m) <= 1.5 + 0.05


def test_what_the_robot_backs_into_unseen_is_marked_and_kept_away_from():
    # a post 10 cm behind the body, in the quarter the scanner cannot see: backing up hits it
    # (before: the cells stayed unknown, and the next moves hit it again, step after step)
    post = np.array([[-0.45, -0.05], [-0.35, -0.05], [-0.35, 0.05], [-0.45, 0.05], [-0.45, -0.05]])
    world = World("post", "", (square_room(2.0).walls[0], post), start_pose=Pose2D(0, 0, 0))
    rs = RobotSystem(SimBackend(world, physics_dt_s=0.1, seed=0), fidelity="fast")
    g = rs.sensing.grid
    post_cells = [g.cell_of(-0.4, y) for y in (-0.025, 0.025)]
    assert all(g.cells[c] != OCCUPIED for c in post_cells)  # unseen
    reason = rs.mover.drive_to((-0.6, 0.0), backward=True)
    assert reason == "collision while driving" and rs.backend.odometry.collisions >= 1
    here = rs.robot_pose_map()
    # the unknown cells round the body's rear are obstacles now, the post's among them
    assert any(g.cells[c] == OCCUPIED for c in post_cells)
    ahead = g.cell_of(here.x_m + 0.35, here.y_m)
    assert g.cells[ahead] == FREE  # what the scanner saw stays free
    assert not rs.mover.segment_is_safe((here.x_m, here.y_m), (-1.0, 0.0))


def test_a_robot_whose_way_in_narrowed_drives_back_the_way_it_came():
    # in along a 0.7 m corridor, then posts seen on arrival narrow it to 0.5 m on the map:
    # no route leads out (no room to turn, and none for a turn's drift on a straight drive),
    # but the robot can back out along the line it came in by (before: "no path", and
    # episodes in the buildings suite ended in such pockets at 69-84 %)
    rs = _known_corridor_system(0.7, start=Pose2D(1.0, 0.0, math.pi))
    to_map = rs.map_in_world.inverse()

    def m(x: float, y: float) -> tuple[float, float]:
        return tuple(float(v) for v in to_map.transform_points(np.array([[x, y]]))[0])

    inside = rs.move_to(m(-1.4, 0.0))
    assert inside.reached and inside.collisions == 0, inside.reason
    assert len(rs.mover.recent_routes) == 1
    g = rs.sensing.grid
    for x in np.arange(-2.9, -0.05, 0.05):  # the corridor's sides, 25 cm from its middle
        for y in (-0.275, 0.275):
            g.cells[g.cell_of(*m(x, y))] = OCCUPIED
    g.version += 1
    room = m(1.5, 0.8)
    saved = list(rs.mover.recent_routes)
    rs.mover.recent_routes.clear()
    assert rs.mover.retrace_route(room) is None
    refused = rs.move_to(room)
    assert not refused.reached and refused.reason == "no path over known free space"
    rs.mover.recent_routes.extend(saved)
    back, on = rs.mover.retrace_route(room)
    assert math.dist(back[-1], m(1.0, 0.0)) < 0.1 and on[-1] == room
    out = rs.move_to(room)
    assert out.reached and out.collisions == 0, out.reason
    end = rs.backend.odometry.pose
    assert math.hypot(end.x_m - 1.5, end.y_m - 0.8) < 0.2
    # the way back from the room no longer leads into the corridor it left (before: the
    # move's own stops, which began there)
    way_back = rs.mover.retrace_points()
    assert way_back and math.dist(way_back[-1], m(1.0, 0.0)) < 0.1
    to_world = rs.map_in_world
    assert all(to_world.transform_points(np.array([q]))[0][0] > 0.5 for q in way_back)
    # the drive check of the agents and the env says so too, given where it came from
    rs2 = _known_corridor_system(0.7, start=Pose2D(1.0, 0.0, math.pi))
    assert rs2.move_to(m(-1.4, 0.0)).reached
    g2 = rs2.sensing.grid
    g2.cells[...] = g.cells
    g2.version += 1
    here = rs2.robot_pose_map()
    needs = SpaceNeeds.of(rs2.params)
    cut = DriveCheck(g2.cells, g2.frame, (here.x_m, here.y_m), needs, here.heading_rad)
    assert not cut(room)
    came = DriveCheck(
        g2.cells, g2.frame, (here.x_m, here.y_m), needs, here.heading_rad, came_from=[m(1.0, 0.0)]
    )
    assert came(room)
    # the same from the check without came_from, which keeps its own answer
    twin = cut.with_came_from([m(1.0, 0.0)])
    assert twin(room) and not cut(room)


def test_a_move_that_drove_back_part_of_the_way_keeps_the_rest_of_the_way_back():
    # the robot went A -> B, then B -> C -> D into a pocket; a move then drove back through C
    # and B and on to E, where it ended (here: a leg not safe after the turn). The way back
    # from E is B, then A: not C and D, back into the pocket, and not a way back that ends
    # at D (before: the move's own stops replaced the routes, D -> C -> B -> E, and a robot
    # stuck where such a move ended had no way out: gen-building-900012, "nothing reachable
    # left" at 36 %)
    rs = _known_corridor_system(0.7, start=Pose2D(1.0, 0.0, math.pi))
    mover = rs.mover
    here = rs.robot_pose_map()
    e = (here.x_m, here.y_m)
    a, b, c, d = (
        (e[0] + 3.0, e[1]),
        (e[0] + 2.0, e[1]),
        (e[0] + 1.5, e[1] + 0.5),
        (e[0] + 1.0, e[1] + 1.0),
    )
    mover.recent_routes.extend([[a, b], [b, c, d]])
    # where the move began (D), the way back was C, B, A
    chain = [c, b, a]
    mover._remember_route([d, c, b, e], chain, driven_back=2, back_upto=2)
    assert list(mover.recent_routes) == [[a, b], [b, e]]
    assert mover.retrace_points() == [b, a]
    # a move that drove back through none of it: its stops follow the old way back
    mover.recent_routes.clear()
    mover.recent_routes.extend([[a, b], [b, c, d]])
    mover._remember_route([d, e], chain, driven_back=0, back_upto=None)
    assert mover.retrace_points() == [d, c, b, a]
    # one that drove back all the way and on: the way back begins where it left the old one
    mover.recent_routes.clear()
    mover.recent_routes.extend([[a, b], [b, c, d]])
    mover._remember_route([d, c, b, a, e], chain, driven_back=3, back_upto=3)
    assert mover.retrace_points() == [a]


def test_where_a_turn_moved_the_robot_is_a_stop_of_the_way_back():
    # a K-turn (or a nudge where the robot cannot turn) moves the robot before the leg:
    # the way back must reach the leg's start along the leg, with the body as it stood then;
    # from the stop before the turn, at the leg's heading, the body's corner lay in a wall
    # (gen-building-900012: the way back past a chair refused, the robot stuck at 36 %)
    rs = _known_corridor_system(0.7, start=Pose2D(1.0, 0.0, math.pi))
    to_map = rs.map_in_world.inverse()
    start = rs.robot_pose_map()
    target = tuple(float(v) for v in to_map.transform_points(np.array([[2.2, 0.9]]))[0])
    report = rs.move_to(target)
    assert report.reached and report.collisions == 0, report.reason
    stops = rs.mover.recent_routes[-1]
    assert len(stops) == 3  # where it stood, where the turn left it, where it ended
    assert math.dist(stops[0], (start.x_m, start.y_m)) < 1e-9
    assert math.dist(stops[1], stops[0]) > 0.02
    assert math.dist(stops[2], target) < 0.1
    # the leg from the turn's end was driven straight: the robot's heading points along it
    end = rs.robot_pose_map()
    along = math.atan2(stops[2][1] - stops[1][1], stops[2][0] - stops[1][0])
    assert abs(math.remainder(end.heading_rad - along, math.pi)) < math.radians(3)


def test_a_stretch_of_the_way_back_driven_from_off_its_line_is_checked_for_the_bodys_end():
    # the way back drives the robot's own stretches in reverse; along the line it came by the
    # body's leading end at a stop lies where the body stood, so planning does not check it,
    # but the turn before a stretch can move the robot off that line: then the body meets the
    # stop at another angle, and its corner can reach what it missed before (a learned agent's
    # episode on a generated building hit a wall so). From where the robot stands after the
    # turn the end beyond the stop is checked too.
    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    g = rs.sensing.grid
    g.cells[...] = FREE
    b = (0.0, 0.0)
    for x in np.arange(0.1, 0.21, 0.05):  # a post beside and beyond the stop b
        g.cells[g.cell_of(x, -0.25)] = OCCUPIED
    g.version += 1
    on_line, off_line = (-1.0, 0.0), (-1.0, 0.5)
    mover = rs.mover
    assert mover.sensing.clearance()[g.cell_of(*b)] < mover.needs.turn_m  # no room to turn at b
    assert mover._retrace_leg_is_safe(on_line, b)
    assert mover._retrace_leg_is_safe(on_line, b, from_here=True)  # the end clears the post
    assert mover._retrace_leg_is_safe(off_line, b)  # the strip to b is clear ...
    assert not mover._retrace_leg_is_safe(off_line, b, from_here=True)  # ... the end is not


def test_a_target_on_an_unseen_speck_inside_free_space_is_driven_to():
    # the planners fill the single unseen cells diverging beams leave inside free space (the
    # clearance map's rule), so an agent's frontier goal may be one; the mover refused it as
    # "not in known free space", the env counted it failed, and an episode on a generated
    # building ended at 9 % with "no reachable unsearched area left". A cell of unknown
    # space that is no speck is still refused.
    from reflex_gym.mapping.occupancy import UNKNOWN

    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    fill_map_from_truth(rs, square_room(6.0))
    g = rs.sensing.grid
    here = rs.robot_pose_map()
    speck = (here.x_m + 1.0, here.y_m)
    g.cells[g.cell_of(*speck)] = UNKNOWN
    g.version += 1
    report = rs.move_to(speck)
    assert report.reached and report.reason == "reached", report.reason
    unseen = (here.x_m - 1.0, here.y_m + 0.5)
    iy, ix = g.cell_of(*unseen)
    g.cells[iy - 2 : iy + 3, ix - 2 : ix + 3] = UNKNOWN  # a patch, not a speck
    g.version += 1
    assert rs.move_to(unseen).reason == "target not in known free space"


def test_with_no_place_to_turn_along_its_heading_the_robot_nudges_to_where_a_k_turn_fits():
    # the map can narrow round a place the robot drove to (a chair seen on arrival): no
    # K-turn fits where it stands and no point along its heading has the clearance of a
    # place to turn, yet a few centimetres on a K-turn fits. The move drives there straight
    # and turns (before: "no room to turn" three times, and a stall at 23 % from a random
    # start on a generated building)
    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    fill_map_from_truth(rs, square_room(6.0))
    start = rs.robot_pose_map()
    target = (start.x_m - 1.5, start.y_m + 1.5)
    calls = _first_turn_finds_no_room(rs)
    rs.mover._escape_route = lambda target_xy: None  # no place to turn along the heading
    nudge = rs.mover._nudge_route(target)
    assert nudge is not None and nudge[-1] == target
    along = math.hypot(nudge[0][0] - start.x_m, nudge[0][1] - start.y_m)
    assert 0.05 < along <= 0.5 + 1e-9
    report = rs.move_to(target)
    assert report.reached and report.collisions == 0, report.reason
    nudged = calls[2]  # after the straight drive (calls[1]: facing it, along the heading)
    assert abs(math.remainder(nudged.heading_rad - start.heading_rad, 2 * math.pi)) < 0.05
    assert math.hypot(nudged.x_m - start.x_m, nudged.y_m - start.y_m) <= 0.5 + 0.05


def test_a_drive_watches_the_line_it_drives_not_the_line_to_its_target():
    # the turn before a drive ends within its heading tolerance, so the robot drives beside
    # the line to its target (8 cm after 2.35 m at 2 degrees). The drive's check for
    # obstacles ahead looked along the line to the target, and a front corner it kept clear
    # hit a table (kinematic fidelity, gen-building-900012, one collision)
    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    g = rs.sensing.grid
    g.cells[...] = FREE
    g.cells[g.cell_of(2.59, 0.311)] = OCCUPIED  # a table's corner ahead-left of the target
    g.version += 1
    mover = rs.mover
    b = (2.35, 0.02)
    assert not mover._obstacle_ahead(Pose2D(0.0, 0.02, 0.0), b)  # on the line: clear
    off = Pose2D(0.0, 0.02, math.radians(2.0))
    assert mover._obstacle_ahead(off, b)  # where it drives, the corner meets it
    assert mover._obstacle_ahead(
        Pose2D(1.5, 0.02 + 1.5 * math.tan(off.heading_rad), off.heading_rad), b
    )
    assert not mover._obstacle_ahead(Pose2D(0.0, 0.02, math.radians(-2.0)), b)  # away from it


def test_a_leg_backed_along_keeps_room_for_the_rear_beyond_its_end_when_more_legs_follow():
    # the scanner never sees behind the robot; a leg behind it (within 2 m) may be backed
    # along, and the rear then leads. Its room beyond the leg's end was checked only on a
    # move's last leg, so a rear backed to a waypoint with a wall the map had never shown
    # just behind it touched that wall (an office SLAM map turned by 30 degrees). Such a
    # leg is now driven facing it unless the rear has that room.
    post = np.array([[-1.30, 0.26], [-1.22, 0.26], [-1.22, 0.34], [-1.30, 0.34], [-1.30, 0.26]])
    world = World("post", "", (square_room(3.0).walls[0], post), start_pose=Pose2D(0, 0, 0))
    rs = RobotSystem(SimBackend(world, physics_dt_s=0.1, seed=0), fidelity="fast")
    to_map = rs.map_in_world.inverse()

    def m(x: float, y: float) -> tuple[float, float]:
        return tuple(float(v) for v in to_map.transform_points(np.array([[x, y]]))[0])

    fill_map_from_truth(rs, world)
    g = rs.sensing.grid
    for x in (-1.225, -1.275, -1.325):  # round the post: never seen, unknown on the map
        for y in (0.275, 0.325, 0.375):
            g.cells[g.cell_of(*m(x, y))] = UNKNOWN
    g.version += 1
    here = rs.robot_pose_map()
    b, c = m(-0.975, 0.025), m(-0.975, 1.5)
    start = (here.x_m, here.y_m)
    # the strip to b is clear, the rear's room beyond it (the unseen corner) is not
    assert rs.mover.segment_is_safe(start, b, stop_at_b=False)
    assert not rs.mover.segment_is_safe(start, b, stop_at_b=True)
    drives: list[tuple[tuple[float, float], bool]] = []
    drive_to = rs.mover.drive_to

    def spy(xy, tolerance_m=0.03, backward=False):
        drives.append((tuple(xy), backward))
        return drive_to(xy, tolerance_m, backward)

    rs.mover.drive_to = spy
    rs.mover._first_legs = lambda here, target: [b, c]
    report = rs.move_to(c)
    assert report.collisions == 0, report.reason
    assert drives and drives[0][0] == b
    assert not drives[0][1]  # before: backed along, its rear corner 3.5 cm from the post


@pytest.mark.parametrize("fidelity", ["fast", "kinematic"])
def test_a_robot_that_starts_facing_a_wall_turns_as_far_as_it_sees_room_then_looks_again(
    fidelity,
):
    # the scanner is blind in the quarter behind the robot: a robot that starts 0.6 m from a
    # wall, facing it, knows only a strip beside the wall and its own footprint, and no whole
    # K-turn fits there. It refused every turn ("no room to turn") and never moved
    # (gen-building-900013 from a random start: 10 % searched). It now turns as far as the
    # known space allows, looks, and turns on as the scans show the room behind it.
    world = World("wall-ahead", "", square_room(3.0).walls, start_pose=Pose2D(2.4, 0.0, 0.0))
    rs = RobotSystem(SimBackend(world, physics_dt_s=0.1, seed=0), fidelity=fidelity)
    r = rs.initial_lookaround()
    assert r.reason == "no room to drive 1 m ahead"  # no "no room to turn" after it
    assert r.collisions == 0
    end = rs.backend.odometry.pose
    assert end.heading_rad == pytest.approx(-math.pi / 2, abs=math.radians(3))
    # then a target behind it, back in the room
    m = rs.move_to(tuple(rs.map_in_world.inverse().transform_points(np.array([[0.0, 0.0]]))[0]))
    assert m.reached and m.collisions == 0, m.reason
    end = rs.backend.odometry.pose
    assert math.hypot(end.x_m, end.y_m) < 0.2


def test_a_k_turn_move_that_hits_something_at_its_end_reports_the_collision():
    # the fast fidelity drives a move in chunks of up to 0.4 s and asked about a collision
    # only before each chunk: one in the last chunk went unreported, the K-turn went on as
    # if the move had been driven, and no contact was marked (gen-building-910006, frontier
    # agent: a rear backed onto a wall edge in unknown space)
    post = np.array([[-0.40, -0.05], [-0.36, -0.05], [-0.36, 0.05], [-0.40, 0.05], [-0.40, -0.05]])
    world = World("post", "", (square_room(3.0).walls[0], post), start_pose=Pose2D(0, 0, 0))
    rs = RobotSystem(SimBackend(world, physics_dt_s=0.1, seed=0), fidelity="fast")
    mover = rs.mover
    move = Move(0, -1, 0.15)  # straight back 15 cm: the rear (0.25 m behind) meets the post
    # after 11 cm, in the move's second chunk (0.75 s at 0.2 m/s)
    ok = mover._drive_move(move, facing_error(math.pi / 2, None))
    assert not ok
    assert rs.backend.odometry.collisions >= 1  # the post's faces it touched
    assert rs.backend.odometry.pose.x_m == pytest.approx(-0.11, abs=0.02)


def test_the_way_back_keeps_a_centimetre_where_a_cell_seen_since_narrowed_the_line_it_drove():
    # the way back retraces the line the robot drove with its body; a corner seen since at a
    # grazing angle is drawn a cell into it. With the tight needs' 2 cm (and the homing
    # residual's drift) a stretch whose line passes 0.225 m from a cell was refused, the
    # robot stood in a pocket, and the episode ended "nothing reachable left" with rooms
    # unsearched (gen-building-900003 from a random start, reference agent: 86.5 %, now
    # 97.7 %). The way back keeps 1 cm (RETRACE_MARGIN_M); a cell nearer still is refused.
    from reflex_gym.mapping.grid_search import strip_is_clear

    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    g = rs.sensing.grid
    mover = rs.mover
    mover._normal_needs = mover.needs
    a, b = (-1.775, 0.025), (0.025, 0.025)  # cell centres, 1.8 m apart
    for y_m, safe in ((0.275, True), (0.225, False)):
        g.cells[...] = FREE
        g.cells[g.cell_of(-0.125, y_m)] = OCCUPIED  # near b, beside the line
        g.version += 1
        clr = mover.sensing.clearance()
        assert clr[g.cell_of(-0.125, 0.025)] == pytest.approx(y_m - 0.025 - 0.025)
        assert mover._retrace_leg_is_safe(a, b) == safe
        # the 2 cm of before refused the first too
        tight = mover.needs.tight().along_heading()
        assert not strip_is_clear(
            clr, g.cell_of(*a), g.cell_of(*b), tight, g.resolution_m, front=False,
            start_free_m=mover.needs.body_radius_m,
        )  # fmt: skip


def test_the_way_back_across_a_k_turn_drives_its_moves_in_reverse():
    # a K-turn that moves the robot (a U-turn here: 1.3 m) is a stretch of the way back.
    # It was checked and driven as the straight line from where the turn ended to where it
    # began, which cuts through what the turn's arcs went round: in a nook of
    # map_office_raw a wall 0.12 m from that line refused the only way out and the episode
    # ended at 47.7 % (now 99.8 %). The turn's moves are kept and driven back in reverse.
    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    g = rs.sensing.grid
    g.cells[...] = FREE
    g.version += 1
    m = rs.move_to((-3.0, 1.3))  # behind the robot: a U-turn first, then the leg
    assert m.reached, m.reason
    mover = rs.mover
    start, turned, _leg_end = mover.recent_routes[-1]
    assert math.dist(start, turned) > 1.0  # the U-turn moved the robot
    rec = mover.turn_records[(start, turned)]
    assert rec.start == Pose2D(0.0, 0.0, 0.0) and len(rec.moves) > 3
    # a post where the line from the turn's end to its start passes, inside the U-turn
    post = ((start[0] + turned[0]) / 2, (start[1] + turned[1]) / 2)
    g.cells[g.cell_of(*post)] = OCCUPIED
    g.version += 1
    assert not mover._retrace_leg_is_safe(turned, start)  # the straight line is blocked
    assert mover.drivable_retrace_points() == [turned, start]  # the turn driven back is not
    # driven back from where it ended, the moves in reverse end where it began
    undo = mover._turn_back(turned, start)
    assert [(u.steer, -u.direction, u.length_m) for u in reversed(undo)] == [
        (v.steer, v.direction, v.length_m) for v in rec.moves
    ]
    assert mover.drive_to(turned, backward=True) == "reached"  # back along the leg
    here = rs.robot_pose_map()
    assert math.dist((here.x_m, here.y_m), turned) < 0.1
    back = rs.mover._drive_turn_back(mover._turn_back((here.x_m, here.y_m), start) or undo)
    assert back == "reached"
    end_pose = rs.robot_pose_map()
    assert rs.backend.odometry.collisions == 0
    assert math.hypot(end_pose.x_m, end_pose.y_m) < 0.15


def test_a_stretch_with_a_drive_in_it_is_no_k_turn_of_the_way_back():
    # a turn that moved the robot less than 2 cm adds no stop, so its moves and the leg
    # driven after it make one stretch: that stretch is a straight drive back, not the
    # turn's moves in reverse (which would end where the leg began)
    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    mover = rs.mover
    a = (0.0, 0.0)
    for drove, kept in ((False, True), (True, False)):
        mover.turn_records.clear()
        stops = [a]
        mover._mark_stop()
        mover._moves_since_stop.append(Move(1, 1, 0.03))
        mover._drove_since_stop = drove
        mover._new_stop(stops)
        here = rs.robot_pose_map()
        assert ((a, (here.x_m, here.y_m)) in mover.turn_records) == kept
        assert mover._moves_since_stop == [] and not mover._drove_since_stop


def test_a_robot_on_the_line_it_came_by_backs_along_it_without_the_ends_check():
    # the robot drove forward from b to a; a scan since marked a wall cell at the corner of
    # where its rear was at b (the thesis's rule draws a wall face a cell into the room). The
    # end check after a turn (test above) is for a robot the turn moved off the line; one
    # that stands on it, aligned (no turn needed), retraces what its body swept. Before, it
    # was refused that way back after every turn that did not move it: on
    # gen-building-900012 (reference agent) a robot that had come into a room through a
    # tight passage was refused its way out three moves in a row and the episode ended as
    # stalled at 95.8 %.
    rs = RobotSystem(SimBackend(square_room(6.0), physics_dt_s=0.1, seed=0), fidelity="fast")
    g = rs.sensing.grid
    g.cells[...] = FREE
    here = rs.robot_pose_map()
    c, s = math.cos(here.heading_rad), math.sin(here.heading_rad)
    a = (here.x_m, here.y_m)
    b = (a[0] - 1.0 * c, a[1] - 1.0 * s)  # 1 m behind the robot, on its heading's line
    along, aside = 1.0 + 0.23, 0.18  # beyond b, at the rear corner of the body there
    g.cells[g.cell_of(a[0] - along * c - aside * s, a[1] - along * s + aside * c)] = OCCUPIED
    g.version += 1
    mover = rs.mover
    assert mover.sensing.clearance()[g.cell_of(*b)] < mover.needs.turn_m  # no turning at b
    assert mover._retrace_leg_is_safe(a, b)
    assert not mover._retrace_leg_is_safe(a, b, from_here=True)
    # where it came to b from, with room to turn: back and to the right (away from the cell)
    k, q = math.cos(math.radians(40)), math.sin(math.radians(40))
    c_ = (b[0] - k * c + q * s, b[1] - k * s - q * c)
    assert mover._retrace_leg_is_safe(b, c_)
    mover.recent_routes.append([c_, b, a])
    target = (c_[0] - 1.5 * s, c_[1] + 1.5 * c)  # 1.5 m to the side of that
    # the way back first (as for an agent's target that only the way back leads to)
    mover._first_legs = lambda pose, xy: mover._retraced_legs(xy)
    report = rs.move_to(target)
    assert report.reached and report.collisions == 0, report.reason
    # it backed through b to where it came from (the way back it leaves begins there),
    # then went on; before, the way back was refused at once and the robot drove straight
    # to the target
    stops = mover.recent_routes[-1]
    assert math.dist(stops[0], c_) < 0.05, stops
    assert report.path_length_m > math.dist(a, b) + math.dist(b, c_)
