"""The robot system (thesis 3.5.2): a backend driven by a sensing clock and a mover.

:class:`RobotSystem` composes the three parts of a robot that explores:

* a :class:`~reflex_gym.backend.Backend`: the simulated robot
  (:class:`~reflex_gym.sim.backend.SimBackend`) or the real one
  (:class:`~reflex_gym.hardware.backend.HardwareBackend`); the robot system knows only the
  contract;
* a :class:`~reflex_gym.motion.sensing.SensingClock`: scan, localize and map on the scanner's
  40 ms tick (every scan localized in full fidelity; the exact odometry and a scan per stop in
  fast and kinematic fidelity, for training);
* a :class:`~reflex_gym.motion.mover.Mover`: the thesis's look-around and moves (turn, home,
  stop, drive, stop; around obstacles over the known free space); in kinematic fidelity a
  :class:`~reflex_gym.motion.kinematic.KinematicMover`, the same moves with the robot put
  where they take it (no physics; simulation only).

Time is the backend's: simulated in simulation, real on the robot.
"""

from __future__ import annotations

import numpy as np

from reflex_gym.backend import Backend
from reflex_gym.geometry import Pose2D
from reflex_gym.localization import LocalizationResult, ReflectorLocalizer
from reflex_gym.mapping.occupancy import OccupancyGrid
from reflex_gym.motion.kinematic import KinematicMover
from reflex_gym.motion.mover import Mover, MoveReport
from reflex_gym.motion.sensing import FIDELITIES, SensingClock, SensingRecorder
from reflex_gym.robot import RobotParameters

__all__ = ["FIDELITIES", "MoveReport", "RobotSystem"]


class RobotSystem:
    """A robot with its scanner, localization and map, moving the thesis's way.

    Args:
        backend: the robot (simulated or real).
        fidelity: ``"full"`` (every scan localized, control on the localized pose),
            ``"fast"`` (exact odometry, a scan per stop and per stretch driven; simulator
            only) or ``"kinematic"`` (as fast, the moves put in closed form instead of the
            physics: :mod:`reflex_gym.motion.kinematic`; simulator only).
        map_size_cells, map_resolution_m: the occupancy grid (the map frame at its centre).
        stop_s: the thesis's 5 s stops.
        map_while_moving: also map while driving and mark the swept footprint free
            (:class:`~reflex_gym.motion.mover.Mover`).
        recorder: a flight recorder (:class:`~reflex_gym.motion.sensing.SensingRecorder`)
            that hears every scan, localization and map update; with a ``wrap_base(base,
            time_fn)`` method it also gets the base commands.
        grow_map: the grid grows when the known area nears its edge
            (:class:`~reflex_gym.motion.sensing.SensingClock`; on the robot).
        map_rule: the map's update rule, ``"thesis"`` (default: the thesis's, lines from
            cell centre to cell centre, hits never cleared) or ``"evidence"`` (a cell's hits
            against the beams that crossed it); :class:`~reflex_gym.mapping.occupancy.OccupancyGrid`.

    The first scan is taken here: it fixes the map frame (the sensor pose of the first scan).
    """

    def __init__(
        self,
        backend: Backend,
        *,
        fidelity: str = "full",
        map_size_cells: int = 800,
        map_resolution_m: float = 0.05,
        stop_s: float = 5.0,
        map_while_moving: bool = True,
        recorder: SensingRecorder | None = None,
        grow_map: bool = False,
        map_rule: str = "thesis",
    ) -> None:
        self.backend = backend
        self.sensing = SensingClock(
            backend,
            fidelity=fidelity,
            map_size_cells=map_size_cells,
            map_resolution_m=map_resolution_m,
            recorder=recorder,
            grow_map=grow_map,
            map_rule=map_rule,
        )
        base = backend.base
        if recorder is not None and hasattr(recorder, "wrap_base"):
            base = recorder.wrap_base(base, lambda: self.sensing.time_s)  # logs every command
        mover = KinematicMover if fidelity == "kinematic" else Mover
        self.mover = mover(
            self.sensing,
            base,
            backend.odometry,
            stop_s=stop_s,
            map_while_moving=map_while_moving,
        )
        self.sensing.first_scan()

    # -- what the env and the jobs read --------------------------------------------------------
    @property
    def fidelity(self) -> str:
        """``"full"``, ``"fast"`` or ``"kinematic"``."""
        return self.sensing.fidelity

    @property
    def params(self) -> RobotParameters:
        """The robot's parameters (the backend's)."""
        return self.backend.params

    @property
    def stop_s(self) -> float:
        """The thesis's stops, seconds."""
        return self.mover.stop_s

    @property
    def grid(self) -> OccupancyGrid:
        """The occupancy grid (map frame)."""
        return self.sensing.grid

    @property
    def localizer(self) -> ReflectorLocalizer:
        """The reflector localizer."""
        return self.sensing.localizer

    @property
    def last_localization(self) -> LocalizationResult | None:
        """The newest localization result (full fidelity)."""
        return self.sensing.last_localization

    @property
    def map_in_world(self) -> Pose2D:
        """The map frame (the first sensor pose) in the odometry frame: the world frame in
        simulation, the start of the dead reckoning on the robot."""
        return self.sensing.map_in_world

    @property
    def trajectory(self) -> list[tuple[float, float]]:
        """The robot centre's path in the map frame (the truth in simulation, the localized
        path on the robot), a point per centimetre or more."""
        return self.sensing.trajectory

    @property
    def timings(self) -> dict[str, float]:
        """Wall-clock seconds spent per stage (motion, scans, localization, map)."""
        return self.sensing.timings

    @property
    def scans_taken(self) -> int:
        """Scans read from the lidar so far."""
        return self.sensing.scans_taken

    @property
    def time_s(self) -> float:
        """The backend's time, seconds."""
        return self.sensing.time_s

    @property
    def localization_status(self) -> str:
        """The last localization status ("ok", "degraded", ...; "truth" in fast fidelity)."""
        return self.sensing.localization_status

    def robot_pose_map(self) -> Pose2D:
        """The robot centre's believed pose in the map frame."""
        return self.sensing.robot_pose_map()

    def sensor_pose_map(self) -> Pose2D:
        """The sensor pose the robot believes (localized in full fidelity)."""
        return self.sensing.sensor_pose_map()

    def odometry_sensor_pose_map(self) -> Pose2D:
        """The sensor pose from the odometry, map frame (the truth in simulation)."""
        return self.sensing.odometry_sensor_pose_map()

    def clearance(self) -> np.ndarray:
        """Clearance map of the current grid, cached until the map changes."""
        return self.sensing.clearance()

    # -- what the robot does -------------------------------------------------------------------
    def initial_lookaround(self) -> MoveReport:
        """Thesis 3.5.2.1: home, forward 1 m, turn 90 degrees clockwise, update the map."""
        return self.mover.initial_lookaround()

    def move_to(self, target_xy: tuple[float, float], goal_tolerance_m: float = 0.15) -> MoveReport:
        """Go to ``target_xy`` (map frame, metres) the thesis's way; never raises for bad
        targets (the report's ``reason`` says why it did not go)."""
        return self.mover.move_to(target_xy, goal_tolerance_m)
