"""The backend contract: everything the robot system needs from a robot, simulated or real.

The robot system (:mod:`reflex_gym.motion.robot_system`) drives a :class:`Backend` and touches
nothing else of it. A backend is five things:

* :attr:`Backend.params`: the robot's dimensions and speeds (:class:`RobotParameters`);
* :attr:`Backend.clock` (:class:`Clock`): the time, and letting time pass with the motors as
  commanded. Simulated time in the simulator (the scanner's 40 ms period is the tick),
  real (monotonic) seconds on the robot;
* :attr:`Backend.odometry` (:class:`Odometry`): the base's own pose estimate of the robot
  centre, the commanded motion, the distance driven, contacts and protective stops. The
  simulator's odometry is exact (the truth, in the world frame; ``exact`` is ``True``); the
  robot's is dead reckoning from the commands, from where it started (it has no wheel
  encoders; localization corrects it);
* :attr:`Backend.base` (:class:`Base`): the Arduino firmware's command set, the same in the
  simulator;
* :attr:`Backend.lidar` (:class:`Lidar`): the S300's newest scan, in the sensor frame.

:class:`~reflex_gym.sim.backend.SimBackend` (the pymunk base and a simulated S300 mounted on
it) and :class:`~reflex_gym.hardware.backend.HardwareBackend` (the S300 and the Arduino over
serial ports) implement it; ``tests/test_backend_contract.py`` holds the tests every backend
passes. Units: metres, radians, seconds; poses are REP-103 (x forward, y left,
counter-clockwise positive).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from reflex_gym.geometry import Pose2D
from reflex_gym.robot import RobotParameters
from reflex_gym.scan import Scan

__all__ = ["Backend", "Base", "BaseStatus", "Clock", "KinematicBase", "Lidar", "Odometry"]


@runtime_checkable
class Lidar(Protocol):
    """A source of S300 scans in the sensor frame."""

    #: Seconds between two scans (0.04 s for the S300).
    scan_period_s: float

    def read_scan(self) -> Scan:
        """Return the newest complete scan (blocking until one is available)."""
        ...


@dataclass(frozen=True)
class BaseStatus:
    """What the base reports (the Arduino's status reply; the simulator reports the same).

    Attributes:
        left_limit, right_limit: the steering limit switches (full lock turning left / right).
        centred: the infrared centre mark sees the steering.
        homing: a homing run is in progress.
        drive: the drive command, -1 (full reverse) .. 1 (full forward).
        steering: the steering motor: +1 moving towards the left lock, -1 towards the right
            lock, 0 stopped.
        last_error: the last error ("" when none), e.g. "homing timeout".
    """

    left_limit: bool
    right_limit: bool
    centred: bool
    homing: bool
    drive: float
    steering: int
    last_error: str = ""


@runtime_checkable
class Base(Protocol):
    """The robot base's low-level command set (the Arduino firmware takes the same)."""

    def home_steering(self) -> None:
        """Start moving the steering to the centre mark; ``status().homing`` until done."""
        ...

    def set_drive(self, command: float) -> None:
        """Drive motor command in -1 .. 1 (fraction of full PWM; negative = reverse)."""
        ...

    def set_steer(self, direction: int) -> None:
        """Steering motor: +1 towards the left lock (the robot turns left, REP-103 positive),
        -1 towards the right lock, 0 stop. The limit switches stop it at full lock."""
        ...

    def stop(self) -> None:
        """Stop both motors now."""
        ...

    def status(self) -> BaseStatus:
        """The switches, homing state, motor commands and last error."""
        ...


@runtime_checkable
class Clock(Protocol):
    """The backend's time."""

    @property
    def time_s(self) -> float:
        """Seconds since the backend started (simulated or real)."""
        ...

    def wait(self, duration_s: float) -> None:
        """Let ``duration_s`` seconds pass with the motors as commanded (the robot moves if
        they run). ``ValueError`` unless finite and >= 0."""
        ...


@runtime_checkable
class Odometry(Protocol):
    """The base's own estimate of where it is and what its motors do."""

    #: True when :attr:`pose` is exact (a simulator's truth): fast fidelity may control on it
    exact: bool

    @property
    def pose(self) -> Pose2D:
        """The robot centre in the odometry frame (the simulator: the world frame; the robot:
        the pose it started at is the origin)."""
        ...

    @property
    def distance_m(self) -> float:
        """Path length the robot centre has driven since the backend started, metres."""
        ...

    @property
    def collisions(self) -> int:
        """Contacts (the simulator) or protective stops (the robot) so far; each stops the
        drive with ``last_error == "collision"``."""
        ...

    @property
    def drive_command(self) -> float:
        """The drive command in effect, -1 .. 1 (0 after a contact or a stop)."""
        ...

    @property
    def steer_angle_rad(self) -> float:
        """The steering angle (the robot: estimated from the motor's running time and reset
        by the limit switches and the centre mark), positive turning left."""
        ...

    @property
    def last_error(self) -> str:
        """ "collision" after a contact or protective stop until the next drive command, else
        the base's last error ("" when none)."""
        ...

    def commanded_motion(self, duration_s: float) -> Pose2D:
        """The robot-frame displacement of the centre that the commands in effect give in
        ``duration_s`` seconds (odometry from the commands)."""
        ...


@runtime_checkable
class Backend(Protocol):
    """A robot the robot system can drive (module docstring)."""

    params: RobotParameters
    clock: Clock
    odometry: Odometry
    base: Base
    lidar: Lidar

    def close(self) -> None:
        """Stop the motors and release the devices (nothing to release in the simulator)."""
        ...


@runtime_checkable
class KinematicBase(Protocol):
    """A simulated base that can also be put where a move would take it, without running
    its physics: what the kinematic fidelity needs (:mod:`reflex_gym.motion.kinematic`). Only
    a simulator has it; the robot's base is driven by its motors."""

    def place(
        self, pose: Pose2D, *, duration_s: float, distance_m: float, steer_angle_rad: float
    ) -> bool:
        """Put the robot centre at ``pose`` (odometry frame, the world's in simulation),
        ``duration_s`` seconds and ``distance_m`` metres of path later, its steering at
        ``steer_angle_rad``, the motors stopped. If the body would overlap a wall or an
        obstacle there, it stops at the last pose on the way there that fits (the share of
        the time and path passing), the contact is counted (``collisions``, ``last_error ==
        "collision"``) and the answer is False."""
        ...
