"""Paths of straight legs between places to turn, with the robot's rectangle."""

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.clearance import clearance_from_cells, clearance_map
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, OccupancyGrid
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.paths import DriveCheck, plan_legs, plan_path
from reflex_gym.robot import RobotParameters, SpaceNeeds

PARAMS = RobotParameters()
NEEDS = SpaceNeeds.of(PARAMS)


def _legs_keep_their_strip(grid: OccupancyGrid, path) -> bool:
    """Every leg keeps half the body's width plus the margin from every occupied cell."""
    occ = np.argwhere(grid.cells == OCCUPIED)
    occ_xy = np.column_stack(grid.frame.centre_of(occ[:, 0], occ[:, 1]))
    for (x0, y0), (x1, y1) in itertools.pairwise(path):
        for t in np.linspace(0, 1, 60):
            p = np.array([x0 + t * (x1 - x0), y0 + t * (y1 - y0)])
            # distance to the nearest occupied cell's edge (cells are 5 cm squares)
            d = np.abs(occ_xy - p) - grid.resolution_m / 2
            if np.hypot(*np.maximum(d, 0.0).T).min() < NEEDS.drive_m - 1e-9:
                return False
    return True


def test_plan_path_goes_around_a_wall_with_its_waypoints_where_it_can_turn():
    g = OccupancyGrid(120, 120, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[:] = FREE
    g.cells[0, :] = g.cells[-1, :] = g.cells[:, 0] = g.cells[:, -1] = OCCUPIED
    g.cells[0:80, 60] = OCCUPIED  # a wall from the bottom, open at the top
    path = plan_path(g, (1.0, 1.0), (5.0, 1.0), NEEDS)
    assert path is not None and path[0] == (1.0, 1.0) and path[-1] == (5.0, 1.0)
    assert max(y for _, y in path) > 4.0  # went over the wall's end at y = 4 m
    assert _legs_keep_their_strip(g, path)
    clr = clearance_map(g)
    for x, y in path[1:-1]:  # every stop between the legs leaves room for a K-turn
        assert clr[g.cell_of(x, y)] >= NEEDS.turn_m
    g.cells[:, 60] = OCCUPIED
    assert plan_path(g, (1.0, 1.0), (5.0, 1.0), NEEDS) is None


def door_map(door_m: float, angle_deg: float, res: float = 0.05, half_m: float = 3.0):
    """Two rooms of 6 x 3 m split by a 10 cm wall through the origin at ``angle_deg`` to the
    map's x axis, with a door of ``door_m`` in its middle; a cell is occupied when its centre
    lies inside the wall. Start and goal 1.5 m either side of the door."""
    n = int(2 * half_m / res)
    g = OccupancyGrid(n, n, res)
    ys, xs = np.mgrid[0:n, 0:n]
    cx, cy = g.frame.centre_of(ys, xs)
    a = math.radians(angle_deg)
    along = cx * math.cos(a) + cy * math.sin(a)
    across = -cx * math.sin(a) + cy * math.cos(a)
    g.cells[:] = FREE
    g.cells[(np.abs(across) <= 0.05) & (np.abs(along) > door_m / 2)] = OCCUPIED
    g.cells[0, :] = g.cells[-1, :] = g.cells[:, 0] = g.cells[:, -1] = OCCUPIED
    nx, ny = -math.sin(a), math.cos(a)  # the wall's normal
    start = (-1.5 * nx + 0.3 * math.cos(a), -1.5 * ny + 0.3 * math.sin(a))
    goal = (1.5 * nx - 0.4 * math.cos(a), 1.5 * ny - 0.4 * math.sin(a))
    return g, start, goal


def _passes(door_m: float, angle_deg: float) -> tuple[bool, bool]:
    """(the planner finds a path through, the agents' reachability reaches the goal)."""
    g, start, goal = door_map(door_m, angle_deg)
    path = plan_path(g, start, goal, NEEDS)
    if path is not None:
        assert _legs_keep_their_strip(g, path)
    reach = Reachability(g.cells, g.frame, start, PARAMS)
    return path is not None, reach.is_target(*goal)


@pytest.mark.parametrize("angle_deg", [0, 30, 45, 90])
def test_a_door_is_passable_when_the_rectangle_with_its_margin_fits(angle_deg):
    """The 0.40 m body with 5 cm either side needs 0.50 m, plus the drift of the straight
    drive through the door and the map's 5 cm cells (an occupied cell counts as occupied to
    its edge): 0.55 m doors pass when they lie along the cells, 0.7 m at any angle. The
    circumscribed circle would need 0.74 m."""
    for door_m in (0.40, 0.50):
        assert _passes(door_m, angle_deg) == (False, False), door_m
    for door_m in (0.70, 0.85, 1.0):
        assert _passes(door_m, angle_deg) == (True, True), door_m
    if angle_deg in (0, 90):
        for door_m in (0.55, 0.60):
            assert _passes(door_m, angle_deg) == (True, True), door_m


def _turn_at(path, k) -> float:
    (ax, ay), (bx, by), (cx, cy) = path[k - 1], path[k], path[k + 1]
    a = math.atan2(by - ay, bx - ax) - math.atan2(cy - by, cx - bx)
    return abs(math.degrees(math.atan2(math.sin(a), math.cos(a))))


def test_in_a_narrow_aisle_the_robot_stops_only_for_small_turns():
    # an aisle 0.7 m wide and 3 m long between shelves: too narrow for a K-turn, wide
    # enough to correct the heading by a few degrees
    g = OccupancyGrid(160, 100, 0.05, origin_x_m=0.0, origin_y_m=0.0)
    g.cells[:] = FREE
    g.cells[0, :] = g.cells[-1, :] = g.cells[:, 0] = g.cells[:, -1] = OCCUPIED
    g.cells[:43, 50:110] = OCCUPIED  # the shelves south of the aisle ...
    g.cells[57:, 50:110] = OCCUPIED  # ... and north of it: the aisle is y = 2.15 .. 2.85 m
    path = plan_path(g, (1.0, 2.5), (7.0, 2.5), NEEDS)
    assert path is not None and _legs_keep_their_strip(g, path)
    for k in range(1, len(path) - 1):
        if 2.5 <= path[k][0] <= 5.5:  # a stop inside the aisle
            assert _turn_at(path, k) <= 30.0
    # the same aisle bending by 90 degrees: the robot cannot turn inside it
    g.cells[43:57, 80:110] = OCCUPIED  # the aisle ends at x = 4 m ...
    g.cells[57:, 66:80] = FREE  # ... and turns north
    assert plan_path(g, (1.0, 2.5), (3.6, 4.5), NEEDS) is None


def test_drive_check_on_the_known_window_answers_as_on_the_whole_map():
    from reflex_gym.geometry import GridFrame
    from reflex_gym.mapping.clearance import clearance_from_cells
    from reflex_gym.mapping.occupancy import UNKNOWN, known_window
    from reflex_gym.motion.paths import DriveCheck, can_drive

    g, start, _ = door_map(0.8, 30.0)
    # the known rooms inside a much bigger unknown map, off its centre
    big = np.full((400, 360), UNKNOWN, np.uint8)
    big[150 : 150 + g.cells.shape[0], 40 : 40 + g.cells.shape[1]] = g.cells
    frame = GridFrame(400, 360, 0.05, g.frame.origin_x_m - 2.0, g.frame.origin_y_m - 7.5)
    clr_full = clearance_from_cells(big, 0.05)
    window = known_window(big, 0)
    check = DriveCheck(big, frame, start, NEEDS, 0.3)
    assert check.clearance.shape[0] < 400 and check.clearance.shape[1] < 360
    rng = np.random.default_rng(1)
    answers = []
    for x, y in rng.uniform([-4.0, -4.0], [4.0, 4.0], size=(150, 2)):
        want = can_drive(clr_full, frame, window, start, (x, y), NEEDS, 0.3)
        assert check((x, y)) == want, (x, y)
        answers.append(want)
    assert 10 < sum(answers) < 140  # both answers were asked for
    sub = frame.window(slice(150, 210), slice(40, 70))
    assert sub.shape == (60, 30)
    assert sub.centre_of(0, 0) == pytest.approx(frame.centre_of(150, 40), abs=1e-12)
    assert sub.cell_of(*frame.centre_of(170, 55)) == (20, 15)


@pytest.mark.parametrize("fill", [True, False])
def test_a_drive_check_from_a_reachability_answers_as_one_from_the_map(fill):
    """Made from the Reachability of the same map and pose (its window, its filled cells),
    the check has the same clearance and the same answers, with and without the
    specks filled; unseen specks in the free space make the filling matter."""
    from reflex_gym.mapping.occupancy import UNKNOWN

    g, start, _ = door_map(0.8, 30.0)
    big = np.full((400, 360), UNKNOWN, np.uint8)
    big[150 : 150 + g.cells.shape[0], 40 : 40 + g.cells.shape[1]] = g.cells
    rng = np.random.default_rng(4)
    free = np.argwhere(big == FREE)
    specks = free[rng.choice(len(free), 60, replace=False)]
    big[specks[:, 0], specks[:, 1]] = UNKNOWN
    frame = GridFrame(400, 360, 0.05, g.frame.origin_x_m - 2.0, g.frame.origin_y_m - 7.5)
    reach = Reachability(big, frame, start, RobotParameters(), fill_specks=fill)
    direct = DriveCheck(big, frame, start, NEEDS, 0.3)
    shared = DriveCheck.from_reachability(reach, NEEDS, 0.3)
    # OpenCV's exact distance transform varies in its last bit from call to call (the
    # alignment of its buffers picks the vector path): equal to a micrometre, not the bit
    np.testing.assert_allclose(shared.clearance, direct.clearance, rtol=0, atol=1e-6)
    assert shared.window == direct.window and shared.frame == direct.frame
    targets = rng.uniform([-4.0, -4.0], [4.0, 4.0], size=(120, 2))
    answers = [direct((x, y)) for x, y in targets]
    assert [shared((x, y)) for x, y in targets] == answers
    assert 10 < sum(answers) < 110


def test_tight_needs_keep_2_cm_and_nothing_else_changes():
    normal = SpaceNeeds.of(RobotParameters())
    tight = normal.tight()
    assert tight.drive_m == pytest.approx(normal.half_width_m + 0.02)
    assert tight.turn_m == pytest.approx(normal.turn_m - 0.03)
    assert (tight.front_m, tight.drift_per_m, tight.half_width_m) == (
        normal.front_m, normal.drift_per_m, normal.half_width_m
    )  # fmt: skip
    assert tight.tight() == tight  # already at 2 cm


def _rooms_with_a_door(door_cells: int):
    """Two walled rooms side by side (a 2-cell wall between) with a door in the wall."""
    cells = np.full((160, 160), 128, np.uint8)
    cells[40:120, 20:140] = OCCUPIED
    cells[42:118, 22:78] = FREE
    cells[42:118, 80:138] = FREE
    h = door_cells // 2
    cells[80 - h : 80 - h + door_cells, 78:80] = FREE
    return cells


def test_drive_check_takes_a_door_only_the_tight_needs_pass():
    # with a 10 cm margin the usual needs refuse an 11-12 cell door that the tight needs
    # (2 cm) pass: the robot system then leaves a room it could not leave before, as the
    # mover does (Mover.move_to)
    frame = GridFrame.centred(160, 160, 0.05)
    needs = SpaceNeeds.of(RobotParameters(), margin_m=0.10)
    start, goal = frame.centre_of(80, 50), frame.centre_of(80, 110)
    for door, usual, tight in ((10, False, False), (12, False, True), (14, True, True)):
        cells = _rooms_with_a_door(door)
        check = DriveCheck(cells, frame, start, needs, 0.0)
        assert check(goal) == tight, door
        plain = DriveCheck(cells, frame, start, needs, 0.0)
        plain._tight = None  # the check without its fallback
        assert plain(goal) == usual, door


def test_drive_check_answers_the_usual_or_the_tight_route_in_either_order():
    # the check asks the tight needs first (a failing usual route is slow to refuse); its
    # answer is still "the usual needs reach it, or the goal has room to turn and the tight
    # needs reach it", target for target
    from reflex_gym.motion.paths import can_drive

    frame = GridFrame.centred(160, 160, 0.05)
    needs = SpaceNeeds.of(RobotParameters(), margin_m=0.10)
    start = frame.centre_of(80, 50)
    rng = np.random.default_rng(4)
    for door in (10, 12, 14):
        cells = _rooms_with_a_door(door)
        clr = clearance_map_of(cells)
        window = (slice(0, 160), slice(0, 160))
        check = DriveCheck(cells, frame, start, needs, 0.0)
        free = np.argwhere(clr >= needs.drive_m)
        for iy, ix in free[rng.choice(len(free), 12, replace=False)]:
            goal = frame.centre_of(int(iy), int(ix))
            usual = can_drive(clr, frame, window, start, goal, needs, 0.0)
            tight = clr[iy, ix] >= needs.turn_m and can_drive(
                clr, frame, window, start, goal, needs.tight(), 0.0
            )
            assert check(goal) == (usual or tight), (door, iy, ix)


def clearance_map_of(cells: np.ndarray) -> np.ndarray:
    """The clearance (m) of a whole 5 cm map."""
    return clearance_from_cells(cells, 0.05, (slice(None), slice(None)))


def _chicane() -> np.ndarray:
    """A 1.3 m corridor, 8 m long, with a ledge 0.4 m deep from its left wall and, 0.85 m
    further on, a 0.5 m pillar right of its middle, leaving a 0.6 m gap to the left: the
    way through bends twice where the robot cannot turn (as a corridor of
    ``gen-building-900004`` does)."""
    cells = np.full((160, 30), OCCUPIED, np.uint8)
    cells[1:-1, 2:28] = FREE
    cells[90:100, 2:10] = OCCUPIED  # the ledge
    cells[61:73, 14:24] = OCCUPIED  # the pillar
    return cells


def test_a_chicane_is_driven_by_backing_up_to_a_nearer_waypoint():
    # the legs take the farthest waypoint that works first; before, when no leg led on
    # from there, the route failed ("no path"), although stopping nearer let the robot nudge
    # through (on that building, with the reference agent's blacklist threshold raised to
    # 100 cells, an episode ended at 72 %: every goal beyond the chicane was refused)
    cells = _chicane()
    frame = GridFrame(160, 30, 0.05, 0.0, 0.0)
    start, goal = (0.75, 7.0), (0.75, 1.0)
    assert DriveCheck(cells, frame, start, NEEDS, -math.pi / 2)(goal)
    clr = clearance_map_of(cells)
    window = (slice(0, 160), slice(0, 30))
    route = plan_legs(clr, frame, window, start, goal, NEEDS.tight())
    assert route is not None and route[0] == start and route[-1] == goal
    for (x0, y0), (x1, y1) in itertools.pairwise(route):  # each leg keeps its strip
        for t in np.linspace(0.0, 1.0, 40):
            c = frame.cell_of(x0 + t * (x1 - x0), y0 + t * (y1 - y0))
            assert clr[c] >= NEEDS.tight().drive_m - 1e-6
    assert min(x for x, _ in route) < 0.55  # through the gap left of the pillar
    assert plan_legs(clr, frame, window, start, goal, NEEDS) is None  # 5 cm: no way


def test_a_route_whose_shortest_way_cannot_be_driven_takes_another():
    # two 0.6 m passages through a block: the shorter zigzags (no room to turn at its
    # bends), the other runs straight but longer through the block; both narrow, so however
    # strongly narrow cells cost, the search takes the zigzag. The zigzag is closed and
    # the search runs again (before: "no path")
    cells = np.full((120, 200), OCCUPIED, np.uint8)
    cells[2:-2, 2:-2] = FREE
    cells[2:-2, 80:120] = OCCUPIED
    cells[2:30, 66:134] = OCCUPIED
    cells[54:66, 80:104] = FREE  # the zigzag
    cells[54:82, 92:104] = FREE
    cells[70:82, 92:120] = FREE
    cells[10:22, 66:134] = FREE  # the straight one
    frame = GridFrame(120, 200, 0.05, 0.0, 0.0)
    start, goal = (2.0, 3.0), (8.0, 3.0)
    assert DriveCheck(cells, frame, start, NEEDS, 0.0)(goal)
    route = plan_legs(
        clearance_map_of(cells), frame, (slice(0, 120), slice(0, 200)), start, goal, NEEDS
    )
    assert route is not None
    in_block = [y for x, y in route if 3.3 <= x <= 6.7]
    assert in_block and max(in_block) < 1.5  # through the straight passage (y 0.5-1.1)
    cells[10:22, 66:134] = OCCUPIED  # without it: no way
    assert not DriveCheck(cells, frame, start, NEEDS, 0.0)(goal)


def test_after_one_search_found_no_way_goals_in_other_parts_are_refused_without_one(
    monkeypatch,
):
    # a search that finds no way visits every cell the robot could reach (10 ms on the env's
    # map); after the first, the crossable cells' parts are labelled and the next goals in
    # another part than the start's are refused at once, for every start on that map
    import reflex_gym.motion.paths as paths

    cells = _rooms_with_a_door(0)  # no door: two parts
    frame = GridFrame.centred(160, 160, 0.05)
    start, goal = frame.centre_of(80, 50), frame.centre_of(80, 110)
    clr = clearance_map_of(cells)
    window = (slice(0, 160), slice(0, 160))
    cache: dict = {}
    searches = []
    search = paths.astar_path

    def counted(*args, **kwargs):
        searches.append(args[2:4])
        return search(*args, **kwargs)

    monkeypatch.setattr(paths, "astar_path", counted)
    assert plan_legs(clr, frame, window, start, goal, NEEDS, search_cache=cache) is None
    assert len(searches) == 1
    other_goal, other_start = frame.centre_of(60, 120), frame.centre_of(100, 40)
    assert plan_legs(clr, frame, window, start, other_goal, NEEDS, search_cache=cache) is None
    assert plan_legs(clr, frame, window, other_start, goal, NEEDS, search_cache=cache) is None
    assert len(searches) == 1  # refused without a search
    near = frame.centre_of(60, 60)  # in the start's part: searched, and found
    assert plan_legs(clr, frame, window, start, near, NEEDS, search_cache=cache) is not None
    assert len(searches) == 2


def test_a_first_leg_is_never_one_the_mover_would_skip():
    # the mover skips a leg shorter than 5 cm and drives the next one from where the robot
    # stands; a first leg to the neighbouring cell was such a leg, and the next one was not
    # clear from the robot's own cell: every move from there ended "no safe straight drive
    # after turning" without moving, and the episode stalled at 90.3 % (gen-building-900000
    # from another start, reference agent). The map: 6 m x 6 m of that episode's, round the
    # robot, as it was then.
    import cv2

    png = Path(__file__).parent / "data" / "first_leg_gen-building-900000.png"
    cells = np.ascontiguousarray(cv2.imread(str(png), cv2.IMREAD_UNCHANGED)[::-1])
    frame = GridFrame(*cells.shape, 0.05, 0.0, 0.0)
    clr = clearance_map_of(cells)
    start, heading = (1.513537308449708, 3.0003822359399734), -0.32187279978371275
    window = (slice(0, cells.shape[0]), slice(0, cells.shape[1]))
    route = plan_legs(clr, frame, window, start, (3.32, 4.43), NEEDS, start_heading_rad=heading)
    assert route is not None and len(route) > 2
    assert math.dist(route[0], route[1]) >= 0.05  # the mover drives it


def test_the_route_search_step_costs_are_numpys_float32_values():
    # the one-pass kernel gives the float32 values of NumPy's formula, bit for bit (so the
    # routes are those the formula gave)
    from reflex_gym.motion.paths import _narrow_cost

    rng = np.random.default_rng(0)
    clearance = rng.uniform(0.0, 1.0, (300, 257)).astype(np.float32)
    clearance[0, :5] = (0.25, 0.37, 0.0, 1.0, 0.31)
    turn_m, drive_m = 0.37, 0.25
    span = max(turn_m - drive_m, 1e-6)
    narrow = np.clip((turn_m - clearance) / span, 0.0, 1.0)
    for penalty in (4.0, 24.0):
        want = (1.0 + penalty * narrow).astype(np.float32)
        got = _narrow_cost(clearance, turn_m, span, penalty)
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))
