"""The simulated robot base: a pymunk rigid body with the thesis robot's drive and steering.

Steering is modelled as on the real robot: a DC motor with no position feedback turns the
rear wheels at ``steer_rate_rad_s`` until a limit switch (full lock) or, when homing, the
infrared centre mark stops it. So the reliable steering states are left lock, right lock and
centre; other angles exist only by timing. Drive: the front axle moves at
``command x max_speed_m_s``.

Kinematics, with ``phi`` the steering angle (positive turns the robot left; the rear wheels
then point right) and ``v`` the front axle's speed: yaw rate ``omega = v tan(phi) / L``; the
body centre moves at ``(v, -omega L / 2)`` in the robot frame (the rear swings out). Each
physics step sets the body's velocity from this and lets pymunk resolve contacts with the
world's walls and obstacles; a contact counts as a collision and stops the drive, like a
bumper.

Time advances only through :meth:`SimulatedBase.advance` and :meth:`SimulatedBase.wait`.
"""

from __future__ import annotations

import itertools
import math

import pymunk

from reflex_gym.backend import BaseStatus
from reflex_gym.geometry import Pose2D, wrap_angle
from reflex_gym.robot import RobotParameters, body_displacement
from reflex_gym.world.model import World

__all__ = ["SimulatedBase"]

_ROBOT = 1
_WORLD = 2


class SimulatedBase:
    """The robot in a world: the :class:`~reflex_gym.backend.Base` commands, and the
    :class:`~reflex_gym.backend.Clock` and the (exact) :class:`~reflex_gym.backend.Odometry`
    of :class:`~reflex_gym.sim.backend.SimBackend`.

    Args:
        world: walls and obstacles become static pymunk shapes.
        params: the robot (:class:`RobotParameters`).
        pose: the start pose of the robot centre (default: the world's start pose, which is
            the sensor's: the mount offset is removed).
        physics_dt_s: the physics step.
    """

    #: the odometry is the truth (:class:`~reflex_gym.backend.Odometry`)
    exact = True

    def __init__(
        self,
        world: World,
        params: RobotParameters | None = None,
        pose: Pose2D | None = None,
        physics_dt_s: float = 0.01,
    ) -> None:
        self.world = world
        self.params = params or RobotParameters()
        self.physics_dt_s = physics_dt_s
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        static = self.space.static_body
        shapes = []
        for w in world.walls:
            for a, b in itertools.pairwise(w):
                shapes.append(pymunk.Segment(static, tuple(a), tuple(b), 0.005))
        for s in world.shiny:
            for a, b in itertools.pairwise(s):
                shapes.append(pymunk.Segment(static, tuple(a), tuple(b), 0.005))
        for o in world.obstacles:
            shapes.append(pymunk.Poly(static, [tuple(p) for p in o]))
        for sh in shapes:
            sh.collision_type = _WORLD
            sh.friction = 0.0
        self.space.add(*shapes)
        p = self.params
        self.body = pymunk.Body(
            p.mass_kg, pymunk.moment_for_box(p.mass_kg, (p.length_m, p.width_m))
        )
        self.shape = pymunk.Poly.create_box(self.body, (p.length_m, p.width_m))
        self.shape.collision_type = _ROBOT
        self.shape.friction = 0.0
        self.space.add(self.body, self.shape)
        self.space.on_collision(_ROBOT, _WORLD, begin=self._on_collision)
        start = pose or world.start_pose.compose(self.params.sensor_mount.inverse())
        self.reset(start)

    # -- state ---------------------------------------------------------------------------------
    def reset(self, pose: Pose2D) -> None:
        """Put the robot at ``pose`` (robot centre, world frame), steering centred, stopped."""
        self.body.position = (pose.x_m, pose.y_m)
        self.body.angle = pose.heading_rad
        self.body.velocity = (0.0, 0.0)
        self.body.angular_velocity = 0.0
        self.space.reindex_shapes_for_body(self.body)
        self.steer_angle_rad = 0.0
        self.drive_command = 0.0
        self.steer_direction = 0
        self.homing = False
        self.last_error = ""
        self.time_s = 0.0
        self.collisions = 0
        self.distance_m = 0.0
        self._in_contact = False

    @property
    def pose(self) -> Pose2D:
        """True pose of the robot centre, world frame."""
        x, y = self.body.position
        return Pose2D(float(x), float(y), float(wrap_angle(self.body.angle)))

    def _on_collision(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        self.collisions += 1
        self._in_contact = True
        self.drive_command = 0.0
        self.last_error = "collision"

    # -- Base protocol ---------------------------------------------------------------------------
    def home_steering(self) -> None:
        """Start homing: run the steering motor towards the centre mark."""
        if abs(self.steer_angle_rad) <= self.params.home_tolerance_rad:
            self.homing = False
            self.steer_direction = 0
            return
        self.homing = True
        self.steer_direction = -1 if self.steer_angle_rad > 0 else 1

    def set_drive(self, command: float) -> None:
        """Drive command -1 .. 1 (fraction of full PWM)."""
        c = float(command)
        if not math.isfinite(c) or abs(c) > 1.0:
            raise ValueError(f"drive command must be in [-1, 1], got {command!r}")
        self.drive_command = c
        if c != 0.0 and self.last_error == "collision":
            self.last_error = ""

    def set_steer(self, direction: int) -> None:
        """Steering motor: +1 towards the left lock, -1 towards the right lock, 0 stop."""
        if direction not in (-1, 0, 1):
            raise ValueError(f"steering direction must be -1, 0 or 1, got {direction!r}")
        self.homing = False
        self.steer_direction = int(direction)

    def stop(self) -> None:
        """Stop both motors."""
        self.drive_command = 0.0
        self.steer_direction = 0
        self.homing = False

    def status(self) -> BaseStatus:
        """Switches, homing, motor commands, last error."""
        p = self.params
        return BaseStatus(
            left_limit=self.steer_angle_rad >= p.max_steer_rad - 1e-12,
            right_limit=self.steer_angle_rad <= -p.max_steer_rad + 1e-12,
            centred=abs(self.steer_angle_rad) <= p.home_tolerance_rad,
            homing=self.homing,
            drive=self.drive_command,
            steering=self.steer_direction,
            last_error=self.last_error,
        )

    # -- simulation ------------------------------------------------------------------------------
    def _step_steering(self, dt: float) -> None:
        p = self.params
        if self.steer_direction == 0:
            return
        new = self.steer_angle_rad + self.steer_direction * p.steer_rate_rad_s * dt
        if self.homing and (new * self.steer_angle_rad <= 0 or abs(new) <= p.home_tolerance_rad):
            # the infrared mark is seen: the firmware stops the motor at the mark's edge
            new = math.copysign(min(abs(new), p.home_tolerance_rad * 0.5), new) if new != 0 else 0.0
            self.steer_direction = 0
            self.homing = False
        if new >= p.max_steer_rad:
            new = p.max_steer_rad
            self.steer_direction = 0
        elif new <= -p.max_steer_rad:
            new = -p.max_steer_rad
            self.steer_direction = 0
        self.steer_angle_rad = new

    def advance(self, duration_s: float) -> None:
        """Run the physics for ``duration_s`` seconds (in ``physics_dt_s`` steps).

        Each step gives the body the velocity of the exact displacement of the commanded
        (constant) twist over the step, so free motion is exact at any step length; contacts
        are resolved by pymunk. While the steering motor runs with the drive on, the steps
        are at most 10 ms (the steering angle changes within a step)."""
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s must be finite and >= 0, got {duration_s!r}")
        p = self.params
        body = self.body
        space = self.space
        remaining = duration_s
        while remaining > 1e-12:
            dt_max = self.physics_dt_s
            if self.steer_direction != 0 and self.drive_command != 0.0:
                dt_max = min(dt_max, 0.01)
            n = max(1, math.ceil(remaining / dt_max - 1e-9))
            dt = remaining / n
            if self.steer_direction != 0:
                self._step_steering(dt)
            v = self.drive_command * p.max_speed_m_s
            if v == 0.0:
                body.velocity = (0.0, 0.0)
                body.angular_velocity = 0.0
                if self.steer_direction == 0:  # nothing moves until the end: one step
                    dt = remaining
            else:
                dx, dy, dth = body_displacement(p, v, self.steer_angle_rad, dt)
                th = body.angle
                c, s = math.cos(th), math.sin(th)
                body.velocity = ((c * dx - s * dy) / dt, (s * dx + c * dy) / dt)
                body.angular_velocity = dth / dt
                # path length of the centre from the commands (contacts stop the drive)
                self.distance_m += math.hypot(v, v * math.tan(self.steer_angle_rad) / 2.0) * dt
            space.step(dt)
            self.time_s += dt
            remaining -= dt
        # a body pushed by contacts keeps no velocity of its own between commands
        body.velocity = (0.0, 0.0)
        body.angular_velocity = 0.0

    def wait(self, duration_s: float) -> None:
        """Let ``duration_s`` pass (the :class:`~reflex_gym.backend.Clock`); with both motors
        stopped nothing moves, so no physics runs (the fast fidelity's stops). Falls back to
        :meth:`advance` otherwise."""
        if self.drive_command == 0.0 and self.steer_direction == 0:
            if not (math.isfinite(duration_s) and duration_s >= 0):
                raise ValueError(f"duration_s must be finite and >= 0, got {duration_s!r}")
            self.time_s += duration_s
        else:
            self.advance(duration_s)

    def place(
        self, pose: Pose2D, *, duration_s: float, distance_m: float, steer_angle_rad: float
    ) -> bool:
        """The :class:`~reflex_gym.backend.KinematicBase` contract: the robot centre to
        ``pose`` (world frame) without physics, ``duration_s`` and ``distance_m`` later, the
        steering at ``steer_angle_rad``, both motors stopped. Where the body would overlap a
        wall or an obstacle at ``pose``, it stops at the last pose on the way there that
        fits (the way interpolated from where it stood, to 1/64 of it), with that share of
        the time and the path; the contact is counted and the answer is False."""
        for name, value in (("duration_s", duration_s), ("distance_m", distance_m)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not all(math.isfinite(v) for v in (pose.x_m, pose.y_m, pose.heading_rad)):
            raise ValueError(f"pose must be finite, got {pose}")
        if not abs(steer_angle_rad) <= self.params.max_steer_rad + 1e-9:
            raise ValueError(
                f"steer_angle_rad must be within the locks (+-{self.params.max_steer_rad:.4f}), "
                f"got {steer_angle_rad!r}"
            )
        self.drive_command = 0.0
        self.steer_direction = 0
        self.homing = False
        self.steer_angle_rad = float(steer_angle_rad)
        body = self.body
        x0, y0 = body.position
        a0 = body.angle
        da = wrap_angle(pose.heading_rad - a0)
        if (pose.x_m, pose.y_m) == (x0, y0) and da == 0.0:
            self.time_s += duration_s  # the steering moved, the body did not
            return True

        def fits(f: float) -> bool:
            body.position = (x0 + f * (pose.x_m - x0), y0 + f * (pose.y_m - y0))
            body.angle = a0 + f * da
            self.space.reindex_shapes_for_body(body)
            return not self.space.shape_query(self.shape)

        if fits(1.0):
            body.angle = pose.heading_rad
            self.time_s += duration_s
            self.distance_m += distance_m
            if self.last_error == "collision":
                self.last_error = ""
            return True
        lo, hi = 0.0, 1.0  # fits at lo (where it stood), not at hi
        for _ in range(6):
            mid = (lo + hi) / 2
            if fits(mid):
                lo = mid
            else:
                hi = mid
        fits(lo)
        self.time_s += lo * duration_s
        self.distance_m += lo * distance_m
        self.collisions += 1
        self.last_error = "collision"
        return False

    def commanded_motion(
        self, duration_s: float, drive: float | None = None, steer_rad: float | None = None
    ) -> Pose2D:
        """The robot-frame displacement the commands would give in ``duration_s`` (odometry
        from the commands; the real robot has no wheel encoders)."""
        p = self.params
        v = (self.drive_command if drive is None else drive) * p.max_speed_m_s
        phi = self.steer_angle_rad if steer_rad is None else steer_rad
        return Pose2D(*body_displacement(p, v, phi, duration_s))
