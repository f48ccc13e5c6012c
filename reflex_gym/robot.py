"""The thesis robot's parameters (thesis 3.2; docs/architecture.md, section 6).

Four wheels: the two front wheels are driven by one 12 V gear motor (TS-40CZ495D-49, 160 rpm
at the 49:1 output), the two rear wheels steer, turned by a second DC motor between two limit
switches, with an infrared sensor marking the centre. The thesis gives no dimensions or
speeds in its text (only photographs), so the values below are chosen and say why.

Frames: the robot frame's origin is the middle of the body, x forward, y left. The driven
(front) axle is at ``+wheelbase/2``, the steered (rear) axle at ``-wheelbase/2``. A positive
steering angle turns the rear wheels to the left, which turns the robot to the right
(clockwise) when driving forward.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from reflex_gym.geometry import Pose2D

__all__ = [
    "OUTLINE_SPACING_M",
    "RobotParameters",
    "SpaceNeeds",
    "body_displacement",
    "body_outline",
]


@dataclass(frozen=True)
class RobotParameters:
    """Dimensions and dynamics of the robot (SI units).

    Attributes:
        length_m, width_m: the body's footprint, a rectangle (0.50 x 0.40 m: a small robot
            that carries an S300, which alone is 0.10 x 0.15 m; the thesis's photographs show a
            body a little wider than the scanner is long).
        wheelbase_m: front (driven) to rear (steered) axle, 0.35 m.
        max_steer_rad: the rear wheels' angle at the limit switches, 30 degrees (typical of
            rear-steered carts; gives a 0.61 m minimum turning radius at the front axle).
        steer_rate_rad_s: the steering motor's speed; 40 deg/s moves lock to lock in 1.5 s.
        wheel_diameter_m: 0.10 m driven wheels.
        motor_rpm: 160 rpm gear-motor output (datasheet of the TS-40CZ495D-49).
        drive_speed_m_s: the cruising speed the robot system commands, 0.30 m/s, about a third
            of the full-PWM 0.84 m/s; the thesis's step times (25-30 s for moves of 2-4.5 m
            including two 5 s stops, a turn and homing) imply speeds of this order.
        reverse_speed_m_s: speed for the backing parts of a turn.
        home_tolerance_rad: half the infrared mark's width (0.25 deg): homing stops inside it, so a
            straight drive drifts by at most tan(0.125 deg) x distance / wheelbase in heading.
        sensor_mount: the S300's pose in the robot frame (default: at the centre, forward).
        mass_kg: for the physics only.
    """

    length_m: float = 0.50
    width_m: float = 0.40
    wheelbase_m: float = 0.35
    max_steer_rad: float = math.radians(30.0)
    steer_rate_rad_s: float = math.radians(40.0)
    wheel_diameter_m: float = 0.10
    motor_rpm: float = 160.0
    drive_speed_m_s: float = 0.30
    reverse_speed_m_s: float = 0.20
    home_tolerance_rad: float = math.radians(0.25)
    sensor_mount: Pose2D = field(default_factory=lambda: Pose2D(0.0, 0.0, 0.0))
    mass_kg: float = 8.0

    def __post_init__(self) -> None:
        for name in (
            "length_m",
            "width_m",
            "wheelbase_m",
            "max_steer_rad",
            "steer_rate_rad_s",
            "wheel_diameter_m",
            "motor_rpm",
            "drive_speed_m_s",
            "reverse_speed_m_s",
            "mass_kg",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"RobotParameters.{name} must be a positive number, got {v!r}")
        if self.wheelbase_m > self.length_m:
            raise ValueError("wheelbase_m cannot exceed length_m")
        if self.max_steer_rad >= math.radians(80):
            raise ValueError("max_steer_rad must be below 80 degrees")
        if self.drive_speed_m_s > self.max_speed_m_s:
            raise ValueError(f"drive_speed_m_s exceeds the motor's {self.max_speed_m_s:.2f} m/s")

    @property
    def max_speed_m_s(self) -> float:
        """Full-PWM speed: wheel circumference x motor revolutions per second."""
        return math.pi * self.wheel_diameter_m * self.motor_rpm / 60.0

    @property
    def min_turn_radius_m(self) -> float:
        """Turning radius of the front axle's centre at full lock."""
        return self.wheelbase_m / math.tan(self.max_steer_rad)

    @property
    def radius_m(self) -> float:
        """Radius of the circle around the robot centre that holds the body."""
        return 0.5 * math.hypot(self.length_m, self.width_m)

    @property
    def lock_to_lock_s(self) -> float:
        """Time the steering motor takes from one limit switch to the other."""
        return 2.0 * self.max_steer_rad / self.steer_rate_rad_s


def body_displacement(
    params: RobotParameters, v_m_s: float, steer_rad: float, duration_s: float
) -> tuple[float, float, float]:
    """Exact robot-frame ``(dx_m, dy_m, dheading_rad)`` of the robot centre when the front
    axle moves at ``v_m_s`` with the rear steering at ``steer_rad`` for ``duration_s``
    (yaw rate ``v tan(phi) / L``; the centre moves at ``(v, -omega L / 2)``: the rear swings
    out). A distance ``d`` driven is ``v_m_s=d, duration_s=1``."""
    L = params.wheelbase_m
    omega = v_m_s * math.tan(steer_rad) / L
    vx, vy = v_m_s, -omega * L / 2.0
    dth = omega * duration_s
    if abs(dth) < 1e-9:
        return (vx * duration_s, vy * duration_s, 0.0)
    # exact integration of a constant body-frame twist
    sx, cx = math.sin(dth) / omega, (1.0 - math.cos(dth)) / omega
    return (sx * vx - cx * vy, cx * vx + sx * vy, dth)


#: the most the points of :func:`body_outline` lie apart along the body's sides, metres: an
#: obstacle's corner between two of them comes at most half this nearer to the body than the
#: points' clearance says (1.25 cm; with the 3 cm margins the checks keep, never touching)
OUTLINE_SPACING_M = 0.025


def body_outline(params: RobotParameters) -> np.ndarray:
    """(N, 2) points on the body's rectangle in the robot frame, metres, at most
    :data:`OUTLINE_SPACING_M` apart along each side, corners included (what the turn
    planner and the safety checks test against the clearance map; 72 points for the
    0.50 m x 0.40 m body)."""
    hl, hw = params.length_m / 2, params.width_m / 2
    nx = int(math.ceil(params.length_m / OUTLINE_SPACING_M)) + 1
    ny = int(math.ceil(params.width_m / OUTLINE_SPACING_M)) + 1
    xs = np.linspace(-hl, hl, nx)
    ys = np.linspace(-hw, hw, ny)
    pts = [(x, -hw) for x in xs] + [(x, hw) for x in xs]
    pts += [(-hl, y) for y in ys[1:-1]] + [(hl, y) for y in ys[1:-1]]
    return np.array(pts)


#: a turn ends within this of the wanted heading (the mover's tolerance), radians
HEADING_TOLERANCE_RAD = math.radians(2.0)
#: extra room kept from anything the robot may not touch, metres
SAFETY_MARGIN_M = 0.05
#: the margin kept while leaving a tight spot (:meth:`SpaceNeeds.tight`), metres
TIGHT_MARGIN_M = 0.02
#: what the way back keeps (:meth:`SpaceNeeds.tight` with it), metres: it retraces the line
#: the robot drove, with its body, and cells a scan marks since, a cell thick where a beam
#: grazes a corner, narrow that line by up to a cell
RETRACE_MARGIN_M = 0.01
#: extra room a K-turn needs beyond the circumscribed circle and the margin, metres: with the
#: 30 degree lock a 90 or 180 degree turn needs 0.45 m of clearance at the centre (measured
#: with the turn planner in circular pockets and in corridors: 0.43 m in a 0.9 m corridor)
TURN_ROOM_M = 0.08


@dataclass(frozen=True)
class SpaceNeeds:
    """How much room the robot's rectangle needs, as clearances (distances from the robot
    centre to the nearest occupied or unknown cell), metres. One model for the mover's
    checks, the path planner and every agent's idea of where the robot can go.

    * **Driving straight** the body sweeps a strip as wide as the robot along the way it
      drives: the centre needs ``drive_m`` (half the width plus the margin) from everything,
      plus the lateral drift a straight drive accumulates after ``s`` metres,
      ``drift_per_m * s + drift_per_m2 * s**2`` (the heading tolerance of a turn, and the
      curvature the homing residual leaves on the rear steering). At the end of a drive the
      body reaches ``front_m`` (half its length) beyond its centre: the cells up to
      :attr:`front_clear_m` ahead, ``drive_m`` either side, must be passable.
    * **Turning** (a K-turn at a stop) needs more than the circumscribed circle: the centre
      moves while it turns. ``turn_m`` is half the diagonal, the margin and
      :data:`TURN_ROOM_M`; the robot stops where it has that. A small turn by ``a`` up to
      ``nudge_rad`` (30 degrees), where a path bends gently in a narrow passage, needs only
      what the rectangle reaches across its way while it turns, ``max(w/2 cos t + l/2 sin
      t, t <= a)``, plus the margin and the centre's sway in the K-turn
      (:meth:`nudge_need_m`; 0.30 m for 8 degrees, 0.37 m for 30).

    A door the robot can drive through straight is ``2 * drive_m`` wide (0.50 m for the
    0.40 m wide body): much less than the 0.74 m the circumscribed circle and its margin
    would need.
    """

    drive_m: float
    turn_m: float
    front_m: float
    drift_per_m: float
    drift_per_m2: float
    half_width_m: float = 0.20
    nudge_rad: float = math.radians(30.0)
    nudge_sway_m: float = 0.07
    body_radius_m: float = 0.32

    @classmethod
    def of(
        cls,
        params: RobotParameters,
        margin_m: float = SAFETY_MARGIN_M,
        heading_tolerance_rad: float = HEADING_TOLERANCE_RAD,
        turn_room_m: float = TURN_ROOM_M,
    ) -> SpaceNeeds:
        """The needs of ``params``' body with ``margin_m`` kept."""
        if not (math.isfinite(margin_m) and margin_m >= 0):
            raise ValueError(f"margin_m must be finite and >= 0, got {margin_m!r}")
        return cls(
            drive_m=params.width_m / 2 + margin_m,
            turn_m=params.radius_m + margin_m + turn_room_m,
            half_width_m=params.width_m / 2,
            body_radius_m=params.radius_m,
            nudge_sway_m=margin_m + 0.02,
            front_m=params.length_m / 2,
            drift_per_m=math.tan(heading_tolerance_rad),
            drift_per_m2=math.tan(params.home_tolerance_rad / 2) / params.wheelbase_m / 2,
        )

    def tight(self, margin_m: float = TIGHT_MARGIN_M) -> SpaceNeeds:
        """The needs for a move no route serves with the usual margin (chairs and table legs
        seen on arrival can narrow every way out of a corner or a room below the usual
        strip): ``margin_m`` (2 cm) kept instead of the margin, everything else as it is.
        The mover plans and drives such a move with them, and
        :class:`~reflex_gym.motion.paths.DriveCheck` answers with them for a goal it cannot
        reach otherwise; the way back keeps :data:`RETRACE_MARGIN_M`."""
        margin = self.drive_m - self.half_width_m
        cut = max(margin - margin_m, 0.0)
        return dataclasses.replace(
            self,
            drive_m=self.drive_m - cut,
            turn_m=self.turn_m - cut,
            nudge_sway_m=max(self.nudge_sway_m - cut, 0.0),
        )

    def along_heading(self) -> SpaceNeeds:
        """These needs for a straight drive along a line the robot has driven before, back
        the way it came: without the lateral drift of a turn's heading tolerance
        (``drift_per_m`` 0), the homing residual's kept."""
        return dataclasses.replace(self, drift_per_m=0.0)

    @property
    def front_clear_m(self) -> float:
        """How far ahead of the centre, at the end of a drive, the cells must be passable:
        half the length plus the margin."""
        return self.front_m + self.drive_m - self.half_width_m

    def nudge_need_m(self, turn_rad: float) -> float:
        """The clearance a turn by ``turn_rad`` needs at the centre: :attr:`turn_m` beyond
        ``nudge_rad``, less for a small one (class docstring)."""
        a = abs(turn_rad)
        if a > self.nudge_rad:
            return self.turn_m
        peak = math.atan2(self.front_m, self.half_width_m)  # where the reach is widest
        t = min(a, peak)
        reach = self.half_width_m * math.cos(t) + self.front_m * math.sin(t)
        return min(reach + self.nudge_sway_m, self.turn_m)

    def drive_need_m(self, s_m: float) -> float:
        """The clearance the centre needs ``s_m`` metres into a straight drive."""
        return self.drive_m + self.drift_per_m * s_m + self.drift_per_m2 * s_m * s_m
