"""The hardware backend: the real S300 and the Arduino base behind the backend contract
(:mod:`reflex_gym.backend`), so the env, the robot system and every agent run unchanged on the
robot.

* :class:`HardwareBase` wraps :class:`reflex_gym.hardware.arduino.base.ArduinoBase` (the
  :class:`~reflex_gym.backend.Base` commands) and is the backend's
  :class:`~reflex_gym.backend.Clock` (real, monotonic seconds) and
  :class:`~reflex_gym.backend.Odometry`: the commands in effect, an estimate of the steering
  angle (the motor has no position feedback: the angle is integrated from the motor's running
  time at the documented rate and reset by the limit switches and the centre mark), dead
  reckoning from the commands (the robot has no wheel encoders; localization corrects it;
  ``exact`` is ``False``), and protective stops, which count as collisions so a move ends
  there.
* :class:`HardwareLidar` wraps :class:`reflex_gym.hardware.s300.driver.S300`: each call returns the
  next scan; before handing it out it checks the protective field: while driving forward, a
  beam within +-``field_half_angle_deg`` of straight ahead closer than
  ``protective_distance_m`` stops both motors. (Driving backwards, the 270 degree scanner
  sees nothing behind the robot: reversing moves rely on the known map, which the K-turn
  planner checks with the body's swept outline.)
* :func:`open_backend` opens both ports (``serial_for_url`` URLs) once, at the top.

Safety around them (``reflex deploy``): Ctrl-C, any exception and a lost port stop both
motors (``ArduinoBase.close`` sends ``X``; if the port itself is gone the firmware's 500 ms
watchdog stops them), and the map is written after every step.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from reflex_gym.backend import BaseStatus
from reflex_gym.geometry import Pose2D
from reflex_gym.hardware.arduino.base import ArduinoBase
from reflex_gym.hardware.s300.driver import S300
from reflex_gym.robot import RobotParameters, body_displacement
from reflex_gym.scan import S300_SCAN_PERIOD_S, Scan

__all__ = ["HardwareBackend", "HardwareBase", "HardwareLidar", "open_backend"]


class HardwareBase:
    """The Arduino base as the robot system drives it: commands, clock and odometry (module
    docstring).

    Args:
        arduino: the connected base.
        params: the robot (speeds, steering rate and lock, wheelbase).
    """

    #: dead reckoning from the commands, not the truth (:class:`~reflex_gym.backend.Odometry`)
    exact = False

    def __init__(self, arduino: ArduinoBase, params: RobotParameters | None = None) -> None:
        self.arduino = arduino
        self.params = params or RobotParameters()
        self._t0 = time.monotonic()
        self._last = self._t0
        self.drive_command = 0.0
        self.steer_direction = 0
        self.steer_angle_rad = 0.0
        self.homing = False
        self.collisions = 0  #: protective stops
        self.distance_m = 0.0
        self._pose = Pose2D(0.0, 0.0, 0.0)
        self._protective_error = ""
        #: why the last protective stop happened ("" when none yet)
        self.protective_stop_reason = ""

    # -- what the robot system reads ----------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Seconds since the backend started (real time)."""
        return time.monotonic() - self._t0

    @property
    def pose(self) -> Pose2D:
        """Dead-reckoned pose from the commands (robot centre, start = origin)."""
        return self._pose

    @property
    def last_error(self) -> str:
        """ "collision" after a protective stop (until the next drive), else the firmware's."""
        return self._protective_error or self.arduino.last_error

    def commanded_motion(self, duration_s: float) -> Pose2D:
        """The robot-frame displacement the commands give in ``duration_s``."""
        v = self.drive_command * self.params.max_speed_m_s
        return Pose2D(*body_displacement(self.params, v, self.steer_angle_rad, duration_s))

    def _integrate(self) -> None:
        now = time.monotonic()
        dt, self._last = now - self._last, now
        if dt <= 0:
            return
        if self.drive_command != 0.0:
            d = self.commanded_motion(dt)
            self._pose = self._pose.compose(d)
            self.distance_m += math.hypot(d.x_m, d.y_m)
        if self.steer_direction != 0:
            p = self.params
            a = self.steer_angle_rad + self.steer_direction * p.steer_rate_rad_s * dt
            self.steer_angle_rad = max(-p.max_steer_rad, min(p.max_steer_rad, a))

    def wait(self, duration_s: float) -> None:
        """Let ``duration_s`` of real time pass (measured from the previous call's end),
        integrating the odometry."""
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"duration_s must be finite and >= 0, got {duration_s!r}")
        target = self._last + duration_s
        while True:
            self._integrate()
            left = target - time.monotonic()
            if left <= 0:
                return
            time.sleep(min(left, 0.01))

    # -- Base protocol, forwarded ----------------------------------------------------------------
    def set_drive(self, command: float) -> None:
        self._integrate()
        self.arduino.set_drive(command)
        self.drive_command = float(command)
        if command != 0.0:
            self._protective_error = ""

    def set_steer(self, direction: int) -> None:
        self._integrate()
        self.arduino.set_steer(direction)
        self.steer_direction = int(direction)
        self.homing = False

    def home_steering(self) -> None:
        self._integrate()
        self.arduino.home_steering()
        self.homing = True
        self.steer_direction = -1 if self.steer_angle_rad > 0 else 1

    def stop(self) -> None:
        self._integrate()
        self.arduino.stop()
        self.drive_command, self.steer_direction, self.homing = 0.0, 0, False

    def status(self) -> BaseStatus:
        """The firmware's status; the steering estimate snaps to what the switches say."""
        self._integrate()
        st = self.arduino.status()
        p = self.params
        if st.left_limit:
            self.steer_angle_rad = p.max_steer_rad
        elif st.right_limit:
            self.steer_angle_rad = -p.max_steer_rad
        if st.centred and not st.steering:
            self.steer_angle_rad = 0.0
        self.steer_direction = st.steering
        self.homing = st.homing
        if st.drive == 0.0:
            self.drive_command = 0.0
        if self._protective_error:
            return dataclasses.replace(st, last_error=self._protective_error)
        return st

    def close(self) -> None:
        """Stop both motors (``X`` when the port still works; otherwise the firmware's 500 ms
        watchdog does) and close the port; the commands in effect are then none."""
        try:
            self._integrate()
            self.arduino.close()
        finally:
            self.drive_command, self.steer_direction, self.homing = 0.0, 0, False

    def protective_stop(self, why: str) -> None:
        """Stop both motors for the protective field; counts as a collision."""
        self._integrate()  # the odometry of the stretch driven up to here
        self.arduino.stop()
        self.drive_command, self.steer_direction, self.homing = 0.0, 0, False
        self.collisions += 1
        self._protective_error = "collision"
        self.protective_stop_reason = why


class HardwareLidar:
    """The S300 as the robot system reads it, with the protective field (module docstring)."""

    def __init__(
        self,
        s300: S300,
        base: HardwareBase,
        *,
        protective_distance_m: float = 0.35,
        field_half_angle_deg: float = 30.0,
        timeout_s: float = 1.0,
    ) -> None:
        if not (math.isfinite(protective_distance_m) and protective_distance_m > 0):
            raise ValueError(f"protective_distance_m must be > 0, got {protective_distance_m!r}")
        self.s300 = s300
        self.base = base
        self.protective_distance_m = protective_distance_m
        self.field_half_angle_rad = math.radians(field_half_angle_deg)
        self.timeout_s = timeout_s
        self.scan_period_s = S300_SCAN_PERIOD_S
        self.protective_stops = 0

    def read_scan(self) -> Scan:
        """The next scan; stops the base when the protective field is violated."""
        scan = self.s300.read_scan(timeout_s=self.timeout_s)
        if self.base.drive_command > 0:
            ahead = np.abs(scan.angles_rad) <= self.field_half_angle_rad
            r = scan.ranges_m[ahead]
            close = r[np.isfinite(r) & (r < self.protective_distance_m)]
            if len(close):
                self.protective_stops += 1
                self.base.protective_stop(
                    f"protective stop: {len(close)} beam(s) ahead closer than "
                    f"{self.protective_distance_m:.2f} m (nearest {close.min():.2f} m)"
                )
        return scan


class HardwareBackend:
    """The S300 and the Arduino base as one :class:`reflex_gym.backend.Backend`: pass it as
    ``ExploreEnv(backend=...)``; :meth:`close` stops the motors and closes both ports.
    Context manager.

    Attributes:
        params: the robot (the base's).
        base, clock, odometry: the :class:`HardwareBase`.
        lidar: the :class:`HardwareLidar`.
    """

    def __init__(self, base: HardwareBase, lidar: HardwareLidar) -> None:
        self.params = base.params
        self.base = base
        self.clock = base
        self.odometry = base
        self.lidar = lidar

    @classmethod
    def open(cls, lidar_url: str, base_url: str, **kwargs) -> HardwareBackend:
        """Open both ports (:func:`open_backend`)."""
        return cls(*open_backend(lidar_url, base_url, **kwargs))

    def close(self) -> None:
        """Stop both motors and close both ports, whatever state they are in."""
        try:
            self.base.close()
        finally:
            self.lidar.s300.close()

    def __enter__(self) -> HardwareBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_backend(
    lidar_url: str,
    base_url: str,
    *,
    params: RobotParameters | None = None,
    lidar_baudrate: int = 500_000,
    protective_distance_m: float = 0.35,
) -> tuple[HardwareBase, HardwareLidar]:
    """Open the S300 and the Arduino base and wire them into a backend."""
    arduino = ArduinoBase.open(base_url)
    try:
        s300 = S300.open(lidar_url, lidar_baudrate)
    except BaseException:
        arduino.close()
        raise
    base = HardwareBase(arduino, params)
    return base, HardwareLidar(s300, base, protective_distance_m=protective_distance_m)
