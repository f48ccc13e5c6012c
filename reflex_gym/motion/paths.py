"""Paths a rear-steered car can drive: straight legs between places where it can turn.

The robot system turns only at stops (a K-turn) and otherwise drives straight, so a path is a
chain of straight legs whose waypoints are places where the robot can turn
(:class:`~reflex_gym.robot.SpaceNeeds`: room for a K-turn, or for a small one where the path
bends by less than 30 degrees), and each leg keeps the strip the body sweeps clear (half its
width, the margin and the drift accumulated so far). A door the body fits through straight is passable; the robot turns
before it, drives through, and turns after it.

Search: 8-connected A* (:func:`reflex_gym.mapping.grid_search.weighted_search`) over the
cells the body's strip fits through, on the known part of the map, with steps into cells
where the robot could not turn costing up to 5 times more (so paths keep to open space,
cross narrow passages where they must, and run down their middle). Then the legs: from each
waypoint, the farthest later cell of the path that the robot can drive to straight and turn
at (or the goal), preferring legs of at most ``max_leg_m``; when no leg leads on from a
waypoint, the next farthest before it (depth first, a bounded number of strip checks: the
way through a chicane bends where the robot cannot turn, and stopping a little earlier
lets it nudge through). When no chain of legs drives the path, the narrow place it failed
at (the cells without room to turn round the narrowest point after the last waypoint) is
closed and the search runs again, up to :data:`ROUTE_REPAIRS` times: the shortest way
through two narrow passages may be the one that cannot be driven.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import cv2
import numba
import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.clearance import clearance_from_cells, clearance_map
from reflex_gym.mapping.grid_search import SearchWorkspace, astar_path, strip_clear, strip_is_clear
from reflex_gym.mapping.occupancy import OccupancyGrid, known_window
from reflex_gym.robot import SpaceNeeds

if TYPE_CHECKING:
    from reflex_gym.mapping.reachability import Reachability

__all__ = ["DriveCheck", "can_drive", "plan_legs", "plan_path"]

#: the longest leg drawn when no shorter one works, metres
_HARD_MAX_LEG_M = 8.0
#: how many strips the legs of one path may check, backing up included (the first chain
#: tried, farthest waypoints first, takes a few dozen)
_LEG_CHECKS = 3000


@numba.njit(cache=True)
def _legs_kernel(
    py: np.ndarray,
    px: np.ndarray,
    clearance: np.ndarray,
    turn_clr: float,
    half_width: float,
    half_length: float,
    nudge_rad: float,
    sway: float,
    need0: float,
    k1: float,
    k2: float,
    res: float,
    front_cells: float,
    max_leg_cells: float,
    hard_max_cells: float,
    start_free_cells: float,
    max_checks: int,
) -> tuple[np.ndarray, int]:
    """Indices into the path ``(py, px)`` of the waypoints (module docstring), and -1; when
    no chain of legs drives the path, an empty array and the farthest waypoint no leg
    leads on from. A waypoint needs ``turn_clr`` of clearance, or less where
    the path bends there by at most ``nudge_rad`` (its direction a metre on against the
    leg's): what the rectangle reaches across its way while turning, plus ``sway``
    (:meth:`reflex_gym.robot.SpaceNeeds.nudge_need_m`). On the first leg the cells within
    ``start_free_cells`` of the start need only be passable (the robot stands there), and
    it ends two cells or more from the start (or at the goal): the mover skips a leg shorter
    than 5 cm and would drive the next one from the start.

    From each waypoint the farthest later cell that works is taken first; when no leg leads
    on from a waypoint, the search backs up and takes the next farthest before it (depth
    first; a waypoint found to lead nowhere is not tried again: what follows it does not
    depend on how the robot got there), up to ``max_checks`` strip checks in all."""
    n = py.shape[0]
    look = max(int(1.0 / res), 1)
    node = np.empty(n, dtype=np.int64)  # the chain of waypoints so far
    phase = np.empty(n, dtype=np.int64)  # per waypoint: 0 legs up to max_leg_cells, 1 longer
    cursor = np.empty(n, dtype=np.int64)  # per waypoint: the next candidate to try
    dead = np.zeros(n, dtype=np.bool_)
    node[0] = 0
    phase[0] = 0
    cursor[0] = n - 1
    depth = 0
    checks = 0
    farthest = 0
    while depth >= 0:
        i = node[depth]
        found = -1
        while phase[depth] < 2 and found < 0:
            limit = max_leg_cells if phase[depth] == 0 else hard_max_cells
            j = cursor[depth]
            while j > i:
                if dead[j]:
                    j -= 1
                    continue
                d = math.hypot(py[j] - py[i], px[j] - px[i])
                last = j == n - 1
                if i == 0 and d < 2.0 and not last:
                    # a first leg to a neighbouring cell is within the mover's 5 cm of where
                    # the robot stands: it would skip it and drive the next leg from there
                    j -= 1
                    continue
                c = clearance[py[j], px[j]]
                roomy = c >= turn_clr
                fits = last or roomy
                if not fits and c >= need0 and d > 0.0:
                    k = min(j + look, n - 1)
                    e = math.hypot(py[k] - py[j], px[k] - px[j])
                    if e > 0.0:
                        dot = (py[j] - py[i]) * (py[k] - py[j]) + (px[j] - px[i]) * (px[k] - px[j])
                        a = math.acos(max(-1.0, min(1.0, dot / (d * e))))
                        if a <= nudge_rad:
                            t = min(a, math.atan2(half_length, half_width))
                            reach = half_width * math.cos(t) + half_length * math.sin(t)
                            fits = c >= min(reach + sway, turn_clr)
                if d <= limit and fits:
                    # the body's front beyond the goal, unless it could turn there
                    ext = front_cells if last and not roomy else 0.0
                    free0 = start_free_cells if i == 0 else 0.0
                    checks += 1
                    if strip_clear(
                        clearance,
                        px[i],
                        py[i],
                        px[j],
                        py[j],
                        ext,
                        need0 / res,
                        need0,
                        k1,
                        k2,
                        res,
                        free0,
                    ):
                        found = j
                        j -= 1
                        break
                    if checks >= max_checks:
                        return np.empty(0, dtype=np.int64), farthest
                j -= 1
            cursor[depth] = j
            if found < 0:
                phase[depth] += 1
                cursor[depth] = n - 1
        if found < 0:
            # no leg leads on from here: back up to the waypoint before it
            dead[i] = True
            farthest = max(farthest, i)
            depth -= 1
            continue
        if found == n - 1:
            out = np.empty(depth + 2, dtype=np.int64)
            out[: depth + 1] = node[: depth + 1]
            out[depth + 1] = found
            return out, -1
        depth += 1
        node[depth] = found
        phase[depth] = 0
        cursor[depth] = n - 1
    return np.empty(0, dtype=np.int64), farthest


def plan_path(
    grid: OccupancyGrid,
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    needs: SpaceNeeds,
    *,
    clearance: np.ndarray | None = None,
    allowed: np.ndarray | None = None,
    max_leg_m: float = 2.0,
    start_heading_rad: float | None = None,
) -> list[tuple[float, float]] | None:
    """Waypoints (map frame, metres) from ``start_xy`` to ``goal_xy`` (module docstring), or
    ``None`` when the robot cannot drive there. ``start_heading_rad``: see
    :func:`plan_legs`.

    ``clearance`` reuses the grid's :func:`~reflex_gym.mapping.clearance.clearance_map`;
    ``allowed`` replaces the mask of cells the search may cross (by default those the
    body's strip fits through), for example with the cells under the robot added: it stands
    where it stands, even closer to a wall than the margins. Legs longer than ``max_leg_m``
    are drawn only where no shorter one works.
    """
    clr = clearance_map(grid) if clearance is None else clearance
    return plan_legs(
        clr,
        grid.frame,
        grid.known_window(margin_cells=0),
        start_xy,
        goal_xy,
        needs,
        allowed=allowed,
        max_leg_m=max_leg_m,
        start_heading_rad=start_heading_rad,
    )


def plan_legs(
    clearance: np.ndarray,
    frame: GridFrame,
    window: tuple[slice, slice],
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    needs: SpaceNeeds,
    *,
    allowed: np.ndarray | None = None,
    max_leg_m: float = 2.0,
    start_heading_rad: float | None = None,
    search_cache: dict | None = None,
) -> list[tuple[float, float]] | None:
    """:func:`plan_path` on a bare clearance map (metres, cells at ``frame``), searching the
    ``window`` of known cells (and the start and goal). When the shortest route cannot be
    driven (it bends where the robot cannot turn), a route that keeps to open space more
    strongly is tried. With ``start_heading_rad`` (the robot's heading), a robot in a spot
    too tight for the first turn may first drive straight ahead or back along its heading
    (up to :data:`ESCAPE_M`, no turn needed) to where it can turn: the route then begins
    with that leg. ``search_cache``: a dict kept by a caller that plans many routes on the
    same clearance map and needs (:class:`DriveCheck`): the search's cost arrays are made
    once there."""
    route = _plan_legs_from(
        clearance, frame, window, start_xy, goal_xy, needs, allowed, max_leg_m, search_cache
    )
    if route is not None or start_heading_rad is None:
        return route
    return plan_escape(
        clearance,
        frame,
        window,
        start_xy,
        goal_xy,
        needs,
        start_heading_rad,
        allowed=allowed,
        max_leg_m=max_leg_m,
        search_cache=search_cache,
    )


def plan_escape(
    clearance: np.ndarray,
    frame: GridFrame,
    window: tuple[slice, slice],
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    needs: SpaceNeeds,
    heading_rad: float,
    *,
    allowed: np.ndarray | None = None,
    max_leg_m: float = 2.0,
    search_cache: dict | None = None,
) -> list[tuple[float, float]] | None:
    """A route that leaves ``start_xy`` straight ahead or back along ``heading_rad`` to the
    nearest of the :func:`escape_points` from which :func:`plan_legs` (without escape)
    reaches ``goal_xy``: ``[start, escape point, ...]``, or ``None``. What
    :func:`plan_legs` falls back to, and what the mover drives when the first turn of a
    move finds no room."""
    for xy in escape_points(clearance, frame, start_xy, heading_rad, needs):
        rest = _plan_legs_from(
            clearance, frame, window, xy, goal_xy, needs, allowed, max_leg_m, search_cache
        )
        if rest is not None:
            return [(float(start_xy[0]), float(start_xy[1])), *rest]
    return None


#: the extra cost of a step into a cell where the robot could not turn, at its narrowest
#: (times the step's length): the route planned first, then one keeping to open space more
_NARROW_PENALTIES = (4.0, 24.0)


@numba.njit(cache=True, nogil=True)
def _narrow_cost(clearance: np.ndarray, turn_m: float, span_m: float, penalty: float) -> np.ndarray:
    """(h, w) float32 step cost of each cell: ``1 + penalty * narrow``, where ``narrow`` is
    ``(turn_m - clearance) / span_m`` clipped to [0, 1] (0 where the robot can turn, 1 at
    the drive clearance), every operation in float32 as NumPy does it on the float32
    clearance, in one pass (NumPy's five temporaries of a 40 m map cost 8 ms)."""
    h, w = clearance.shape
    out = np.empty((h, w), np.float32)
    t = np.float32(turn_m)
    s = np.float32(span_m)
    p = np.float32(penalty)
    zero = np.float32(0.0)
    one = np.float32(1.0)
    for y in range(h):
        for x in range(w):
            v = (t - clearance[y, x]) / s
            if v < zero:
                v = zero
            elif v > one:
                v = one
            out[y, x] = one + p * v
    return out


#: how far a robot in a tight spot may drive straight along its heading to turn, m
ESCAPE_M = 1.5


def escape_points(
    clearance: np.ndarray,
    frame: GridFrame,
    start_xy: tuple[float, float],
    heading_rad: float,
    needs: SpaceNeeds,
) -> list[tuple[float, float]]:
    """Points straight ahead of and behind the robot (every 0.25 m up to :data:`ESCAPE_M`,
    nearest first) where it can turn and which it reaches without turning: the strip to
    them is clear (:func:`~reflex_gym.mapping.grid_search.strip_is_clear`)."""
    out = []
    s = frame.cell_of(*start_xy)
    c, sn = math.cos(heading_rad), math.sin(heading_rad)
    for d in np.arange(0.25, ESCAPE_M + 1e-9, 0.25):
        for sign in (1.0, -1.0):
            xy = (start_xy[0] + sign * d * c, start_xy[1] + sign * d * sn)
            t = frame.cell_of(*xy)
            if not frame.contains(*t) or clearance[t] < needs.turn_m:
                continue
            if strip_is_clear(
                clearance,
                s,
                t,
                needs,
                frame.resolution_m,
                front=False,  # it can turn there: the body's front needs no extra room
                start_free_m=needs.body_radius_m,
            ):
                out.append((float(xy[0]), float(xy[1])))
    return out


def _plan_legs_from(
    clearance: np.ndarray,
    frame: GridFrame,
    window: tuple[slice, slice],
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    needs: SpaceNeeds,
    allowed: np.ndarray | None,
    max_leg_m: float,
    search_cache: dict | None = None,
) -> list[tuple[float, float]] | None:
    """:func:`plan_legs` without the escape: A* with the narrow-cell penalty, then legs."""
    clr = clearance
    s = frame.cell_of(*start_xy)
    t = frame.cell_of(*goal_xy)
    if not frame.contains(*t) or not frame.contains(*s):
        return None
    if (clr[t] < needs.drive_m) if allowed is None else not allowed[t]:
        return None
    rows, cols = window
    r0, c0 = min(rows.start, s[0], t[0]), min(cols.start, s[1], t[1])
    r1, c1 = max(rows.stop - 1, s[0], t[0]), max(cols.stop - 1, s[1], t[1])
    key = (r0, r1, c0, c1)
    cache = search_cache if allowed is None and search_cache is not None else {}
    if key not in cache:
        sub_clr = np.ascontiguousarray(clr[r0 : r1 + 1, c0 : c1 + 1], dtype=np.float32)
        box = (slice(r0, r1 + 1), slice(c0, c1 + 1))
        sub_ok = clr[box] >= needs.drive_m if allowed is None else allowed[box]
        # steps into cells where the robot could not turn cost up to 1 + penalty times more
        # (the second, stronger one made only when the first route cannot be driven)
        costs: dict[float, np.ndarray] = {}
        # the 8-connected parts of the crossable cells, labelled once a search found no way
        # (it visited every cell of the start's part): a goal in none of the start's parts
        # has none either, which the next searches would find out the same slow way
        parts: dict[str, np.ndarray] = {}
        work = SearchWorkspace.shared(sub_ok.shape)
        cache[key] = (sub_ok, sub_clr, costs, work, parts)
    base_ok, sub_clr, costs, workspace, parts = cache[key]
    start_l, goal_l = (s[0] - r0, s[1] - c0), (t[0] - r0, t[1] - c0)
    if "labels" in parts and not _may_connect(parts["labels"], start_l, goal_l):
        return None
    sub_ok = base_ok.copy()
    sub_ok[start_l] = True
    res = frame.resolution_m
    sw = sub_ok.shape[1]

    def legs_of(py: np.ndarray, px: np.ndarray) -> tuple[list[tuple[float, float]] | None, int]:
        legs, stuck = _legs_kernel(
            py,
            px,
            sub_clr,
            needs.turn_m,
            needs.half_width_m,
            needs.front_m,
            needs.nudge_rad,
            needs.nudge_sway_m,
            needs.drive_m,
            needs.drift_per_m,
            needs.drift_per_m2,
            res,
            needs.front_clear_m / res,
            max_leg_m / res,
            max(_HARD_MAX_LEG_M, max_leg_m) / res,
            # the first leg may start closer to a wall than the strip: the robot stands there
            needs.body_radius_m / res,
            _LEG_CHECKS,
        )
        if not len(legs):
            return None, int(stuck)
        pts = [frame.centre_of(int(py[k]) + r0, int(px[k]) + c0) for k in legs]
        pts[0] = (float(start_xy[0]), float(start_xy[1]))
        pts[-1] = (float(goal_xy[0]), float(goal_xy[1]))
        return [(float(x), float(y)) for x, y in pts], -1

    for penalty in _NARROW_PENALTIES:
        if penalty not in costs:
            span = max(needs.turn_m - needs.drive_m, 1e-6)
            costs[penalty] = _narrow_cost(sub_clr, needs.turn_m, span, penalty)
        cost = costs[penalty]
        ok = sub_ok
        for repair in range(ROUTE_REPAIRS + 1):
            flat = astar_path(ok, cost, start_l, goal_l, workspace)
            if len(flat) == 0:
                if repair == 0:
                    if "labels" not in parts:
                        parts["labels"] = _parts_of(base_ok)
                    return None  # no way at all
                break  # none round the places closed so far: the next penalty
            flat = flat[::-1]
            py, px = (flat // sw).astype(np.int64), (flat % sw).astype(np.int64)
            route, stuck = legs_of(py, px)
            if route is not None:
                return route
            if repair == ROUTE_REPAIRS:
                break
            # the shortest way leads through a place the robot cannot drive (a chicane, a
            # bend too tight to turn in): close it and search round it
            ok = ok.copy() if ok is sub_ok else ok
            if not _close_narrow_place(ok, sub_clr, py, px, stuck, needs, res, start_l, goal_l):
                break
            if not _may_connect(_parts_of(ok), start_l, goal_l):
                break  # no way round it
    return None


def _parts_of(ok: np.ndarray) -> np.ndarray:
    """(H, W) int32 labels of the 8-connected parts of ``ok`` (0: not crossable)."""
    return cv2.connectedComponents(ok.view(np.uint8), connectivity=8)[1]


def _may_connect(parts: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """Whether ``goal`` lies in an 8-connected part (``parts``: labels, 0 not crossable) of
    ``start``'s cell or of a crossable neighbour of it (the robot's own cell need not be
    crossable). A search without corner cutting connects no more: False means no path."""
    g = parts[goal]
    if g == 0:
        return False
    h, w = parts.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            y, x = start[0] + dy, start[1] + dx
            if 0 <= y < h and 0 <= x < w and parts[y, x] == g:
                return True
    return False


#: how many times a route through a place the robot cannot drive is searched again with
#: that place closed (:func:`_close_narrow_place`), per narrow-cell penalty
ROUTE_REPAIRS = 3
#: how far round the narrowest cell after a stuck waypoint the narrow cells are closed, m
_CLOSE_RADIUS_M = 1.0


def _close_narrow_place(
    ok: np.ndarray,
    clearance: np.ndarray,
    py: np.ndarray,
    px: np.ndarray,
    stuck: int,
    needs: SpaceNeeds,
    res: float,
    start: tuple[int, int],
    goal: tuple[int, int],
) -> bool:
    """Close (in ``ok``, in place) the narrow place a path cannot be driven through: from
    path index ``stuck`` on, the cell of least clearance within the longest leg
    (:data:`_HARD_MAX_LEG_M`), and every cell without room to turn connected to it within
    :data:`_CLOSE_RADIUS_M`, except those within a body radius of ``start`` and ``goal``
    (the robot may stand in a narrow spot). Cells are local to ``ok``. False when there is
    nothing to close (the path stays where the robot could turn)."""
    n = len(py)
    end = min(n, stuck + 1 + int(math.ceil(_HARD_MAX_LEG_M / res * 1.5)))
    if stuck < 0 or stuck + 1 >= end:
        return False
    seg = clearance[py[stuck + 1 : end], px[stuck + 1 : end]]
    k = int(np.argmin(seg))
    if seg[k] >= needs.turn_m:
        return False
    cy, cx = int(py[stuck + 1 + k]), int(px[stuck + 1 + k])
    r = int(math.ceil(_CLOSE_RADIUS_M / res))
    h, w = ok.shape
    y0, y1, x0, x1 = max(cy - r, 0), min(cy + r + 1, h), max(cx - r, 0), min(cx + r + 1, w)
    narrow = ((clearance[y0:y1, x0:x1] < needs.turn_m) & ok[y0:y1, x0:x1]).astype(np.uint8)
    _, labels = cv2.connectedComponents(narrow, connectivity=8)
    place = labels == labels[cy - y0, cx - x0]
    yy, xx = np.mgrid[y0:y1, x0:x1]
    keep_r2 = (needs.body_radius_m / res + 1.0) ** 2
    for sy, sx in (start, goal):
        place &= (yy - sy) ** 2 + (xx - sx) ** 2 > keep_r2
    if not place.any():
        return False
    ok[y0:y1, x0:x1] &= ~place
    return True


def can_drive(
    clearance: np.ndarray,
    frame: GridFrame,
    window: tuple[slice, slice],
    start_xy: tuple[float, float],
    goal_xy: tuple[float, float],
    needs: SpaceNeeds,
    start_heading_rad: float | None = None,
    search_cache: dict | None = None,
) -> bool:
    """Would the robot system get from ``start_xy`` to ``goal_xy``: a straight drive (the
    rules :meth:`reflex_gym.motion.mover.Mover.segment_is_safe` applies) or
    :func:`plan_legs` (with its escape from a tight spot when ``start_heading_rad`` is
    given)? For the agents and the env, on the observed map. ``search_cache``: see
    :func:`plan_legs`."""
    s, t = frame.cell_of(*start_xy), frame.cell_of(*goal_xy)
    if not (frame.contains(*s) and frame.contains(*t)) or clearance[t] < needs.drive_m:
        return False
    roomy = clearance[t] >= needs.turn_m
    if strip_is_clear(
        clearance,
        s,
        t,
        needs,
        frame.resolution_m,
        front=not roomy,
        start_free_m=needs.body_radius_m,
    ):
        return True
    return (
        plan_legs(
            clearance,
            frame,
            window,
            start_xy,
            goal_xy,
            needs,
            start_heading_rad=start_heading_rad,
            search_cache=search_cache,
        )
        is not None
    )


class DriveCheck:
    """:func:`can_drive` from one place on one map, for many targets: the clearance map is
    computed once (on the known part of ``cells``, a map in the three values at ``frame``)
    and the answers are remembered. A target with room to turn that no route reaches with
    ``needs`` is checked again with ``needs.tight()`` (2 cm kept): the mover drives such a
    move with those (:meth:`reflex_gym.motion.mover.Mover.move_to`).

    Args:
        cells: (H, W) uint8 map, row 0 the lowest y.
        frame: where the cells lie in the map frame.
        start_xy: where the robot stands, map frame, metres.
        needs: the room the robot needs.
        heading_rad: the robot's heading (map frame), if known: a robot in a tight spot may
            then leave it straight ahead or back (:func:`plan_legs`).
        came_from: where the robot stood before its last moves (map frame, newest first): a
            target no route leads to from ``start_xy`` counts when one leads there from one of
            these, with room to turn (the robot drives back the way it came:
            :meth:`reflex_gym.motion.mover.Mover.retrace_route`).
    """

    def __init__(
        self,
        cells: np.ndarray,
        frame: GridFrame,
        start_xy: tuple[float, float],
        needs: SpaceNeeds,
        heading_rad: float | None = None,
        came_from: Sequence[tuple[float, float]] = (),
    ) -> None:
        # on the known part of the map and 3 unknown cells round it, in a frame of its own:
        # the answers are those on the whole map (outside, the clearance is 0 there)
        rows, cols = known_window(cells, margin_cells=3)
        crop_frame = frame.window(rows, cols)
        self._setup(cells[rows, cols], crop_frame, start_xy, needs, heading_rad, came_from)

    @classmethod
    def from_reachability(
        cls,
        reach: Reachability,
        needs: SpaceNeeds,
        heading_rad: float | None = None,
        came_from: Sequence[tuple[float, float]] = (),
    ) -> DriveCheck:
        """The check from where ``reach``'s robot stands on ``reach``'s map: the answers of
        ``DriveCheck(cells, frame, reach.robot_xy, needs, heading_rad, came_from)`` on the
        map it was made from, with its clearance (the same, computed once) instead of a
        second one."""
        check = cls.__new__(cls)
        check._setup(
            reach.cells,
            reach.frame.window(reach.rows, reach.cols),
            reach.robot_xy,
            needs,
            heading_rad,
            came_from,
            clearance=reach.clearance_m,
        )
        return check

    def with_came_from(self, came_from: Sequence[tuple[float, float]]) -> DriveCheck:
        """This check, also counting targets reached from ``came_from`` (see the class):
        it shares this one's clearance, search caches and answers from ``start_xy``, so a
        target already found unreachable from there is not searched for again."""
        other = copy.copy(self)
        other.came_from = [(float(x), float(y)) for x, y in came_from]
        other._answers = {}
        return other

    def _setup(
        self,
        crop: np.ndarray,
        crop_frame: GridFrame,
        start_xy: tuple[float, float],
        needs: SpaceNeeds,
        heading_rad: float | None,
        came_from: Sequence[tuple[float, float]],
        clearance: np.ndarray | None = None,
    ) -> None:
        self.start_xy = (float(start_xy[0]), float(start_xy[1]))
        self.heading_rad = None if heading_rad is None else float(heading_rad)
        self.needs = needs
        self.frame = crop_frame
        self.window = known_window(crop, 0)
        self.clearance = (
            clearance_from_cells(crop, crop_frame.resolution_m, (slice(None), slice(None)))
            if clearance is None
            else clearance
        )
        self.came_from = [(float(x), float(y)) for x, y in came_from]
        self._answers: dict[tuple[int, int], bool] = {}
        # from start_xy alone (shared with the checks with_came_from makes)
        self._from_start: dict[tuple[int, int], bool] = {}
        # the searches' cost arrays do not depend on where a route starts: one cache serves
        # start_xy, the escape points and the came_from points
        self._search_cache: dict = {}
        self._tight_cache: dict = {}
        # a goal with room to turn that no route serves with the usual margin is checked
        # again with the tight needs (the mover drives such a move with them: Mover.move_to)
        self._tight: SpaceNeeds | None = needs.tight()

    def __call__(self, xy: tuple[float, float]) -> bool:
        """Can the robot drive to ``xy`` (map frame, metres)?"""
        key = self.frame.cell_of(*xy)
        if key not in self._answers:
            ok = self._from_start.get(key)
            if ok is None:
                ok = self._from_start[key] = self._drive_from_start(xy, key)
            for p in self.came_from if not ok else ():
                pc = self.frame.cell_of(*p)
                if self.frame.contains(*pc) and self.clearance[pc] >= self.needs.turn_m:
                    ok = self._can_drive(p, xy, self.needs, None, self._search_cache)
                    if ok:
                        break
            self._answers[key] = ok
        return self._answers[key]

    def _drive_from_start(self, xy: tuple[float, float], key: tuple[int, int]) -> bool:
        """:func:`can_drive` from ``start_xy`` with the usual needs or, for a goal with room
        to turn, the tight ones. The answer is either; the tight needs are asked first when
        they apply, since a route with the usual margin that fails fails slowly (every
        escape point is searched from, twice, before the tight needs are asked: up to 90 ms
        on a 40 m floor) while the tight route is usually found at once."""
        tight_applies = (
            self._tight is not None
            and self.frame.contains(*key)
            and self.clearance[key] >= self.needs.turn_m
        )
        if tight_applies and self._can_drive(
            self.start_xy, xy, self._tight, self.heading_rad, self._tight_cache
        ):
            return True
        return self._can_drive(self.start_xy, xy, self.needs, self.heading_rad, self._search_cache)

    def _can_drive(
        self,
        start_xy: tuple[float, float],
        xy: tuple[float, float],
        needs: SpaceNeeds,
        heading_rad: float | None,
        search_cache: dict,
    ) -> bool:
        """:func:`can_drive` on this check's clearance map and known window."""
        return can_drive(
            self.clearance, self.frame, self.window, start_xy, xy, needs, heading_rad, search_cache
        )
