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
from collections.abc import Callable
from dataclasses import dataclass

import numba
import numpy as np

from .geometry import Pose2D, wrap_angle
from .robot import RobotParameters

__all__ = ["Move", "plan_turn"]


@dataclass(frozen=True)
class Move:
    """One primitive: steering ``-1`` (right lock), ``0`` (centre) or ``+1`` (left lock),
    ``direction`` +1 forward / -1 backward, ``length_m`` driven by the front axle."""

    steer: int
    direction: int
    length_m: float


def _outline(params: RobotParameters) -> np.ndarray:
    hl, hw = params.length_m / 2, params.width_m / 2
    xs = np.linspace(-hl, hl, 5)
    ys = np.linspace(-hw, hw, 4)
    pts = [(x, -hw) for x in xs] + [(x, hw) for x in xs]
    pts += [(-hl, y) for y in ys[1:-1]] + [(hl, y) for y in ys[1:-1]]
    return np.array(pts)


def _move_samples(params: RobotParameters, move: Move, n: int = 10) -> np.ndarray:
    """(n, 3) robot-frame poses ``[x, y, heading]`` along a move (the base's kinematics)."""
    phi = move.steer * params.max_steer_rad
    out = np.empty((n, 3))
    for k in range(1, n + 1):
        d = move.direction * move.length_m * k / n
        omega = d * math.tan(phi) / params.wheelbase_m
        vy = -omega * params.wheelbase_m / 2
        if abs(omega) < 1e-12:
            out[k - 1] = (d, vy, 0.0)
        else:
            sx, cx = math.sin(omega) / omega, (1 - math.cos(omega)) / omega
            out[k - 1] = (sx * d - cx * vy, cx * d + sx * vy, omega)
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


def plan_turn(
    clearance: np.ndarray,
    origin_xy: tuple[float, float],
    resolution_m: float,
    params: RobotParameters,
    start: Pose2D,
    heading_error: Callable[[Pose2D], float],
    *,
    tolerance_rad: float = math.radians(2.0),
    margin_m: float = 0.03,
    step_m: float = 0.15,
    current_steer: int = 0,
    max_nodes: int = 3000,
) -> list[Move] | None:
    """Moves that bring ``heading_error(pose)`` (absolute, radians) within ``tolerance_rad``.

    ``clearance`` is the map's clearance grid (rows growing with y) with cell (0, 0) at
    ``origin_xy``. Returns ``[]`` when already facing, ``None`` when no sequence fits within
    ``max_nodes`` expansions; an outline point must have clearance above ``margin_m`` (so
    never on an occupied or unknown cell). The start pose itself is not checked. The
    last move is cut where the heading enters the tolerance.
    """
    if heading_error(start) <= tolerance_rad:
        return []
    moves = [Move(s, d, step_m) for s in (1, -1, 0) for d in (1, -1)]
    n_samples = 10
    samples = {m: _move_samples(params, m, n_samples) for m in moves}
    outline = _outline(params)
    ox, oy = origin_xy
    steer_cost = (
        params.lock_to_lock_s / 2 * params.drive_speed_m_s
    )  # metres-equivalent per half lock
    r_min = params.min_turn_radius_m

    def sweep(pose: Pose2D, move: Move) -> tuple[int, np.ndarray]:
        """How many samples of the move fit (0..n), and the (n, 3) sample poses (world)."""
        out = np.empty((n_samples, 3))
        fit = _sweep_kernel(
            pose.x_m,
            pose.y_m,
            pose.heading_rad,
            samples[move],
            outline,
            clearance,
            ox,
            oy,
            resolution_m,
            margin_m,
            out,
        )
        return fit, out

    def key(p: Pose2D, steer: int) -> tuple[int, int, int, int]:
        return (
            round(p.x_m / 0.05),
            round(p.y_m / 0.05),
            round(math.degrees(p.heading_rad) / 5.0),
            steer,
        )

    counter = 0
    # entries: (f, g, tie, pose, steer, plan, is_goal); a goal is returned when it is popped,
    # so the plan is the cheapest found, not the first to touch the tolerance
    frontier: list = [(heading_error(start) * r_min, 0.0, counter, start, current_steer, [], False)]
    seen: dict[tuple[int, int, int, int], float] = {}
    expanded = 0
    while frontier and expanded < max_nodes:
        _, cost, _, pose, steer, plan, is_goal = heapq.heappop(frontier)
        if is_goal:
            return plan
        k = key(pose, steer)
        if seen.get(k, math.inf) <= cost:
            continue
        seen[k] = cost
        expanded += 1
        for m in moves:
            fit, poses = sweep(pose, m)
            base_cost = (
                cost + (0.05 if m.direction < 0 else 0.0) + abs(m.steer - steer) * steer_cost
            )
            for i in range(fit):
                q = Pose2D(float(poses[i, 0]), float(poses[i, 1]), float(wrap_angle(poses[i, 2])))
                if heading_error(q) <= tolerance_rad:
                    length = m.length_m * (i + 1) / n_samples
                    counter += 1
                    heapq.heappush(
                        frontier,
                        (
                            base_cost + length,
                            base_cost + length,
                            counter,
                            q,
                            m.steer,
                            [*plan, Move(m.steer, m.direction, length)],
                            True,
                        ),
                    )
                    break
            else:
                if fit < n_samples:
                    continue
                end = Pose2D(
                    float(poses[-1, 0]), float(poses[-1, 1]), float(wrap_angle(poses[-1, 2]))
                )
                c = base_cost + m.length_m
                counter += 1
                heapq.heappush(
                    frontier,
                    (c + heading_error(end) * r_min, c, counter, end, m.steer, [*plan, m], False),
                )
    return None


def facing_error(
    goal_heading: float | None, face: tuple[float, float] | None
) -> Callable[[Pose2D], float]:
    """``heading_error`` for a fixed heading or for facing a point."""
    if face is None:
        return lambda p: abs(float(wrap_angle(goal_heading - p.heading_rad)))
    return lambda p: abs(
        float(wrap_angle(math.atan2(face[1] - p.y_m, face[0] - p.x_m) - p.heading_rad))
    )
