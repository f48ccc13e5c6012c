"""The kinematic fidelity's mover: the thesis's moves, with the robot put where they take it.

:class:`KinematicMover` plans exactly what the :class:`~reflex_gym.motion.mover.Mover` plans
(the straight drive or the route over the known free space, the K-turns of
:func:`~reflex_gym.motion.turns.plan_turn`, the way back, the escapes, the tight needs) and
pays the same costs in time and path: the steering motor's time to a lock and back to the
centre mark, every move of a K-turn driven at the forward or reverse speed, the straight
legs, the thesis's two 5 s stops. What it does not do is run the base's physics tick by tick:
each primitive's end pose is the base's kinematics in closed form
(:func:`~reflex_gym.robot.body_displacement`), and the robot is put there
(:meth:`~reflex_gym.motion.sensing.SensingClock.place`, a
:class:`~reflex_gym.backend.KinematicBase`: simulation only).

What differs from fast fidelity, and so what a policy trained here does not see:

* the steering is exact: homing leaves no residual angle, so a straight leg is straight
  (fast fidelity: up to half the 0.25 degree mark, a drift of millimetres per metre);
* a K-turn move ends exactly where its plan says, at the 40 ms tick on which the heading is
  within half the tolerance (fast fidelity: checked every 0.4 s);
* contacts: where the body would overlap a wall or an obstacle, the robot stops where it
  touches (the contact is counted) instead of pymunk resolving it;
* scans: one where each K-turn ends (fast fidelity: one after each of its moves).

Scans otherwise as in fast fidelity: one mapped every :attr:`KinematicMover.scan_spacing_m`
of a straight drive forward (so an obstacle the map did not show stops the drive), one where
each drive ends, one at the end of each stop; the cells under the body are marked free along
the way (the footprint every 2 cm or 2 degrees).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from reflex_gym.backend import Base, Odometry
from reflex_gym.geometry import Pose2D
from reflex_gym.motion.mover import _HEADING_TOLERANCE_RAD, Mover
from reflex_gym.motion.sensing import SensingClock
from reflex_gym.motion.turns import FacingGoal, Move
from reflex_gym.robot import body_displacement
from reflex_gym.scan import S300_SCAN_PERIOD_S

__all__ = ["DEFAULT_SCAN_SPACING_M", "KinematicMover"]

#: a scan mapped every this much of a straight drive forward, metres: what fast fidelity
#: maps (0.4 s at the 0.30 m/s cruising speed)
DEFAULT_SCAN_SPACING_M = 0.12
#: a K-turn move places the body (a check for contact) every this many 40 ms ticks: 3.6 cm
#: and 3.4 degrees at full lock and cruising speed
_TURN_CHECK_TICKS = 3


class KinematicMover(Mover):
    """The :class:`~reflex_gym.motion.mover.Mover`'s moves without the base's physics (module
    docstring).

    Args:
        sensing: the sensing clock, ``fidelity="kinematic"``.
        base, odometry: the backend's (the base a :class:`~reflex_gym.backend.KinematicBase`).
        stop_s: the thesis's stops, seconds.
        map_while_moving: as the mover's.
        scan_spacing_m: a scan is mapped every this much of a straight drive forward,
            metres; at most the body's length (so the poses between two checks for contact
            overlap and no obstacle fits between them).
    """

    def __init__(
        self,
        sensing: SensingClock,
        base: Base,
        odometry: Odometry,
        *,
        stop_s: float = 5.0,
        map_while_moving: bool = True,
        scan_spacing_m: float = DEFAULT_SCAN_SPACING_M,
    ) -> None:
        if sensing.fidelity != "kinematic":
            raise ValueError(
                f"a KinematicMover needs a sensing clock of fidelity 'kinematic', got "
                f"{sensing.fidelity!r}"
            )
        super().__init__(sensing, base, odometry, stop_s=stop_s, map_while_moving=map_while_moving)
        if not (math.isfinite(scan_spacing_m) and 0 < scan_spacing_m <= self.params.length_m):
            raise ValueError(
                f"scan_spacing_m must be above 0 and at most the body's length "
                f"({self.params.length_m} m), got {scan_spacing_m!r}"
            )
        self.scan_spacing_m = float(scan_spacing_m)
        self._turn_moved = False

    # -- the steering ------------------------------------------------------------------------------
    def _steer_to(self, angle_rad: float) -> None:
        """The steering motor runs to ``angle_rad`` while the robot stands (its time passes)."""
        p = self.params
        now = self.odometry.steer_angle_rad
        if angle_rad == now:
            return
        self.sensing.place(
            self.sensing.robot_pose_map(),
            duration_s=abs(angle_rad - now) / p.steer_rate_rad_s,
            distance_m=0.0,
            steer_angle_rad=angle_rad,
        )

    def home(self) -> None:
        """Home the steering: to the centre, exactly (the time the motor takes passes)."""
        self._steer_to(0.0)

    def steer_to_lock(self, direction: int) -> None:
        """The steering to full lock, left (``direction`` +1) or right (-1)."""
        self._steer_to(direction * self.params.max_steer_rad)

    # -- moving ------------------------------------------------------------------------------------
    def _travel(
        self,
        start: Pose2D,
        v_m_s: float,
        duration_s: float,
        until: Callable[[Pose2D], bool] | None = None,
        check_every: int = 1,
    ) -> tuple[bool, bool]:
        """Move the robot from ``start`` (map frame) with the front axle at ``v_m_s`` (signed)
        and the steering as it is, for ``duration_s``, in 40 ms ticks (the last one shorter);
        ``until(pose)`` true ends it at that tick. The body is placed every ``check_every``
        ticks and at the end; where it would meet a wall or an obstacle it stops where it
        touches (:meth:`~reflex_gym.backend.KinematicBase.place`). Returns ``(fitted,
        moved)``: fitted is False after such a contact."""
        p = self.params
        phi = self.odometry.steer_angle_rad
        speed = math.hypot(v_m_s, v_m_s * math.tan(phi) / 2.0)  # the centre's path per second
        n = max(1, math.ceil(duration_s / S300_SCAN_PERIOD_S - 1e-9))
        placed_t = 0.0
        passed: list[tuple[float, float]] = []
        moved = False
        for k in range(1, n + 1):
            t = min(k * S300_SCAN_PERIOD_S, duration_s)
            pose = start.compose(Pose2D(*body_displacement(p, v_m_s, phi, t)))
            done = k == n or (until is not None and until(pose))
            if not done and k % check_every:
                passed.append((pose.x_m, pose.y_m))
                continue
            dt = t - placed_t
            if not self.sensing.place(
                pose,
                duration_s=dt,
                distance_m=speed * dt,
                steer_angle_rad=phi,
                path_xy=passed,
            ):
                return False, moved
            moved = True
            placed_t = t
            passed = []
            if self.map_while_moving:
                self.sensing.clear_footprint()
            if done:
                break
        return True, moved

    def _rest_fits(self, moves: list[Move], margin_m: float) -> bool:
        """The rest of a K-turn still fits: the moves driven so far ended exactly where the
        plan says (no drift here), so it fits unless the map narrowed, since the clearance
        the plan was checked on, within reach of the body on the rest of the way (an
        obstacle newly seen there); only then is it checked again (:meth:`Mover._rest_fits`)."""
        box = self.sensing.clearance_narrowed_box()
        if box is None:
            return True
        grid = self.sensing.grid
        here = self.sensing.robot_pose_map()
        # the centre moves at most 1.04 x the front axle's path at full lock
        reach_m = 1.1 * sum(m.length_m for m in moves) + self.params.radius_m + margin_m
        iy, ix = grid.cell_of(here.x_m, here.y_m)
        r = int(math.ceil(reach_m / grid.resolution_m)) + 1
        if box[0] > iy + r or box[1] < iy - r or box[2] > ix + r or box[3] < ix - r:
            return True
        return super()._rest_fits(moves, margin_m)

    def _drive_move(self, move: Move, err: FacingGoal) -> bool:
        """One move of a K-turn (the steering first), ending at the tick on which the heading
        is within half the tolerance of the goal (the turn maps a scan where it ends:
        :meth:`turn_to`). False on a contact."""
        p = self.params
        if move.steer == 0:
            self.home()
        else:
            self.steer_to_lock(move.steer)
        v = p.drive_speed_m_s if move.direction > 0 else p.reverse_speed_m_s
        fitted, moved = self._travel(
            self.sensing.robot_pose_map(),
            move.direction * v,
            move.length_m / v,
            until=lambda pose: err(pose) <= _HEADING_TOLERANCE_RAD / 2,
            check_every=_TURN_CHECK_TICKS,
        )
        self._turn_moved = self._turn_moved or moved
        return fitted

    def turn_to(self, *args, **kwargs) -> str:
        """:meth:`Mover.turn_to`, with one scan mapped where the turn ends (fast fidelity
        maps one after each of its moves; the scanner's 270 degrees at both ends of a turn
        see what it would see between)."""
        self._turn_moved = False
        reason = super().turn_to(*args, **kwargs)
        if self._turn_moved and self.map_while_moving:
            self.sensing.map(self.sensing.scan())
        return reason

    def drive_to(
        self, xy: tuple[float, float], tolerance_m: float = 0.03, backward: bool = False
    ) -> str:
        """Drive straight (steering homed) until ``xy`` is abeam; ``backward``: back towards
        it. Forward, a scan is mapped every :attr:`scan_spacing_m`, and the drive stops
        ("obstacle ahead") when the map shows an occupied cell within half the body's width
        and 2 cm of the way still to drive (from the body's end on); a scan is mapped where
        it stops. Returns a reason, as :meth:`Mover.drive_to`."""
        p = self.params
        speed = p.reverse_speed_m_s if backward else p.drive_speed_m_s
        sign = -1.0 if backward else 1.0
        start = self.sensing.robot_pose_map()
        c, s = math.cos(start.heading_rad), math.sin(start.heading_rad)
        along = sign * ((xy[0] - start.x_m) * c + (xy[1] - start.y_m) * s)
        if along <= 0.0 or math.hypot(xy[0] - start.x_m, xy[1] - start.y_m) <= tolerance_m:
            return "reached"
        spacing = self.scan_spacing_m if not backward else min(self.scan_spacing_m, along)
        n = max(1, math.ceil(along / spacing - 1e-9))
        step_m = along / n
        dx, dy = sign * step_m * c, sign * step_m * s
        reason = "reached"
        moved = False
        for k in range(1, n + 1):
            # placed where each stretch ends: the body (longer than a stretch) at its two
            # ends covers what it swept between, so a contact cannot hide between them
            here = self.sensing.robot_pose_map()
            pose = Pose2D(here.x_m + dx, here.y_m + dy, start.heading_rad)
            if not self.sensing.place(
                pose, duration_s=step_m / speed, distance_m=step_m, steer_angle_rad=0.0
            ):
                reason = "collision"
                break
            moved = True
            if self.map_while_moving:
                self.sensing.clear_footprint()
            if k == n or backward or not self.map_while_moving:
                continue
            self.sensing.map(self.sensing.scan())  # look where it goes
            if self._obstacle_ahead(pose, xy):
                reason = "obstacle ahead"
                break
        if moved and self.map_while_moving:
            self.sensing.map(self.sensing.scan())  # where it stopped
        if reason == "collision":
            self.sensing.mark_contact()  # what it touched, so the next plans avoid it
            return "collision while driving"
        return reason
