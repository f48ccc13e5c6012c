"""The sensing clock: scan, localize and map on the scanner's 40 ms tick.

:class:`SensingClock` owns what the robot knows: the occupancy grid, the reflector localizer,
the map frame (the sensor pose of the first scan) and the path driven. It advances the
backend's clock and, per tick and depending on the fidelity, reads a scan, localizes it and
integrates it into the map:

* ``fidelity="full"``: every scan goes through the reflector localizer (the commanded motion
  is the prediction), and the pose estimate used for control and mapping is the localized
  one;
* ``fidelity="fast"``: no localization; the pose is the backend's exact odometry (the
  simulator's truth), and the mover asks for scans only at the stops and at the end of each
  stretch driven;
* ``fidelity="kinematic"``: as fast, and the robot is put where each move takes it without
  running the physics (:meth:`SensingClock.place`, a
  :class:`~reflex_gym.backend.KinematicBase`; :mod:`reflex_gym.motion.kinematic`).

While the robot moves, the cells under its body are marked free (the 270 degree scanner never
sees behind itself, and a K-turn reverses into that space). The clock never commands a
motor: the :class:`~reflex_gym.motion.mover.Mover` does.
"""

from __future__ import annotations

import math
import time
from typing import Any, Protocol

import numpy as np

from reflex_gym.backend import Backend, KinematicBase
from reflex_gym.geometry import Pose2D
from reflex_gym.localization import LocalizationStatus, LocalizerConfig, ReflectorLocalizer
from reflex_gym.localization.matching import poses_differ
from reflex_gym.mapping.clearance import ClearanceCache
from reflex_gym.mapping.occupancy import MAX_GRID_CELLS, OccupancyGrid
from reflex_gym.scan import S300_SCAN_PERIOD_S, Scan

__all__ = ["FIDELITIES", "SensingClock", "SensingRecorder", "mark_footprint"]

FIDELITIES = ("full", "fast", "kinematic")


#: how far the localized pose may be off when cells under the body are cleared, m
FOOTPRINT_POSE_MARGIN_M = 0.05
#: after a collision, unknown cells this close to the body's outline are marked occupied, m
CONTACT_RING_M = 0.1
#: with ``grow_map``, the map grows when a scan changes a cell this close to its edge, m ...
MAP_GROW_MARGIN_M = 2.0
#: ... by this much on every side (rounded up to 16 cells: a size that was a multiple of 32
#: stays one), m
MAP_GROW_STEP_M = 10.0


def mark_footprint(grid: OccupancyGrid, robot_pose: Pose2D, params, fidelity: str) -> None:
    """Mark the cells under the robot's body free in ``grid`` (``robot_pose``: the robot
    centre in the map frame). Occupied cells wholly inside the body (half a cell in from its
    outline, and in full fidelity the pose's uncertainty, :data:`FOOTPRINT_POSE_MARGIN_M`)
    are cleared too: nothing stands where the body is, so they are wrong marks, such as a
    door's jamb drawn a cell too far into the opening."""
    p = params
    pose = robot_pose
    grid.mark_free_rectangle(pose.x_m, pose.y_m, pose.heading_rad, p.length_m, p.width_m)
    pose_margin = FOOTPRINT_POSE_MARGIN_M if fidelity == "full" else 0.0
    inset = grid.resolution_m / 2 + pose_margin
    if p.length_m > 2 * inset and p.width_m > 2 * inset:
        grid.mark_free_rectangle(
            pose.x_m,
            pose.y_m,
            pose.heading_rad,
            p.length_m - 2 * inset,
            p.width_m - 2 * inset,
            clear_occupied=True,
        )


class SensingRecorder(Protocol):
    """What a flight recorder hears from the sensing clock (times: the backend's, s). The
    events are enough to rebuild the map: each scan read, each localization (with its motion
    prior), each map update and footprint (with the pose used and the odometry's)."""

    def scan(self, scan: Scan, time_s: float) -> int:
        """A scan was read; returns its index in the log."""

    def localized(self, index: int, motion: Pose2D | None, result: Any, time_s: float) -> None:
        """Scan ``index`` was localized with this motion prior (None: the first scan)."""

    def mapped(self, index: int, pose: Pose2D, odometry_pose: Pose2D, time_s: float) -> None:
        """Scan ``index`` went into the map at ``pose`` (the sensor, map frame)."""

    def footprint(self, sensor_pose: Pose2D, odometry_pose: Pose2D, time_s: float) -> None:
        """The body's cells were marked free, the sensor at ``sensor_pose``."""

    def grown(self, pad_cells: int, time_s: float) -> None:
        """The map grew by ``pad_cells`` on every side (:meth:`OccupancyGrid.grow`)."""


class SensingClock:
    """Scans, localization and the map on the backend's clock (module docstring).

    Args:
        backend: the robot (simulated or real).
        fidelity: ``"full"``, ``"fast"`` or ``"kinematic"``; fast needs exact odometry (the
            simulator), kinematic also a base that can be placed
            (:class:`~reflex_gym.backend.KinematicBase`).
        map_size_cells, map_resolution_m: the occupancy grid (the map frame at its centre).
        grow_map: let the grid grow when the known area nears its edge (on the robot, where
            no world says how big the floor is): when a scan changes a cell within
            :data:`MAP_GROW_MARGIN_M` of an edge, :data:`MAP_GROW_STEP_M` more on every side
            (up to :data:`~reflex_gym.mapping.occupancy.MAX_GRID_CELLS`), and the scan goes
            into the grown grid again (what lay past the old edge is kept). The map frame
            stays at the grid's centre; ``grid.shape`` tells the size now.
        map_rule: the grid's update rule, ``"thesis"`` (default) or ``"evidence"``
            (:class:`~reflex_gym.mapping.occupancy.OccupancyGrid`).

    Attributes:
        grid: the occupancy grid (map frame).
        localizer: the reflector localizer (full fidelity).
        map_in_world: the map frame in the odometry frame (the world frame in simulation).
        trajectory: the robot centre's path in the map frame, a point per centimetre or more
            (the truth in simulation, the localized path on the robot).
        timings: wall-clock seconds spent per stage (motion, scans, localization, map).
        localization_counts: full fidelity: scans localized per status ("ok", "degraded",
            "lost", ...).
        max_localization_error_m: the largest distance between the localized sensor
            position and the odometry's (the truth in simulation), metres.
    """

    def __init__(
        self,
        backend: Backend,
        *,
        fidelity: str = "full",
        map_size_cells: int = 800,
        map_resolution_m: float = 0.05,
        recorder: SensingRecorder | None = None,
        grow_map: bool = False,
        map_rule: str = "thesis",
    ) -> None:
        if fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
        if fidelity != "full" and not backend.odometry.exact:
            raise ValueError(
                f"fidelity={fidelity!r} controls on exact odometry, which only a simulator has; "
                "a robot needs fidelity='full' (it localizes)"
            )
        if fidelity == "kinematic" and not isinstance(backend.base, KinematicBase):
            raise ValueError(
                "fidelity='kinematic' puts the robot where each move takes it, which needs a "
                f"base with place() (a simulator's); {type(backend.base).__name__} has none"
            )
        self.backend = backend
        self.fidelity = fidelity
        #: hears every scan, localization and map update (a flight recorder), or None
        self.recorder = recorder
        self._scan_index = -1
        self.params = backend.params
        self.clock = backend.clock
        self.odometry = backend.odometry
        self.lidar = backend.lidar
        self.localizer = ReflectorLocalizer(config=LocalizerConfig(init_scans=1))
        self.grid = OccupancyGrid(map_size_cells, map_size_cells, map_resolution_m, rule=map_rule)
        self.grow_map = bool(grow_map)
        #: how often the grid grew (``grow_map``)
        self.map_growths = 0
        # the map frame: the sensor pose of the first scan, in the odometry (world) frame
        self.map_in_world = self.odometry.pose.compose(self.params.sensor_mount)
        self._to_map = self.map_in_world.inverse()
        self._mount_inverse = self.params.sensor_mount.inverse()
        # the last poses computed (odometry_sensor_pose_map, robot_pose_map) and what they
        # were computed from
        self._odometry_key: tuple[float, float, int] | None = None
        self._odometry_sensor_pose: Pose2D | None = None
        self._robot_pose_of: Pose2D | None = None
        self._robot_pose: Pose2D | None = None
        self.last_localization = None
        self.scans_taken = 0
        self.localization_counts: dict[str, int] = {}
        self.max_localization_error_m = 0.0
        self.timings: dict[str, float] = dict.fromkeys(
            ("motion", "scans", "localization", "map"), 0.0
        )
        self._clearance = ClearanceCache(self.grid)
        self._footprint_pose: Pose2D | None = None
        self.trajectory: list[tuple[float, float]] = [self._path_xy()]

    # -- frames and estimates -----------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """The backend's time, seconds."""
        return self.clock.time_s

    def odometry_sensor_pose_map(self) -> Pose2D:
        """The sensor's pose in the map frame from the odometry (the truth in simulation).
        Computed again only when the backend's time, the distance driven or the contacts
        changed since the last call (the robot moves only as time passes; the mover asks for
        the pose several times per tick)."""
        odo = self.odometry
        key = (self.clock.time_s, odo.distance_m, odo.collisions)
        if key != self._odometry_key:
            self._odometry_key = key
            self._odometry_sensor_pose = self._to_map.compose(
                odo.pose.compose(self.params.sensor_mount)
            )
        return self._odometry_sensor_pose

    def sensor_pose_map(self) -> Pose2D:
        """The sensor pose the robot believes (localized in full fidelity)."""
        if self.fidelity == "full" and self.localizer.pose is not None:
            return self.localizer.pose
        return self.odometry_sensor_pose_map()

    def robot_pose_map(self) -> Pose2D:
        """The robot centre's believed pose in the map frame."""
        sensor = self.sensor_pose_map()
        if sensor is not self._robot_pose_of:
            self._robot_pose_of = sensor
            self._robot_pose = sensor.compose(self._mount_inverse)
        return self._robot_pose

    @property
    def localization_status(self) -> str:
        """The last localization status ("ok", "degraded", ...; "truth" in fast and
        kinematic fidelity)."""
        if self.fidelity != "full":
            return "truth"
        return self.last_localization.status.value if self.last_localization else "none"

    def lost(self) -> bool:
        """Full fidelity and the last localization is lost or ambiguous."""
        return (
            self.fidelity == "full"
            and self.last_localization is not None
            and self.last_localization.status
            in (LocalizationStatus.LOST, LocalizationStatus.AMBIGUOUS)
        )

    def clearance(self) -> np.ndarray:
        """Clearance map of the current grid (:func:`~reflex_gym.mapping.clearance.
        clearance_map`) capped at :data:`~reflex_gym.mapping.clearance.CLEARANCE_CAP_M`,
        kept up to date round the cells each update changes
        (:class:`~reflex_gym.mapping.clearance.ClearanceCache`)."""
        return self._clearance()

    def clearance_narrowed_box(self) -> tuple[int, int, int, int] | None:
        """Where the free space may have narrowed since :meth:`clearance` last computed its
        map (:meth:`~reflex_gym.mapping.clearance.ClearanceCache.narrowed_box`: a box of
        cells, or ``None`` when nowhere)."""
        return self._clearance.narrowed_box()

    # -- the clock ------------------------------------------------------------------------------
    def first_scan(self) -> None:
        """The first scan: it fixes the localizer's map frame and starts the map."""
        scan = self.scan()
        if self.fidelity == "full":
            self._localize(scan, None)
        self.map(scan)

    def _localize(self, scan: Scan, motion: Pose2D | None) -> None:
        """Localize ``scan`` (``motion``: the sensor's displacement since the last scan),
        timed, counted by status and told to the recorder."""
        t = time.perf_counter()
        self.last_localization = self.localizer.update(scan, motion)
        self.timings["localization"] += time.perf_counter() - t
        self._count_localization()
        if self.recorder is not None:
            self.recorder.localized(self._scan_index, motion, self.last_localization, self.time_s)

    def _count_localization(self) -> None:
        """Count the last localization's status and its distance from the odometry's pose."""
        status = self.last_localization.status.value
        self.localization_counts[status] = self.localization_counts.get(status, 0) + 1
        if self.localizer.pose is not None and self.odometry.exact:
            got, true = self.localizer.pose, self.odometry_sensor_pose_map()
            err = math.hypot(got.x_m - true.x_m, got.y_m - true.y_m)
            self.max_localization_error_m = max(self.max_localization_error_m, err)

    def scan(self) -> Scan:
        """Read the lidar's next scan."""
        t = time.perf_counter()
        s = self.lidar.read_scan()
        self.scans_taken += 1
        self.timings["scans"] += time.perf_counter() - t
        if self.recorder is not None:
            self._scan_index = self.recorder.scan(s, self.time_s)
        return s

    def map(self, scan: Scan) -> None:
        """Integrate ``scan`` at the believed sensor pose and mark the body's cells free."""
        t = time.perf_counter()
        pose = self.sensor_pose_map()
        if self.recorder is not None:
            self.recorder.mapped(
                self._scan_index, pose, self.odometry_sensor_pose_map(), self.time_s
            )
        version = self.grid.version
        self.grid.update(scan, pose)
        while self.grow_map and self.grid.version != version:
            if not self._grow_if_near_edge(self.grid.changed_since(version)):
                break
            # the scan again, into the grown grid: what lay past the old edge is kept
            if self.recorder is not None:
                self.recorder.mapped(
                    self._scan_index, pose, self.odometry_sensor_pose_map(), self.time_s
                )
            version = self.grid.version
            self.grid.update(scan, pose)
        self.clear_footprint()
        self.timings["map"] += time.perf_counter() - t

    def _grow_if_near_edge(self, changed: tuple[int, int, int, int] | None) -> bool:
        """Grow the grid (``grow_map``) when the cells a scan changed (``changed``, their
        box) come within :data:`MAP_GROW_MARGIN_M` of its edge; whether it grew."""
        g = self.grid
        h, w = g.shape
        m = int(math.ceil(MAP_GROW_MARGIN_M / g.resolution_m))
        if changed is None:  # not known: the whole known window
            rows, cols = g.known_window(margin_cells=0)
            changed = (rows.start, rows.stop - 1, cols.start, cols.stop - 1)
        r0, r1, c0, c1 = changed
        if r0 >= m and c0 >= m and h - 1 - r1 >= m and w - 1 - c1 >= m:
            return False
        step = 16 * int(math.ceil(MAP_GROW_STEP_M / g.resolution_m / 16))
        pad = min(step, (MAX_GRID_CELLS - max(h, w)) // 2)
        if pad <= 0:
            return False  # as large as a grid gets
        g.grow(pad)
        self.map_growths += 1
        if self.recorder is not None:
            self.recorder.grown(pad, self.time_s)
        return True

    def advance(self, duration_s: float) -> None:
        """Let ``duration_s`` pass on the backend (the robot moves as commanded) and extend
        the trajectory."""
        t = time.perf_counter()
        moved0 = self.odometry.distance_m
        self.clock.wait(duration_s)  # the simulator runs physics only while a motor runs
        self.timings["motion"] += time.perf_counter() - t
        if self.odometry.distance_m == moved0:
            return
        self._extend_path(*self._path_xy())

    def _extend_path(self, x: float, y: float) -> None:
        """Add ``(x, y)`` (map frame) to the trajectory: a point every centimetre or more."""
        lx, ly = self.trajectory[-1]
        if (x - lx) ** 2 + (y - ly) ** 2 >= 1e-4:
            self.trajectory.append((x, y))

    def place(
        self,
        robot_pose_map: Pose2D,
        *,
        duration_s: float,
        distance_m: float,
        steer_angle_rad: float,
        path_xy: list[tuple[float, float]] | None = None,
    ) -> bool:
        """Kinematic fidelity: the robot centre to ``robot_pose_map`` (map frame) without
        physics, ``duration_s`` seconds and ``distance_m`` metres later, the steering at
        ``steer_angle_rad`` (:meth:`~reflex_gym.backend.KinematicBase.place`); ``path_xy``:
        points the centre passed on the way (map frame), for the trajectory. False if the
        body would overlap a wall or an obstacle there: it stays, a contact counted."""
        t = time.perf_counter()
        ok = self.backend.base.place(
            self.map_in_world.compose(robot_pose_map),
            duration_s=duration_s,
            distance_m=distance_m,
            steer_angle_rad=steer_angle_rad,
        )
        self.timings["motion"] += time.perf_counter() - t
        if ok:
            # the poses are known: the caches of odometry_sensor_pose_map / robot_pose_map
            odo = self.odometry
            self._odometry_key = (self.clock.time_s, odo.distance_m, odo.collisions)
            self._odometry_sensor_pose = robot_pose_map.compose(self.params.sensor_mount)
            self._robot_pose_of = self._odometry_sensor_pose
            self._robot_pose = robot_pose_map
            for x, y in (*(path_xy or ()), (robot_pose_map.x_m, robot_pose_map.y_m)):
                self._extend_path(x, y)
        else:  # stopped short, where the body touched
            self.trajectory.append(self._path_xy())
        return ok

    def idle(self, duration_s: float) -> None:
        """Let ``duration_s`` pass without scanning (the fast fidelity's stops)."""
        self.clock.wait(duration_s)

    def _path_xy(self) -> tuple[float, float]:
        if not self.odometry.exact:  # no truth on the robot: the localized path
            r = self.robot_pose_map()
            return (r.x_m, r.y_m)
        p = self._to_map.compose(self.odometry.pose)
        return (p.x_m, p.y_m)

    def clear_footprint(self) -> None:
        """The cells under the robot are free (the scanner cannot see behind itself). Skipped
        while the robot has not moved 2 cm or turned 2 degrees since the last time."""
        pose = self.robot_pose_map()
        last = self._footprint_pose
        if last is not None and not poses_differ(pose, last, 0.02, math.radians(2.0)):
            return
        self._footprint_pose = pose
        if self.recorder is not None:
            self.recorder.footprint(
                self.sensor_pose_map(), self.odometry_sensor_pose_map(), self.time_s
            )
        mark_footprint(self.grid, pose, self.params, self.fidelity)

    def mark_contact(self) -> int:
        """After a collision: the unknown cells within :data:`CONTACT_RING_M` of the body's
        outline become occupied (what the body touched is where the scanner has not looked:
        behind it). Returns how many cells."""
        pose = self.robot_pose_map()
        p = self.params
        return self.grid.mark_unknown_ring_occupied(
            pose.x_m, pose.y_m, pose.heading_rad, p.length_m, p.width_m, CONTACT_RING_M
        )

    def tick(self, scan: bool, map_update: bool) -> None:
        """Advance one scanner period; scan, localize and map as asked."""
        commanded = self.odometry.commanded_motion(S300_SCAN_PERIOD_S)
        self.advance(S300_SCAN_PERIOD_S)
        if not scan:
            return
        s = self.scan()
        if self.fidelity == "full":
            mount = self.params.sensor_mount
            self._localize(s, self._mount_inverse.compose(commanded).compose(mount))
        if map_update:
            self.map(s)

    def hold(self, duration_s: float, map_update: bool = True) -> None:
        """Stand still for ``duration_s`` (the thesis's stops; the motors must be stopped),
        updating the map.

        Full fidelity localizes every scan and maps every fifth (5 Hz: scans from one pose
        differ only by noise, and the thesis's map thread runs beside localization); fast
        fidelity lets the time pass and takes one scan at the end."""
        n = max(1, int(round(duration_s / S300_SCAN_PERIOD_S)))
        if self.fidelity == "full":
            for k in range(n):
                self.tick(scan=True, map_update=map_update and k % 5 == 0)
        else:
            self.idle(S300_SCAN_PERIOD_S * (n - 1))
            self.tick(scan=True, map_update=map_update)
