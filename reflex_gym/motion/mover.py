"""The mover: how the robot goes to a point the thesis's way (thesis 3.5.2.1, 3.5.2.4).

Moving to a target: turn to face it (the car cannot turn on the spot: a K-turn of short
full-lock moves found by a search whose swept body outline stays in the known free space,
:mod:`reflex_gym.motion.turns`), home the steering, stop 5 s while the map updates, drive
straight, stop 5 s while the map updates. Targets a straight drive cannot reach safely
(occupied or unknown space within the robot's half width of the segment, plus the drift the
heading tolerance and the homing residual allow) get a path over the known free space
inflated by the robot's radius (:mod:`reflex_gym.motion.paths`), driven leg by leg. With
none, the way back: the robot drives back along its last moves (:attr:`Mover.recent_routes`,
up to :data:`RETRACE_MOVES`) to the nearest of their stops with room to turn from which a
route leads on (:meth:`Mover.retrace_route`: a pocket whose way in obstacles seen on arrival
narrowed below what a planned drive needs is left the way the robot came); with neither the
move ends without moving, with the reason. A collision marks the unknown cells round the
body occupied (:meth:`~reflex_gym.motion.sensing.SensingClock.mark_contact`: what it touched
stood where the scanner had not looked). The look-around at the start: home, drive 1 m
ahead, turn 90 degrees clockwise, stop.

The mover commands the backend's base and reads its odometry; time passes, and scans are
taken, localized and mapped, through the :class:`~reflex_gym.motion.sensing.SensingClock`:

* full fidelity: every 40 ms tick is scanned and localized; while driving every second scan
  is mapped;
* fast fidelity: the clock advances a whole stretch at once (in chunks of 0.4 s, so the swept
  footprint is marked free), and one scan is mapped at the end of each stretch driven.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from reflex_gym.backend import Base, Odometry
from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.clearance import with_free_disk
from reflex_gym.mapping.grid_search import exact_strip_is_clear, strip_is_clear, strip_occupied
from reflex_gym.mapping.occupancy import FREE, OCCUPIED
from reflex_gym.motion.paths import plan_escape, plan_path
from reflex_gym.motion.sensing import SensingClock
from reflex_gym.motion.turns import (
    FacingGoal,
    Move,
    facing_error,
    moves_fit,
    plan_partial_turn,
    plan_turn,
)
from reflex_gym.robot import HEADING_TOLERANCE_RAD, RETRACE_MARGIN_M, SpaceNeeds, body_outline
from reflex_gym.scan import S300_SCAN_PERIOD_S

__all__ = ["MoveReport", "Mover"]

_HEADING_TOLERANCE_RAD = HEADING_TOLERANCE_RAD
#: a target this close to the robot is where it stands: the step is a stay, metres
_STAY_M = 0.05
#: how many of its last moves the robot may drive back along to leave a place from which no
#: route leads on (obstacles it saw on arrival narrowed the way in below what it plans with)
RETRACE_MOVES = 8
#: the longest leg the robot backs along (it cannot see behind), metres
_MAX_REVERSE_M = 2.0
#: how far along its heading a robot that cannot turn where it stands may drive straight
#: to where a K-turn fits (:meth:`Mover._nudge_route`), metres; negative: backwards
_NUDGES_M = (0.1, -0.1, 0.2, -0.2, 0.3, -0.3, 0.5, -0.5)
#: a drive stops for an obstacle this close to the body's side of its way, metres
_BLOCKED_MARGIN_M = 0.02
#: the rest of a K-turn is planned again when, from where the robot is, its outline would
#: come closer than this (or than the plan's own margin, if smaller) to an obstacle or
#: unknown space, metres
_DRIFT_MARGIN_M = 0.01
#: how often one turn is planned again for drift (beyond its ``max_plans``)
_MAX_DRIFT_REPLANS = 3
#: K-turns kept for the way back (:attr:`Mover.turn_records`): more than the stops of
#: :data:`RETRACE_MOVES` moves can hold
_TURN_RECORDS_KEPT = 64
#: a K-turn driven back keeps its outline on cells with more clearance than this, metres: it
#: sweeps what the body swept (marked free as it went), so only a cell marked since stops it
_TURN_BACK_MARGIN_M = 0.0


def _never_within(pose: Pose2D) -> float:
    """A heading error that never ends a move early: a K-turn driven back drives each of
    its moves whole."""
    return math.inf


@dataclass(frozen=True)
class TurnRecord:
    """A K-turn that moved the robot from one stop of a move to the next, map frame.

    Attributes:
        start, end: the robot's pose where it began and where it ended.
        moves: the moves as driven (front-axle lengths), in order.
    """

    start: Pose2D
    end: Pose2D
    moves: tuple[Move, ...]


#: partial turns (:func:`~reflex_gym.motion.turns.plan_partial_turn`) a turn may drive, each
#: followed by a scan, before it gives up
_MAX_PARTIAL_TURNS = 6
#: the least a partial turn must turn towards its goal, radians
_PARTIAL_TURN_MIN_RAD = math.radians(10.0)
#: the scan a robot takes after a partial turn (it stands this long while the map updates), s
_PARTIAL_TURN_LOOK_S = 4 * S300_SCAN_PERIOD_S


@dataclass
class MoveReport:
    """What one move did.

    Attributes:
        reached: the robot drove to within ``goal_tolerance_m`` of the target (a step where
            it stood there already is a stay, not reached).
        reason: why the move ended ("reached", "stay: ...", "no path ...", "collision", ...).
        path_length_m: distance the robot centre travelled (truth).
        duration_s: simulated time the move took.
        collisions: contacts with walls or obstacles during the move.
        waypoints: the legs driven (map frame).
    """

    reached: bool
    reason: str
    path_length_m: float = 0.0
    duration_s: float = 0.0
    collisions: int = 0
    waypoints: list[tuple[float, float]] = field(default_factory=list)


class Mover:
    """Turns, homes, drives and plans the robot's moves (module docstring).

    Args:
        sensing: the sensing clock (time, pose estimate, map).
        base: the base commands.
        odometry: the base's odometry (contacts, commands in effect, distance).
        stop_s: the thesis's stops, seconds.
        map_while_moving: also map while driving and mark the swept footprint free. The
            thesis maps during its stops only; without this, the 270 degree scanner never
            sees the space behind the robot, and K-turns, which reverse, find no room.
    """

    def __init__(
        self,
        sensing: SensingClock,
        base: Base,
        odometry: Odometry,
        *,
        stop_s: float = 5.0,
        map_while_moving: bool = True,
    ) -> None:
        self.sensing = sensing
        self.base = base
        self.odometry = odometry
        self.params = sensing.params
        #: the room the robot needs to drive and to turn (one model for every check)
        self.needs = SpaceNeeds.of(self.params)
        self.stop_s = stop_s
        self.map_while_moving = map_while_moving
        self._ticks_moving = 0
        #: the last moves' stops (map frame, metres): where each began, where each leg
        #: ended; oldest first (:meth:`retrace_route`)
        self.recent_routes: deque[list[tuple[float, float]]] = deque(maxlen=RETRACE_MOVES)
        self._normal_needs = self.needs
        self._retracing: list[tuple[float, float]] = []
        #: the K-turns that moved the robot between two stops of :attr:`recent_routes`:
        #: ``(stop it began at, stop it ended at)`` -> :class:`TurnRecord` (the way back
        #: drives such a stretch as the turn's moves in reverse, not as a straight line)
        self.turn_records: dict[tuple[tuple[float, float], tuple[float, float]], TurnRecord] = {}
        # the K-turn moves driven since the last stop (front-axle lengths as driven)
        self._moves_since_stop: list[Move] = []
        self._pose_at_stop: Pose2D | None = None
        # a straight drive since the last stop: the stretch to the next is no K-turn alone
        self._drove_since_stop = False

    def stop_and_map(self, duration_s: float, map_update: bool = True) -> None:
        """Stop the drive and stand for ``duration_s`` (the thesis's stops) while the map
        updates (:meth:`SensingClock.hold`)."""
        self.base.set_drive(0.0)
        self.sensing.hold(duration_s, map_update)

    def _run(self, until, max_s: float, remaining=None, look_ahead: bool = False) -> bool:
        """Tick while moving until ``until()`` is true; False on timeout or collision.

        In fast fidelity, ``remaining()`` (seconds left, from the kinematics) lets the base
        advance in chunks of at most 0.4 s (12 cm at cruising speed, a quarter of the body's
        length, so the swept footprint can be marked free) instead of tick by tick, with
        ``until()`` asked between chunks; with ``look_ahead`` (a straight drive) a scan is
        mapped after every chunk, so an obstacle the map did not show stops the drive.
        """
        start_c = self.odometry.collisions
        t_end = self.sensing.time_s + max_s
        fast = self.sensing.fidelity == "fast" and remaining is not None
        moved = False
        while not until():
            if self.sensing.time_s >= t_end or self.odometry.collisions > start_c:
                return False
            if fast:
                left = min(remaining(), t_end - self.sensing.time_s)
                n = max(1, math.ceil(left / S300_SCAN_PERIOD_S - 1e-9))
                self.sensing.advance(min(10, n) * S300_SCAN_PERIOD_S)
                driving = self.odometry.drive_command != 0.0
                if self.map_while_moving and driving:
                    self.sensing.clear_footprint()
                    if look_ahead and n > 10:  # more to drive: look where it goes
                        self.sensing.map(self.sensing.scan())
                moved = moved or driving
            else:
                # full fidelity: every scan is localized; while driving every second one is
                # mapped (12.5 Hz, 2.4 cm apart at cruising speed, finer than a cell)
                driving = self.odometry.drive_command != 0.0
                self._ticks_moving += driving
                self.sensing.tick(
                    scan=self.sensing.fidelity == "full",
                    map_update=self.map_while_moving and driving and self._ticks_moving % 2 == 1,
                )
        if fast and moved and self.map_while_moving:
            self.sensing.map(self.sensing.scan())  # fast fidelity: a scan where it stopped
        # a collision in the last chunk ends the move too (its time runs out all the same)
        return self.odometry.collisions == start_c

    # -- steering -------------------------------------------------------------------------------
    def home(self) -> None:
        """Home the steering to the centre mark (time passes while the motor runs)."""
        self.base.set_drive(0.0)
        self.base.home_steering()
        rate = self.params.steer_rate_rad_s
        self._run(
            lambda: not self.base.status().homing,
            5.0,
            remaining=lambda: abs(self.odometry.steer_angle_rad) / rate,
        )

    def steer_to_lock(self, direction: int) -> None:
        self.base.set_drive(0.0)
        self.base.set_steer(direction)
        st = (
            (lambda: self.base.status().left_limit)
            if direction > 0
            else (lambda: self.base.status().right_limit)
        )
        p = self.params
        self._run(
            st,
            5.0,
            remaining=lambda: (
                abs(direction * p.max_steer_rad - self.odometry.steer_angle_rad)
                / p.steer_rate_rad_s
            ),
        )

    # -- safety -----------------------------------------------------------------------------------
    def outline_clearance(self, pose: Pose2D) -> float:
        """Smallest clearance at the body's outline at ``pose`` (map frame), metres."""
        pts = pose.transform_points(body_outline(self.params))
        clr = self.sensing.clearance()
        iy, ix = self.sensing.grid.frame.cells_of(pts)
        ok = (ix >= 0) & (ix < clr.shape[1]) & (iy >= 0) & (iy < clr.shape[0])
        return float(clr[iy[ok], ix[ok]].min()) if ok.all() else 0.0

    def turn_to(
        self,
        heading_rad: float | None = None,
        *,
        face: tuple[float, float] | None = None,
        max_plans: int = 3,
        either_end: bool = False,
        then_drive: bool = False,
        then_stop: bool = True,
        partial: bool = False,
    ) -> str:
        """Turn until the heading is within 2 degrees of ``heading_rad``, or of the direction
        to the point ``face`` (with ``either_end``: or of the direction away from it, to back
        towards it). With ``then_drive`` the turn should end where the straight drive to
        ``face`` is safe (:meth:`segment_is_safe`, ``then_stop`` its ``stop_at_b``); a turn
        that cannot is the fallback.

        The car cannot turn on the spot: :func:`reflex_gym.motion.turns.plan_turn` finds a K-turn
        of short full-lock or straight moves whose swept body outline stays in the known free
        space; the moves are driven (the steering set by its limit switches or homed), and the
        turn is re-planned from the reached pose up to ``max_plans`` times. Before each move
        the rest of the plan is checked from where the robot is (:func:`moves_fit`: timed
        moves end off the plan); when it would bring the outline closer to an obstacle or
        unknown space than the plan's margin, the turn is planned again from there (up to 3
        more times).

        With ``partial``, when no whole turn fits the known free space, the robot turns as
        far towards the goal as it does fit (:func:`~reflex_gym.motion.turns.plan_partial_turn`:
        at least 10 degrees), scans, and plans again (up to 6 partial turns, not counted in
        ``max_plans``): the scanner is blind behind the robot, and a robot that stands facing
        a wall sees the space its turn needs only as it turns. Returns a reason.
        """
        p = self.params
        err = facing_error(heading_rad, face, either_end)
        plans, replans, partials = 0, 0, 0
        while plans < max_plans:
            plans += 1
            here = self.sensing.robot_pose_map()
            if err(here) <= _HEADING_TOLERANCE_RAD:
                return "turned"
            margin = min(0.03, max(self.outline_clearance(here) - 0.01, 0.0))
            st = self.base.status()
            steer = 1 if st.left_limit else (-1 if st.right_limit else 0)
            plan = None
            then = None
            if then_drive and face is not None:
                grid = self.sensing.grid
                cf = grid.cell_of(*face)
                roomy = (
                    grid.frame.contains(*cf) and self.sensing.clearance()[cf] >= self.needs.turn_m
                )
                then = (face, then_stop and not roomy)
            # where the next leg can start first; in a tight spot, a second search lets the
            # outline pass cells beside an obstacle (1 cm: the next cell out) and looks
            # further; then any end
            tries = [(margin, 3000), (min(margin, 0.01), 12000)]
            for leg_start in (True, False) if then is not None else (False,):
                for m, nodes in tries:
                    plan = plan_turn(
                        self.sensing.clearance(),
                        (self.sensing.grid.origin_x_m, self.sensing.grid.origin_y_m),
                        self.sensing.grid.resolution_m,
                        p,
                        here,
                        err,
                        tolerance_rad=_HEADING_TOLERANCE_RAD,
                        margin_m=m,
                        current_steer=steer,
                        max_nodes=nodes,
                        then_drive_to=then[0] if leg_start else None,
                        needs=self.needs,
                        then_front=bool(then[1]) if leg_start else False,
                    )
                    if plan is not None:
                        plan_margin = m
                        break
                if plan is not None:
                    break
            turned_part = False
            if plan is None and partial and partials < _MAX_PARTIAL_TURNS:
                plan_margin = min(margin, 0.01)
                plan = plan_partial_turn(
                    self.sensing.clearance(),
                    (self.sensing.grid.origin_x_m, self.sensing.grid.origin_y_m),
                    self.sensing.grid.resolution_m,
                    p,
                    here,
                    err,
                    min_gain_rad=_PARTIAL_TURN_MIN_RAD,
                    tolerance_rad=_HEADING_TOLERANCE_RAD,
                    margin_m=plan_margin,
                    current_steer=steer,
                )
                turned_part = plan is not None
            if plan is None:
                return "no room to turn"
            drifted = False
            for k, move in enumerate(plan):
                if k and not self._rest_fits(plan[k:], min(plan_margin, _DRIFT_MARGIN_M)):
                    # the moves driven so far ended off the plan: from here the rest would
                    # come closer to something than the plan allowed, so it is planned again
                    # from where the robot is
                    drifted = True
                    break
                ok = self._logged_move(move, err)
                if not ok:
                    if self.odometry.last_error == "collision":
                        self.sensing.mark_contact()
                        return "collision while turning"
                    return "turn timed out"
                if err(self.sensing.robot_pose_map()) <= _HEADING_TOLERANCE_RAD:
                    return "turned"
            if turned_part:
                # look: the scanner now sees part of what was behind it
                partials += 1
                plans -= 1
                self.stop_and_map(_PARTIAL_TURN_LOOK_S)
            elif drifted and replans < _MAX_DRIFT_REPLANS:
                replans += 1
                plans -= 1  # a plan cut short by drift does not count against max_plans
        return (
            "turned"
            if err(self.sensing.robot_pose_map()) <= _HEADING_TOLERANCE_RAD
            else "turn did not converge"
        )

    def _rest_fits(self, moves: list[Move], margin_m: float) -> bool:
        """Do the rest of a K-turn's ``moves``, driven from where the robot is now, keep the
        body's outline more than ``margin_m`` from obstacles and unknown space on the map as
        it is now (:func:`~reflex_gym.motion.turns.moves_fit`)?"""
        return self._rest_fits_from(self.sensing.robot_pose_map(), moves, margin_m)

    def _logged_move(self, move: Move, err: Callable[[Pose2D], float]) -> bool:
        """:meth:`_drive_move`, the move as driven kept for the way back (its front-axle
        length from the centre's path: at full lock the centre moves
        ``hypot(1, tan(lock) / 2)`` times as far)."""
        d0 = self.odometry.distance_m
        ok = self._drive_move(move, err)
        factor = math.hypot(1.0, math.tan(self.params.max_steer_rad) / 2.0) if move.steer else 1.0
        driven = (self.odometry.distance_m - d0) / factor
        if driven > 1e-4:
            self._moves_since_stop.append(Move(move.steer, move.direction, driven))
        return ok

    def _new_stop(self, stops: list[tuple[float, float]]) -> None:
        """Append where the robot stands to a move's ``stops``; when K-turn moves brought it
        there from the stop before, keep them (:attr:`turn_records`)."""
        now = self.sensing.robot_pose_map()
        xy = (now.x_m, now.y_m)
        if (
            self._moves_since_stop
            and not self._drove_since_stop
            and stops
            and self._pose_at_stop is not None
        ):
            self.turn_records[(stops[-1], xy)] = TurnRecord(
                self._pose_at_stop, now, tuple(self._moves_since_stop)
            )
            while len(self.turn_records) > _TURN_RECORDS_KEPT:
                self.turn_records.pop(next(iter(self.turn_records)))
        stops.append(xy)
        self._mark_stop()

    def _mark_stop(self) -> None:
        """Start logging K-turn moves afresh from where the robot stands."""
        self._moves_since_stop = []
        self._drove_since_stop = False
        self._pose_at_stop = self.sensing.robot_pose_map()

    def _turn_back(self, a: tuple[float, float], b: tuple[float, float]) -> list[Move] | None:
        """The moves that drive the way back from stop ``a`` to stop ``b`` when K-turn moves
        brought the robot from ``b`` to ``a``: those moves, each reversed (the same lock,
        the other direction, the same length), last first; ``None`` when no turn did."""
        rec = self.turn_records.get((b, a))
        if rec is None:
            return None
        return [Move(m.steer, -m.direction, m.length_m) for m in reversed(rec.moves)]

    def _turn_back_fits(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Did a K-turn bring the robot from ``b`` to ``a``, and do its moves, driven back
        from where it ended, keep the body's outline on passable cells of the map as it is
        now? (It is the space the body swept, marked free as it went: only what a scan
        marked since can stand there.)"""
        moves = self._turn_back(a, b)
        return moves is not None and self._rest_fits_from(
            self.turn_records[(b, a)].end, moves, _TURN_BACK_MARGIN_M
        )

    def _turn_back_to(self, here: tuple[float, float], b: tuple[float, float]) -> list[Move] | None:
        """:meth:`_turn_back` from where the robot stands, ``here``, to stop ``b``: the turn
        that ended at ``here`` exactly, else the first that ended within 5 cm of it (the way
        back arrives a little off its stops)."""
        undo = self._turn_back(here, b)
        if undo is None:
            near = next(
                (e for (a, e) in self.turn_records if a == b and math.dist(e, here) <= 0.05),
                None,
            )
            undo = None if near is None else self._turn_back(near, b)
        return undo

    def _rest_fits_from(self, start: Pose2D, moves: list[Move], margin_m: float) -> bool:
        """:func:`~reflex_gym.motion.turns.moves_fit` of ``moves`` from ``start``."""
        grid = self.sensing.grid
        return moves_fit(
            self.sensing.clearance(),
            (grid.origin_x_m, grid.origin_y_m),
            grid.resolution_m,
            self.params,
            start,
            moves,
            margin_m,
        )

    def _drive_turn_back(self, moves: list[Move]) -> str:
        """Drive a K-turn back (:meth:`_turn_back`), each move's rest checked from where the
        robot is before it is driven: ``"reached"``, ``"collision while driving back"``, or
        ``"drifted"`` (the rest would no longer fit: the caller goes on as after a turn)."""
        for k, move in enumerate(moves):
            if k and not self._rest_fits_from(
                self.sensing.robot_pose_map(), moves[k:], _TURN_BACK_MARGIN_M
            ):
                return "drifted"
            if not self._logged_move(move, _never_within):
                if self.odometry.last_error == "collision":
                    self.sensing.mark_contact()
                    return "collision while driving back"
                return "turn timed out"
        self.home()
        return "reached"

    def _drive_move(self, move: Move, err: FacingGoal) -> bool:
        """Drive one move of a K-turn: the steering to the move's lock (or homed), then the
        move's length, ending early once the heading is within half the tolerance of the
        goal. False on a collision or a timeout."""
        p = self.params
        if move.steer == 0:
            self.home()
        else:
            self.steer_to_lock(move.steer)
        v = p.drive_speed_m_s if move.direction > 0 else p.reverse_speed_m_s
        self.base.set_drive(move.direction * v / p.max_speed_m_s)
        t_end = self.sensing.time_s + move.length_m / v
        ok = self._run(
            lambda t=t_end: (
                self.sensing.time_s >= t - 1e-9
                or err(self.sensing.robot_pose_map()) <= _HEADING_TOLERANCE_RAD / 2
            ),
            move.length_m / v + 1.0,
            remaining=lambda t=t_end: t - self.sensing.time_s,
        )
        self.base.set_drive(0.0)
        return ok

    def _obstacle_ahead(self, r: Pose2D, xy: tuple[float, float]) -> bool:
        """Does the map show an occupied cell within half the body's width and 2 cm of the
        way still to drive from the robot at ``r`` (map frame) to where ``xy`` is abeam, or
        beyond it where the body's front reaches? The way is the line the robot drives, along
        its heading, not the line to ``xy``: a turn ends within its heading tolerance, so the
        robot passes ``xy`` beside it (8 cm after 2.35 m at 2 degrees), and a front corner
        that the line to ``xy`` kept clear hit a table (kinematic fidelity,
        gen-building-900012). Counted from the body's end on: the cells beside the body
        cannot be in its way (the robot stands there; a jamb drawn a cell too far in would
        stop it in a door)."""
        p = self.params
        grid = self.sensing.grid
        c, s = math.cos(r.heading_rad), math.sin(r.heading_rad)
        d = (xy[0] - r.x_m) * c + (xy[1] - r.y_m) * s  # to the abeam point
        if d <= 1e-9:
            return False
        end = (r.x_m + d * c, r.y_m + d * s)
        k = min(p.length_m / 2, d)
        a = (r.x_m + k * c, r.y_m + k * s)
        return strip_occupied(
            grid.cells,
            grid.frame,
            a,
            end,
            p.width_m / 2 + _BLOCKED_MARGIN_M,
            ahead_m=self.needs.front_m,
        )

    def drive_to(
        self, xy: tuple[float, float], tolerance_m: float = 0.03, backward: bool = False
    ) -> str:
        """Drive straight (steering homed) until the target is abeam; returns a reason.
        ``backward``: back towards it (the target behind the robot; the scanner does not see
        that way, so the way must be known free). The drive stops early ("obstacle ahead")
        when the map shows an occupied cell within half the body's width and 2 cm of the way
        still to drive, from the body's end on (or beyond the target's abeam point)."""
        p = self.params
        speed = p.reverse_speed_m_s if backward else p.drive_speed_m_s
        sign = -1.0 if backward else 1.0
        self.base.set_drive(sign * speed / p.max_speed_m_s)

        half_tick_m = speed * S300_SCAN_PERIOD_S / 2

        def along(r: Pose2D) -> float:
            """Distance still to go along the way of travel to the target's abeam point."""
            return sign * (
                (xy[0] - r.x_m) * math.cos(r.heading_rad)
                + (xy[1] - r.y_m) * math.sin(r.heading_rad)
            )

        def arrived() -> bool:
            r = self.sensing.robot_pose_map()
            return (
                along(r) <= half_tick_m or math.hypot(xy[0] - r.x_m, xy[1] - r.y_m) <= tolerance_m
            )

        def remaining() -> float:
            return (along(self.sensing.robot_pose_map()) - half_tick_m) / speed

        grid = self.sensing.grid
        checked = [-1]  # the grid version last checked for obstacles ahead

        def blocked() -> bool:
            """An obstacle the map has just shown lies in the strip still to drive."""
            if grid.version == checked[0]:
                return False
            checked[0] = grid.version
            return self._obstacle_ahead(self.sensing.robot_pose_map(), xy)

        stop = {"blocked": False}

        def done() -> bool:
            if arrived() or self.sensing.lost():
                return True
            stop["blocked"] = blocked()
            return stop["blocked"]

        r = self.sensing.robot_pose_map()
        dist = math.hypot(xy[0] - r.x_m, xy[1] - r.y_m)
        ok = self._run(
            done,
            max_s=dist / speed * 1.5 + 2.0,
            remaining=remaining,
            look_ahead=not backward,
        )
        self.base.set_drive(0.0)
        if self.sensing.lost():
            return "localization lost"
        if not ok:
            if self.odometry.last_error == "collision":
                self.sensing.mark_contact()  # what it touched, so the next plans avoid it
                return "collision while driving"
            return "drive timed out"
        if stop["blocked"]:
            return "obstacle ahead"
        return "reached"

    def segment_is_safe(
        self, a: tuple[float, float], b: tuple[float, float], stop_at_b: bool = True
    ) -> bool:
        """Can the robot drive straight from ``a`` to ``b`` (map frame)? Every cell on the way
        keeps the strip the body sweeps clear of occupied and unknown cells: half the width, a
        5 cm margin and the lateral drift the 2 degree heading tolerance and the homing
        residual allow after the distance driven so far
        (:class:`~reflex_gym.robot.SpaceNeeds`), the rules the planner draws legs by. With
        ``stop_at_b`` (the move's end) also the body's front beyond ``b``, unless it could
        turn there. Within the body's radius of ``a`` (where it stands) the cells need only be
        passable."""
        grid = self.sensing.grid
        clr = self.sensing.clearance()
        cb = grid.cell_of(*b)
        roomy = grid.frame.contains(*cb) and clr[cb] >= self.needs.turn_m
        return strip_is_clear(
            clr,
            grid.cell_of(*a),
            cb,
            self.needs,
            grid.resolution_m,
            front=stop_at_b and not roomy,
            start_free_m=self.needs.body_radius_m,
        )

    def _retrace_leg_is_safe(
        self, a: tuple[float, float], b: tuple[float, float], from_here: bool = False
    ) -> bool:
        """:meth:`segment_is_safe` for a stretch of the way back along a move the robot made
        (:meth:`retrace_route`): the tight needs with :data:`~reflex_gym.robot.RETRACE_MARGIN_M`
        (1 cm) kept, less the heading tolerance's drift. Along
        the line it came by the body's leading end at ``b`` lies where the body stood;
        ``from_here`` (the check after a turn before the stretch that moved the robot, from
        where it then stands): also that end beyond ``b`` where it cannot turn there, since
        the turn can move the robot off the line and the body then arrives at ``b`` at
        another angle (a retraced stretch driven from 0.2 m aside hit a wall with the body's
        corner)."""
        grid = self.sensing.grid
        clr = self.sensing.clearance()
        cb = grid.cell_of(*b)
        roomy = grid.frame.contains(*cb) and clr[cb] >= self._normal_needs.turn_m
        # the cells the segment itself passes through, not those of the line between the
        # centres of its end cells (up to half a cell aside: through a door the map shows a
        # cell narrower than it is, that was the jamb's cell, and the way back was refused)
        return exact_strip_is_clear(
            clr,
            grid.frame,
            a,
            b,
            self._normal_needs.tight(RETRACE_MARGIN_M).along_heading(),
            front=from_here and not roomy,
            start_free_m=self.needs.body_radius_m,
        )

    def free_around_robot(self, ok: np.ndarray) -> np.ndarray:
        """``ok`` with the free cells under the robot allowed: it stands there already, so a
        move may start closer to a wall than the margins (after a collision, say)."""
        r = self.sensing.robot_pose_map()
        rad = int(math.ceil(self.params.radius_m / self.sensing.grid.resolution_m))
        return with_free_disk(
            ok, self.sensing.grid.cells, self.sensing.grid.cell_of(r.x_m, r.y_m), rad
        )

    def _escape_route(self, target_xy: tuple[float, float]) -> list[tuple[float, float]] | None:
        """Legs to ``target_xy`` that begin straight ahead of or behind the robot (no turn
        needed) at the nearest point where it can turn and from which the rest of the way
        can be driven, over the cells it may cross from here (those under it included);
        ``None`` if there is no such point."""
        here = self.sensing.robot_pose_map()
        clr = self.sensing.clearance()
        grid = self.sensing.grid
        route = plan_escape(
            clr,
            grid.frame,
            grid.known_window(margin_cells=0),
            (here.x_m, here.y_m),
            target_xy,
            self.needs,
            here.heading_rad,
            allowed=self.free_around_robot(clr >= self.needs.drive_m),
        )
        return None if route is None else route[1:]

    def _nudge_route(self, target_xy: tuple[float, float]) -> list[tuple[float, float]] | None:
        """Legs to ``target_xy`` that begin with a short straight drive along the heading
        (ahead or back, :data:`_NUDGES_M`, nearest first) to a point from which a route
        leads on and a K-turn to its first leg fits (:func:`plan_turn` with 1 cm of margin,
        as :meth:`turn_to` tries last); ``None`` if there is none. Where the map narrowed
        round the robot after it arrived, no point along the heading may have the
        clearance of a place to turn (:func:`~reflex_gym.motion.paths.escape_points`),
        while a K-turn still fits a few centimetres on."""
        here = self.sensing.robot_pose_map()
        clr = self.sensing.clearance()
        grid = self.sensing.grid
        c, s = math.cos(here.heading_rad), math.sin(here.heading_rad)
        start = grid.cell_of(here.x_m, here.y_m)
        for d in sorted(_NUDGES_M, key=abs):
            xy = (here.x_m + d * c, here.y_m + d * s)
            cell = grid.cell_of(*xy)
            if not grid.frame.contains(*cell) or clr[cell] < self.needs.drive_m - 0.03:
                continue
            if not strip_is_clear(
                clr, start, cell, self.needs.tight().along_heading(), grid.resolution_m,
                front=True, start_free_m=self.needs.body_radius_m,
            ):  # fmt: skip
                continue
            path = plan_path(grid, xy, target_xy, self.needs, clearance=clr)
            if path is None or len(path) < 2:
                continue
            plan = plan_turn(
                clr,
                (grid.origin_x_m, grid.origin_y_m),
                grid.resolution_m,
                self.params,
                Pose2D(xy[0], xy[1], here.heading_rad),
                facing_error(None, tuple(path[1]), True),
                tolerance_rad=_HEADING_TOLERANCE_RAD,
                margin_m=0.01,
                current_steer=0,
                max_nodes=12000,
            )
            if plan is not None:
                return [(float(xy[0]), float(xy[1])), *(tuple(q) for q in path[1:])]
        return None

    def plan_from_here(self, target_xy: tuple[float, float]) -> list[tuple[float, float]] | None:
        """A path of straight legs between places to turn from the robot to ``target_xy``
        over the known free space (:func:`reflex_gym.motion.paths.plan_path`)."""
        here = self.sensing.robot_pose_map()
        allowed = self.free_around_robot(self.sensing.clearance() >= self.needs.drive_m)
        return plan_path(
            self.sensing.grid,
            (here.x_m, here.y_m),
            target_xy,
            self.needs,
            clearance=self.sensing.clearance(),
            allowed=allowed,
            start_heading_rad=here.heading_rad,
        )

    def initial_lookaround(self) -> MoveReport:
        """Thesis 3.5.2.1: home, forward 1 m, turn 90 degrees clockwise, update the map."""
        t0, d0, c0 = self.sensing.time_s, self.odometry.distance_m, self.odometry.collisions
        self.home()
        start = self.sensing.robot_pose_map()
        ahead = (start.x_m + math.cos(start.heading_rad), start.y_m + math.sin(start.heading_rad))
        reason = "look-around done"
        if self.segment_is_safe((start.x_m, start.y_m), ahead):
            r = self.drive_to(ahead)
            if r != "reached":
                reason = r
        else:
            reason = "no room to drive 1 m ahead"
        if not reason.startswith("collision"):
            # the turn still shows what lies beside and behind, even without the drive
            r = self.turn_to(start.heading_rad - math.pi / 2, partial=True)
            if r != "turned":
                reason = r if reason == "look-around done" else f"{reason}; {r}"
            self.home()
        self.stop_and_map(self.stop_s)
        return MoveReport(
            reason == "look-around done",
            reason,
            self.odometry.distance_m - d0,
            self.sensing.time_s - t0,
            self.odometry.collisions - c0,
        )

    def move_to(self, target_xy: tuple[float, float], goal_tolerance_m: float = 0.15) -> MoveReport:
        """Go to ``target_xy`` (map frame) the thesis's way; never raises for bad targets.
        When no route leads to a target with room to turn there, the move is planned and
        driven with :meth:`~reflex_gym.robot.SpaceNeeds.tight` needs (2 cm kept instead of
        5: chairs and table legs seen on arrival can narrow every way out of a corner or a
        room below the usual strip)."""
        normal = self.needs
        self._normal_needs = normal
        self._retracing = []
        try:
            return self._move_to(target_xy, goal_tolerance_m)
        finally:
            self.needs = normal  # _first_legs may have made them tight for this move
            self._retracing = []

    def _first_legs(
        self, here: Pose2D, target_xy: tuple[float, float]
    ) -> list[tuple[float, float]] | None:
        """The legs a move starts with: the straight drive, or the planned route; when
        neither exists and the target has room to turn, the same with the tight needs, which
        then stay for the whole move (:meth:`move_to`). ``None``: no way there."""
        xy = (here.x_m, here.y_m)
        if self.segment_is_safe(xy, target_xy):
            return [tuple(target_xy)]
        path = self.plan_from_here(target_xy)
        if path is None:
            grid = self.sensing.grid
            hc, tc = grid.cell_of(*xy), grid.cell_of(*target_xy)
            if not (grid.frame.contains(*hc) and self.sensing.clearance()[tc] >= self.needs.turn_m):
                return self._retraced_legs(target_xy)
            self.needs = self.needs.tight()
            if self.segment_is_safe(xy, target_xy):
                return [tuple(target_xy)]
            path = self.plan_from_here(target_xy)
            if path is None:
                self.needs = self._normal_needs
                return self._retraced_legs(target_xy)
        return None if path is None else [tuple(q) for q in path[1:]]

    def retrace_points(self) -> list[tuple[float, float]]:
        """The stops of the last moves back from where the robot stands, newest first, as
        long as each move ended where the next began: where :meth:`retrace_route` may drive
        back to (map frame, metres)."""
        here = self.sensing.robot_pose_map()
        end = (here.x_m, here.y_m)
        out: list[tuple[float, float]] = []
        for route in reversed(self.recent_routes):
            if math.dist(route[-1], end) > 0.15:
                break
            out.extend(reversed(route[:-1]))
            end = route[0]
        return out

    def drivable_retrace_points(self) -> list[tuple[float, float]]:
        """:meth:`retrace_points` up to the first stretch back that is no longer safe on the
        map as it is now (something seen since stands in the way, or it leaves the map):
        the stops the robot can still drive back to, newest first (map frame, metres), by
        :meth:`retrace_route`'s check of each stretch. The env's ending counts the goals
        reached the way back from these alone (it counted the whole way back, so a robot
        whose way out had narrowed on arrival was sent to goals the mover then refused:
        three moves without moving, "stalled")."""
        return list(self._drivable_way_back())

    def _drivable_way_back(self) -> Iterator[tuple[float, float]]:
        """:meth:`drivable_retrace_points` one stop at a time, each stretch checked only
        when the caller asks for the stop at its end."""
        here = self.sensing.robot_pose_map()
        end = (here.x_m, here.y_m)
        for q in self.retrace_points():
            # a K-turn that brought the robot here from q is driven back as its moves
            if not self._turn_back_fits(end, q) and not self._retrace_leg_is_safe(end, q):
                return
            yield q
            end = q

    def retrace_route(
        self, target_xy: tuple[float, float]
    ) -> tuple[list[tuple[float, float]], list[tuple[float, float]]] | None:
        """The way back along the robot's last moves (:attr:`recent_routes`, newest first) to
        the nearest of their stops from which a route (:func:`plan_path`) leads to
        ``target_xy``: ``(back, on)``, the stops driven back through (ending at the first
        with room to turn from which that route exists) and the route's legs from there, or
        ``None``. Each stretch back is one the robot drove;
        it is checked again on the map as it is now with the tight needs, less the drift of a
        turn's heading tolerance (the robot returns along the line it came by)."""
        grid = self.sensing.grid
        clr = self.sensing.clearance()
        back: list[tuple[float, float]] = []
        for q in self._drivable_way_back():  # stretches checked as far as needed
            back.append(q)
            if clr[grid.cell_of(*q)] < self._normal_needs.turn_m:
                continue  # it cannot turn there: further back
            path = plan_path(grid, q, target_xy, self._normal_needs, clearance=clr)
            if path is not None:
                return back, [tuple(p) for p in path[1:]]
        return None

    def _remember_route(
        self,
        stops: list[tuple[float, float]],
        chain: list[tuple[float, float]],
        driven_back: int,
        back_upto: int | None,
    ) -> None:
        """Keep a move's ``stops`` (map frame, in the order reached) in :attr:`recent_routes`.
        ``chain``: :meth:`retrace_points` when the move began; ``driven_back``: how many of
        its stops the move drove back through (the last of them ``stops[back_upto]``).

        A move that drove back through some of the way back leaves as the way back from
        where it ends its own stops from the last one driven back through, then the rest of
        the old way back beyond it: not the stops it drove back through, which lead into
        the pocket it left, nor only its own stops, which ended the way back at the pocket
        (a retrace cut short by a leg that was not safe after the turn left the robot
        there with no way out, and an episode ended "nothing reachable left" at 36 %)."""
        if driven_back > 0 and back_upto is not None:
            older = list(reversed(chain[driven_back - 1 :]))
            self.recent_routes.clear()
            if len(older) > 1:
                self.recent_routes.append(older)
            stops = stops[back_upto:]
        if len(stops) > 1:
            self.recent_routes.append(stops)

    def _retraced_legs(self, target_xy: tuple[float, float]) -> list[tuple[float, float]] | None:
        """The legs of :meth:`retrace_route` (back, then on), or ``None``."""
        found = self.retrace_route(target_xy)
        if found is None:
            return None
        back, on = found
        self._retracing = list(back)
        return [*back, *on]

    def _move_to(self, target_xy: tuple[float, float], goal_tolerance_m: float) -> MoveReport:
        t0, d0, c0 = self.sensing.time_s, self.odometry.distance_m, self.odometry.collisions
        here = self.sensing.robot_pose_map()
        h, w = self.sensing.grid.shape
        tc = self.sensing.grid.cell_of(*target_xy)
        if not (0 <= tc[0] < h and 0 <= tc[1] < w):
            return MoveReport(False, "target outside the map")
        # known free space: a FREE cell, or an unseen speck inside free space, which the
        # planners count as free (the clearance map's rule; an agent's frontier goal may be
        # one, and refusing it ended episodes at 9 % with "nothing reachable left")
        cell, clearance = self.sensing.grid.cells[tc], self.sensing.clearance()[tc]
        if cell == OCCUPIED or (cell != FREE and clearance <= 0.0):
            return MoveReport(False, "target not in known free space")
        if clearance < self.needs.drive_m:
            return MoveReport(False, "target too close to obstacles or unknown space for the robot")
        if math.hypot(target_xy[0] - here.x_m, target_xy[1] - here.y_m) < _STAY_M:
            # nowhere to go: the robot turns round, so the scanner sees the quarter behind it
            # that it cannot see (what an agent that names this spot may still want to see),
            # and makes the thesis's stop (the map updates); it says so
            self._mark_stop()
            t = self.turn_to(here.heading_rad + math.pi, partial=True)
            self.home()
            self.stop_and_map(self.stop_s)
            end = self.sensing.robot_pose_map()
            if math.hypot(end.x_m - here.x_m, end.y_m - here.y_m) > 0.02:
                # the K-turn moved the robot (1.3 m in a room): a move of the way back, or
                # the stops before it would no longer lead from where it stands and a pocket
                # it had driven into would have no way out
                route = [(here.x_m, here.y_m)]
                self._new_stop(route)
                self.recent_routes.append(route)
            looked = "turned round" if t == "turned" else t
            return MoveReport(
                False,
                f"stay: the target is where the robot stands ({looked})",
                self.odometry.distance_m - d0,
                self.sensing.time_s - t0,
                self.odometry.collisions - c0,
            )
        legs = self._first_legs(here, target_xy)
        if legs is None:
            return MoveReport(False, "no path over known free space")
        reason = "reached"
        k = 0
        replans = 0
        escaped = False
        driven = list(legs)
        # the way back as it was (newest first) and how many of its stops this move drives
        # back through; the index in ``stops`` of the last one reached
        chain = self.retrace_points() if self._retracing else []
        n_back = len(self._retracing)
        back_upto: int | None = None
        stops = [(here.x_m, here.y_m)]
        self._mark_stop()
        # legs not to be backed along: the strip behind the robot's end there is not clear
        face_forward: list[tuple[float, float]] = []
        while legs:
            leg = legs[0]
            r = self.sensing.robot_pose_map()
            back = bool(self._retracing) and leg == self._retracing[0]
            if math.hypot(leg[0] - r.x_m, leg[1] - r.y_m) < 0.05:
                legs.pop(0)
                if back:
                    self._retracing.pop(0)
                    back_upto = len(stops) - 1
                continue
            if back:
                # the way back across a K-turn: its moves in reverse, not a straight line
                # (one that moved the robot 1.1 m round a wall's end cut the corner)
                undo = self._turn_back_to((r.x_m, r.y_m), leg)
                if undo is not None and self._rest_fits_from(r, undo, _TURN_BACK_MARGIN_M):
                    self._mark_stop()
                    u = self._drive_turn_back(undo)
                    if u.startswith("collision") or u == "turn timed out":
                        reason = u
                        break
                    now = self.sensing.robot_pose_map()
                    if u == "reached" and math.dist(leg, (now.x_m, now.y_m)) <= 0.1:
                        legs.pop(0)
                        self._new_stop(stops)
                        self._retracing.pop(0)
                        back_upto = len(stops) - 1
                        continue
                    r = now  # drifted: on from here as after a turn
            # a short leg behind the robot may be backed along (a smaller turn, or none), and
            # so may the way back along a move it made
            reverse_ok = (
                back or math.hypot(leg[0] - r.x_m, leg[1] - r.y_m) <= _MAX_REVERSE_M
            ) and leg not in face_forward
            t = self.turn_to(
                face=leg, either_end=reverse_ok, then_drive=True, then_stop=len(legs) == 1
            )
            if t != "turned":
                if t == "no room to turn" and not escaped:
                    # too tight to turn here: straight ahead or back first, to where it can
                    escaped = True
                    route = self._escape_route(target_xy)
                    if route is None:
                        # no place to turn by the clearance's rule along the heading: the
                        # nearest a few centimetres on where a K-turn fits (the map may have
                        # narrowed round the robot since it arrived)
                        route = self._nudge_route(target_xy)
                    if route is not None:
                        legs = route
                        driven += legs
                        continue
                    # nowhere to turn by the known map: as far as it fits, then look (the
                    # scanner is blind behind the robot; a start facing a wall)
                    t = self.turn_to(
                        face=leg, either_end=reverse_ok, then_drive=True,
                        then_stop=len(legs) == 1, partial=True,
                    )  # fmt: skip
                if t != "turned":
                    reason = t
                    break
            self.home()
            if k == 0:
                self.stop_and_map(self.stop_s)  # the thesis's stop after turning and homing
            k += 1
            here = self.sensing.robot_pose_map()
            if math.dist(stops[-1], (here.x_m, here.y_m)) > 0.02:
                # the turn moved the robot (a nudge where it cannot turn, a K-turn): where
                # the leg begins is a stop of the way back too, so a retrace arrives there
                # along the line the leg was driven, with the body as it stood then (not at
                # the stop before the turn with the leg's heading: a corner in a wall)
                self._new_stop(stops)
            backing = facing_error(None, leg, True).backing(here)
            if back:
                # a turn that moved the robot leaves it off the line it came by: then also
                # the body's leading end beyond the stop; one that did not (the heading was
                # within the tolerance already) leaves it on the line, and backing along it
                # retraces what the body swept (a robot that had backed into a room through
                # a tight passage stood aligned with its way out and was refused it, three
                # moves in a row, until the episode ended as stalled)
                turned_away = math.dist((r.x_m, r.y_m), (here.x_m, here.y_m)) > 0.02
                safe = self._retrace_leg_is_safe((here.x_m, here.y_m), leg, from_here=turned_away)
            else:
                # backed along, the leg's end is where the body's rear leads, behind the
                # scanner, whatever comes next: the rear's room beyond the end is checked on
                # every backed leg, not only the move's last (a rear backed into a wall the
                # map had never shown, at the end of a leg before the robot turned)
                safe = self.segment_is_safe(
                    (here.x_m, here.y_m), leg, stop_at_b=len(legs) == 1 or backing
                )
                if not safe and backing and leg not in face_forward:
                    # turn to face it instead, the scanner looking the way the body goes
                    face_forward.append(leg)
                    replans += 1
                    if replans <= 3:
                        continue
            if not safe:
                # the turn moved the robot: the straight drive from here was never checked
                path = self.plan_from_here(target_xy)
                replans += 1
                if path is None and not escaped:
                    escaped = True
                    route = self._escape_route(target_xy)
                    path = None if route is None else [(here.x_m, here.y_m), *route]
                if path is None or replans > 3:
                    reason = "no safe straight drive after turning"
                    break
                legs = [tuple(q) for q in path[1:]]
                driven += legs
                continue
            self._drove_since_stop = True  # (a drive cut short adds no stop)
            d = self.drive_to(leg, backward=backing)
            if d == "obstacle ahead":
                # the map showed something the plan did not know: around it from here
                path = self.plan_from_here(target_xy)
                replans += 1
                if path is None or replans > 3:
                    reason = "obstacle ahead, no way around it"
                    break
                legs = [tuple(q) for q in path[1:]]
                driven += legs
                continue
            if d != "reached":
                reason = d
                break
            legs.pop(0)
            self._new_stop(stops)
            if back:
                self._retracing.pop(0)
                back_upto = len(stops) - 1
        self.base.set_drive(0.0)
        self.stop_and_map(self.stop_s)  # the thesis's stop at the point
        end = self.sensing.robot_pose_map()
        if math.dist(stops[-1], (end.x_m, end.y_m)) > 0.02:
            self._new_stop(stops)
        self._remember_route(stops, chain, n_back - len(self._retracing), back_upto)
        reached = math.hypot(target_xy[0] - end.x_m, target_xy[1] - end.y_m) <= goal_tolerance_m
        if reason == "reached" and not reached:
            reason = "stopped short of the target"
        return MoveReport(
            reached,
            reason,
            self.odometry.distance_m - d0,
            self.sensing.time_s - t0,
            self.odometry.collisions - c0,
            [tuple(map(float, q)) for q in legs],
        )
