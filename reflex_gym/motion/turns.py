"""Turning a car that cannot turn on the spot: a small search over short motion primitives.

The thesis robot steers its rear wheels between two limit switches, so its reliable steering
states are full left lock, full right lock and centre. To face a new direction it drives a
K-turn: short moves (15 cm) at full lock or straight, forward or backward. This module finds
such a sequence by A* over ``(x, y, heading)`` (5 cm, 5 degree bins), with every move's swept
body outline checked against a clearance map (distance to the nearest occupied or unknown
cell), so the plan fits the known free space. Cost: distance driven, plus the steering
motor's time when the steering changes (converted to metres at the cruising speed), plus a
little for reversing. Heuristic: the heading still to turn times the minimum turning radius.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numba
import numpy as np

from reflex_gym.geometry import Pose2D, wrap_angle
from reflex_gym.mapping.grid_search import strip_clear
from reflex_gym.robot import RobotParameters, SpaceNeeds, body_displacement, body_outline

__all__ = ["FacingGoal", "Move", "facing_error", "moves_fit", "plan_partial_turn", "plan_turn"]


@dataclass(frozen=True)
class Move:
    """One primitive: steering ``-1`` (right lock), ``0`` (centre) or ``+1`` (left lock),
    ``direction`` +1 forward / -1 backward, ``length_m`` driven by the front axle."""

    steer: int
    direction: int
    length_m: float


def _move_samples(params: RobotParameters, move: Move, n: int = 10) -> np.ndarray:
    """(n, 3) robot-frame poses ``[x, y, heading]`` along a move (the base's kinematics)."""
    phi = move.steer * params.max_steer_rad
    out = np.empty((n, 3))
    for k in range(1, n + 1):
        d = move.direction * move.length_m * k / n
        out[k - 1] = body_displacement(params, d, phi, 1.0)  # d metres driven
    return out


@numba.njit(cache=True, nogil=True)
def _sweep_kernel(x, y, th, rel, outline, clearance, ox, oy, res, margin, out):
    """Fill ``out`` with the world poses of ``rel`` from (x, y, th); return how many fit (every
    outline point on a cell whose clearance exceeds ``margin``)."""
    h, w = clearance.shape
    c0, s0 = math.cos(th), math.sin(th)
    for k in range(rel.shape[0]):
        wx = x + c0 * rel[k, 0] - s0 * rel[k, 1]
        wy = y + s0 * rel[k, 0] + c0 * rel[k, 1]
        wt = th + rel[k, 2]
        out[k, 0] = wx
        out[k, 1] = wy
        out[k, 2] = wt
        ct, st = math.cos(wt), math.sin(wt)
        for j in range(outline.shape[0]):
            px = wx + ct * outline[j, 0] - st * outline[j, 1]
            py = wy + st * outline[j, 0] + ct * outline[j, 1]
            ix = int(math.floor((px - ox) / res))
            iy = int(math.floor((py - oy) / res))
            if ix < 0 or iy < 0 or ix >= w or iy >= h or not clearance[iy, ix] > margin:
                return k
    return rel.shape[0]


@numba.njit(cache=True, nogil=True)
def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@numba.njit(cache=True, nogil=True)
def _heading_error(mode, goal, fx, fy, x, y, th):
    if mode == 0:
        return abs(_wrap(goal - th))
    e = abs(_wrap(math.atan2(fy - y, fx - x) - th))
    if mode == 2:  # facing the point, or backing towards it
        return min(e, math.pi - e)
    return e


@numba.njit(cache=True, nogil=True)
def _turn_search(
    clearance,
    ox,
    oy,
    res,
    outline,
    samples,
    move_steer,
    move_dir,
    step_m,
    sx,
    sy,
    sth,
    steer0,
    mode,
    goal,
    fx,
    fy,
    tol,
    margin,
    steer_cost,
    r_min,
    max_nodes,
    then_x,
    then_y,
    strip_front,
    strip_half,
    strip_need,
    strip_k1,
    strip_k2,
    strip_free,
    partial,
):
    """A* over (x, y, heading, steering) with the moves' swept outlines checked.

    With ``then_x >= 0`` (a cell column) a pose counts as the goal only where the straight
    drive from its cell to cell ``(then_y, then_x)`` keeps its strip clear
    (:func:`~reflex_gym.mapping.grid_search.strip_clear` with the ``strip_*`` arguments):
    the turn ends where the next leg can start.

    With ``partial``, when no pose within the tolerance is found, the plan ends at the pose
    found with the least heading error (a move that fits only part of its length counts up
    to its last fitting sample), when that is less than the start's.

    Returns ``(n_moves, moves, complete)``: ``moves[k] = (steer, direction, length_m)`` in
    driving order, ``n_moves = -1`` when no plan was found within ``max_nodes`` expansions;
    ``complete`` is False for a partial plan."""
    n_samples = samples.shape[1]
    cap = max_nodes * samples.shape[0] + 2
    node_x = np.empty(cap)
    node_y = np.empty(cap)
    node_th = np.empty(cap)
    node_g = np.empty(cap)
    node_steer = np.empty(cap, np.int64)
    node_parent = np.empty(cap, np.int64)
    node_move = np.empty(cap, np.int64)
    node_len = np.empty(cap)
    node_goal = np.zeros(cap, np.bool_)
    node_x[0], node_y[0], node_th[0], node_g[0] = sx, sy, sth, 0.0
    node_steer[0], node_parent[0], node_move[0], node_len[0] = steer0, -1, -1, 0.0
    n_nodes = 1
    heap = [(_heading_error(mode, goal, fx, fy, sx, sy, sth) * r_min, 0)]
    seen = dict()
    seen[np.int64(-1)] = 0.0
    out = np.empty((n_samples, 3))
    expanded = 0
    found = -1
    best = 0
    best_err = _heading_error(mode, goal, fx, fy, sx, sy, sth)
    while len(heap) > 0 and expanded < max_nodes:
        _, i = heapq.heappop(heap)
        if node_goal[i]:
            found = i
            break
        x, y, th, g, steer = node_x[i], node_y[i], node_th[i], node_g[i], node_steer[i]
        kx = np.int64(round(x / 0.05)) + 100000
        ky = np.int64(round(y / 0.05)) + 100000
        kt = np.int64(round(math.degrees(th) / 5.0)) + 40
        k = ((kx * 200003 + ky) * 80 + kt) * 3 + (steer + 1)
        if k in seen and seen[k] <= g:
            continue
        seen[k] = g
        expanded += 1
        for m in range(samples.shape[0]):
            fit = _sweep_kernel(x, y, th, samples[m], outline, clearance, ox, oy, res, margin, out)
            base = g + abs(move_steer[m] - steer) * steer_cost
            if move_dir[m] < 0:
                base += 0.05
            reached = False
            for j in range(fit):
                if _heading_error(mode, goal, fx, fy, out[j, 0], out[j, 1], out[j, 2]) <= tol:
                    if then_x >= 0:
                        cx = int(math.floor((out[j, 0] - ox) / res))
                        cy = int(math.floor((out[j, 1] - oy) / res))
                        if not strip_clear(
                            clearance, cx, cy, then_x, then_y, strip_front, strip_half,
                            strip_need, strip_k1, strip_k2, res, strip_free,
                        ):  # fmt: skip
                            continue
                    length = step_m * (j + 1) / n_samples
                    c = base + length
                    node_x[n_nodes], node_y[n_nodes] = out[j, 0], out[j, 1]
                    node_th[n_nodes], node_g[n_nodes] = _wrap(out[j, 2]), c
                    node_steer[n_nodes], node_parent[n_nodes] = move_steer[m], i
                    node_move[n_nodes], node_len[n_nodes] = m, length
                    node_goal[n_nodes] = True
                    heapq.heappush(heap, (c, n_nodes))
                    n_nodes += 1
                    reached = True
                    break
            if reached:
                continue
            if fit < n_samples:
                if partial and fit > 0:
                    e = _heading_error(
                        mode, goal, fx, fy, out[fit - 1, 0], out[fit - 1, 1], out[fit - 1, 2]
                    )
                    if e < best_err - 1e-9:
                        # a dead end, kept only as the end of a partial plan
                        node_x[n_nodes], node_y[n_nodes] = out[fit - 1, 0], out[fit - 1, 1]
                        node_th[n_nodes] = _wrap(out[fit - 1, 2])
                        node_g[n_nodes] = base + step_m * fit / n_samples
                        node_steer[n_nodes], node_parent[n_nodes] = move_steer[m], i
                        node_move[n_nodes], node_len[n_nodes] = m, step_m * fit / n_samples
                        best, best_err = n_nodes, e
                        n_nodes += 1
                continue
            ex, ey, et = out[n_samples - 1, 0], out[n_samples - 1, 1], _wrap(out[n_samples - 1, 2])
            c = base + step_m
            node_x[n_nodes], node_y[n_nodes], node_th[n_nodes], node_g[n_nodes] = ex, ey, et, c
            node_steer[n_nodes], node_parent[n_nodes] = move_steer[m], i
            node_move[n_nodes], node_len[n_nodes] = m, step_m
            e = _heading_error(mode, goal, fx, fy, ex, ey, et)
            if e < best_err - 1e-9:
                best, best_err = n_nodes, e
            heapq.heappush(heap, (c + e * r_min, n_nodes))
            n_nodes += 1
    plan = np.empty((0, 3))
    complete = found >= 0
    if not complete:
        if not partial or best == 0:
            return -1, plan, False
        found = best
    count = 0
    j = found
    while node_parent[j] >= 0:
        count += 1
        j = node_parent[j]
    plan = np.empty((count, 3))
    j = found
    for q in range(count - 1, -1, -1):
        m = node_move[j]
        plan[q, 0], plan[q, 1], plan[q, 2] = move_steer[m], move_dir[m], node_len[j]
        j = node_parent[j]
    return count, plan, complete


def _strip_arguments(then_drive_to, needs, then_front, origin_xy, resolution_m) -> tuple:
    """The ``then_*`` / ``strip_*`` arguments of :func:`_turn_search`."""
    if then_drive_to is None or needs is None:
        return (-1, -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    tx = int(math.floor((then_drive_to[0] - origin_xy[0]) / resolution_m))
    ty = int(math.floor((then_drive_to[1] - origin_xy[1]) / resolution_m))
    return (
        tx,
        ty,
        needs.front_clear_m / resolution_m if then_front else 0.0,
        needs.drive_m / resolution_m,
        float(needs.drive_m),
        float(needs.drift_per_m),
        float(needs.drift_per_m2),
        needs.body_radius_m / resolution_m,
    )


@dataclass(frozen=True)
class FacingGoal:
    """What a turn must achieve: a heading (``heading_rad``) or facing a point (``face_xy``),
    both in the frame of the poses it is applied to; with ``either_end`` the point may also
    lie straight behind (the robot then backs towards it). Calling it gives the absolute
    heading error of a pose, radians."""

    heading_rad: float | None = None
    face_xy: tuple[float, float] | None = None
    either_end: bool = False

    def __post_init__(self) -> None:
        if (self.heading_rad is None) == (self.face_xy is None):
            raise ValueError("give exactly one of heading_rad and face_xy")
        vals = (self.heading_rad,) if self.face_xy is None else tuple(self.face_xy)
        if not all(math.isfinite(v) for v in vals):
            raise ValueError(f"turn goal must be finite, got {vals}")

    def __call__(self, pose: Pose2D) -> float:
        if self.face_xy is None:
            return abs(float(wrap_angle(self.heading_rad - pose.heading_rad)))
        fx, fy = self.face_xy
        e = abs(float(wrap_angle(math.atan2(fy - pose.y_m, fx - pose.x_m) - pose.heading_rad)))
        return min(e, math.pi - e) if self.either_end else e

    def backing(self, pose: Pose2D) -> bool:
        """With ``either_end``: is the point behind ``pose`` (closer to straight behind than
        to straight ahead)?"""
        if self.face_xy is None or not self.either_end:
            return False
        fx, fy = self.face_xy
        e = abs(float(wrap_angle(math.atan2(fy - pose.y_m, fx - pose.x_m) - pose.heading_rad)))
        return e > math.pi / 2


def facing_error(
    goal_heading: float | None, face: tuple[float, float] | None, either_end: bool = False
) -> FacingGoal:
    """The turn goal for a fixed heading, for facing a point, or (``either_end``) for facing
    it or backing towards it."""
    return FacingGoal(
        goal_heading, None if face is None else (float(face[0]), float(face[1])), either_end
    )


_MOVES = tuple(Move(s, d, 0.0) for s in (1, -1, 0) for d in (1, -1))


def plan_turn(
    clearance: np.ndarray,
    origin_xy: tuple[float, float],
    resolution_m: float,
    params: RobotParameters,
    start: Pose2D,
    goal: FacingGoal,
    *,
    tolerance_rad: float = math.radians(2.0),
    margin_m: float = 0.03,
    step_m: float = 0.15,
    current_steer: int = 0,
    max_nodes: int = 3000,
    then_drive_to: tuple[float, float] | None = None,
    needs: SpaceNeeds | None = None,
    then_front: bool = False,
) -> list[Move] | None:
    """Moves that bring the heading error ``goal(pose)`` within ``tolerance_rad``.

    With ``then_drive_to`` (a map-frame point) and ``needs``, the turn must end where the
    straight drive to that point keeps the strip the body sweeps clear (the rules of
    :func:`~reflex_gym.mapping.grid_search.strip_is_clear`; ``then_front``: with the body's
    front beyond the point), so the next leg can start where the turn ends.

    ``clearance`` is the map's clearance grid (rows growing with y, metres) with cell (0, 0)
    at ``origin_xy``. Returns ``[]`` when already facing, ``None`` when no sequence fits within
    ``max_nodes`` expansions; an outline point must have clearance above ``margin_m`` (so
    never on an occupied or unknown cell). The start pose itself is not checked. The last
    move is cut where the heading enters the tolerance. The whole search runs in numba.
    """
    if goal(start) <= tolerance_rad:
        return []
    moves, complete = _search(
        clearance, origin_xy, resolution_m, params, start, goal, tolerance_rad, margin_m,
        step_m, current_steer, max_nodes,
        _strip_arguments(then_drive_to, needs, then_front, origin_xy, resolution_m), False,
    )  # fmt: skip
    return moves if complete else None


def plan_partial_turn(
    clearance: np.ndarray,
    origin_xy: tuple[float, float],
    resolution_m: float,
    params: RobotParameters,
    start: Pose2D,
    goal: FacingGoal,
    *,
    min_gain_rad: float = math.radians(10.0),
    tolerance_rad: float = math.radians(2.0),
    margin_m: float = 0.03,
    step_m: float = 0.15,
    current_steer: int = 0,
    max_nodes: int = 12000,
) -> list[Move] | None:
    """Moves that turn the robot as far towards ``goal`` as the known free space allows,
    when no whole turn fits (:func:`plan_turn`'s search and rules, ending at the pose it
    found with the least heading error): a robot that starts facing a wall, its scanner
    blind behind it, turns part of the way, and its scans then show the space a whole turn
    needs. ``None`` when the best pose found reduces the heading error by less than
    ``min_gain_rad``; a plan that reaches the tolerance is returned as it is (the
    :func:`plan_turn` of the same arguments)."""
    e0 = goal(start)
    if e0 <= tolerance_rad:
        return []
    moves, _ = _search(
        clearance, origin_xy, resolution_m, params, start, goal, tolerance_rad, margin_m,
        step_m, current_steer, max_nodes, _strip_arguments(None, None, False, origin_xy, 1.0),
        True,
    )  # fmt: skip
    if moves is None:
        return None
    end = _end_pose(params, start, moves)
    if e0 - goal(end) < min_gain_rad:
        return None
    return moves


def _end_pose(params: RobotParameters, start: Pose2D, moves: list[Move]) -> Pose2D:
    """Where ``moves`` driven exactly from ``start`` end (map frame)."""
    pose = start
    for m in moves:
        d = m.direction * m.length_m
        pose = pose.compose(
            Pose2D(*body_displacement(params, d, m.steer * params.max_steer_rad, 1.0))
        )
    return pose


def _search(
    clearance: np.ndarray,
    origin_xy: tuple[float, float],
    resolution_m: float,
    params: RobotParameters,
    start: Pose2D,
    goal: FacingGoal,
    tolerance_rad: float,
    margin_m: float,
    step_m: float,
    current_steer: int,
    max_nodes: int,
    strip_arguments: tuple,
    partial: bool,
) -> tuple[list[Move] | None, bool]:
    """``(moves, complete)`` of :func:`_turn_search` (``None`` when it found none)."""
    n_samples = 10
    samples = np.stack(
        [_move_samples(params, Move(m.steer, m.direction, step_m), n_samples) for m in _MOVES]
    )
    steers = np.array([m.steer for m in _MOVES], np.int64)
    dirs = np.array([m.direction for m in _MOVES], np.int64)
    mode = 0 if goal.face_xy is None else (2 if goal.either_end else 1)
    fx, fy = goal.face_xy if mode else (0.0, 0.0)
    n, moves, complete = _turn_search(
        np.ascontiguousarray(clearance, dtype=np.float32),
        float(origin_xy[0]),
        float(origin_xy[1]),
        float(resolution_m),
        body_outline(params),
        samples,
        steers,
        dirs,
        float(step_m),
        start.x_m,
        start.y_m,
        start.heading_rad,
        int(current_steer),
        mode,
        float(goal.heading_rad or 0.0),
        float(fx),
        float(fy),
        float(tolerance_rad),
        float(margin_m),
        # metres-equivalent per half lock of steering-motor time
        params.lock_to_lock_s / 2 * params.drive_speed_m_s,
        params.min_turn_radius_m,
        int(max_nodes),
        *strip_arguments,
        bool(partial),
    )
    if n < 0:
        return None, False
    return [Move(int(s), int(d), float(length)) for s, d, length in moves], bool(complete)


def moves_fit(
    clearance: np.ndarray,
    origin_xy: tuple[float, float],
    resolution_m: float,
    params: RobotParameters,
    start: Pose2D,
    moves: list[Move],
    margin_m: float,
) -> bool:
    """Do ``moves``, driven from ``start`` (map frame), keep every outline point of the
    body on cells whose clearance exceeds ``margin_m`` (the test :func:`plan_turn` applies,
    10 samples per move)? The mover asks before each move of a K-turn: driven moves end a
    few centimetres from where the plan put them, and the rest of the plan is checked from
    where the robot is."""
    clr = np.ascontiguousarray(clearance, dtype=np.float32)
    outline = body_outline(params)
    x, y, th = start.x_m, start.y_m, start.heading_rad
    for move in moves:
        rel = _move_samples(params, move, 10)
        out = np.empty_like(rel)
        fitted = _sweep_kernel(
            x,
            y,
            th,
            rel,
            outline,
            clr,
            float(origin_xy[0]),
            float(origin_xy[1]),
            float(resolution_m),
            float(margin_m),
            out,
        )
        if fitted < rel.shape[0]:
            return False
        x, y, th = out[-1]
    return True
