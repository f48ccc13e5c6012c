"""The simulated robot as a backend: the pymunk base and a simulated S300 mounted on it.

:class:`SimBackend` implements :class:`reflex_gym.backend.Backend`: the clock, the exact
odometry and the base commands are the :class:`~reflex_gym.sim.base.SimulatedBase`'s; the
lidar is a :class:`MountedS300`, a :class:`~reflex_gym.sim.s300.SimulatedS300` that scans
from wherever the base stands, at the base's simulated time. The robot system sees only the
contract, so the same moves, stops and localization run here and on the robot.
"""

from __future__ import annotations

import math

from reflex_gym.robot import RobotParameters
from reflex_gym.scan import S300_SCAN_PERIOD_S, Scan
from reflex_gym.sim.base import SimulatedBase
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.model import World

__all__ = ["MountedS300", "SimBackend", "StartPoseError"]


class StartPoseError(ValueError):
    """The world's start pose puts the robot inside a wall or an obstacle."""


class MountedS300:
    """A simulated S300 on a simulated base: :meth:`read_scan` scans from the base's pose
    (the sensor at ``params.sensor_mount`` on it) at the base's time. A
    :class:`~reflex_gym.backend.Lidar`."""

    scan_period_s: float = S300_SCAN_PERIOD_S

    def __init__(self, s300: SimulatedS300, base: SimulatedBase) -> None:
        self.s300 = s300
        self.base = base

    def read_scan(self) -> Scan:
        """The scan from where the base stands now (time stamped with the base's clock)."""
        return self.s300.scan_at(self.base.pose, self.base.time_s)


class SimBackend:
    """The simulated robot (module docstring); a :class:`reflex_gym.backend.Backend`.

    Args:
        world: the ground truth the base collides with and the scanner sees.
        params: the robot (default :class:`RobotParameters`).
        physics_dt_s: the base's physics step (0.04 s for full fidelity, 0.1 s for fast:
            the base integrates the commanded twist exactly at any step).
        noise: the scanner's noise model (default :class:`S300NoiseModel`).
        seed: seeds the scanner's noise.

    Raises:
        StartPoseError: the robot's body at the world's start pose overlaps a wall or an
            obstacle.
    """

    def __init__(
        self,
        world: World,
        params: RobotParameters | None = None,
        *,
        physics_dt_s: float = 0.04,
        noise: S300NoiseModel | None = None,
        seed: int | None = None,
    ) -> None:
        self.world = world
        self.params = params or RobotParameters()
        self.s300 = SimulatedS300(world, noise=noise, mount=self.params.sensor_mount, seed=seed)
        self.sim_base = SimulatedBase(world, self.params, physics_dt_s=physics_dt_s)
        overlaps = self.sim_base.space.shape_query(self.sim_base.shape)
        if overlaps:
            st = world.start_pose
            raise StartPoseError(
                f"world {world.name!r}: the robot at the start pose (x {st.x_m:.2f} m, "
                f"y {st.y_m:.2f} m, heading {math.degrees(st.heading_rad):.1f} deg) overlaps "
                f"{len(overlaps)} wall or obstacle shape(s); move `start:` into free space with "
                f"room for the {self.params.length_m:.2f} x {self.params.width_m:.2f} m body"
            )
        #: the contract's parts: the base is its own clock and (exact) odometry
        self.clock = self.sim_base
        self.odometry = self.sim_base
        self.base = self.sim_base
        self.lidar = MountedS300(self.s300, self.sim_base)

    def close(self) -> None:
        """Stop both motors (nothing else to release)."""
        self.sim_base.stop()
