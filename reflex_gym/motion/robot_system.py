"""The robot system (thesis 3.5.2.1, 3.5.2.4): scanner, base, localization and map on one clock.

Time is simulated; the scanner's 40 ms period is the clock: every tick the base moves 40 ms
and, depending on the fidelity, the scanner scans and localization runs.

* ``fidelity="full"``: every scan goes through the reflector localizer (with the commanded
  motion as the prediction), control uses the localized pose, and the map is built from the
  localized sensor pose: every fifth scan during the stops (5 Hz, 25 scans per 5 s stop) and,
  with ``map_while_moving``, every second scan while driving. Physics steps of 40 ms.
* ``fidelity="fast"``: the same motion, commands and stops, but no scans while moving, no
  localization (control and mapping use the true pose), one scan per stop and one at the end
  of each stretch driven; physics steps of 100 ms (the base integrates the commanded twist
  exactly at any step, so free motion is the same; contacts are found within 3 cm of travel).
  For training.

Moving to a target, the thesis's way: turn to face it (the car cannot turn on the spot: a
K-turn of short full-lock moves found by a search whose swept body outline stays in the known
free space, :mod:`reflex_gym.motion.turns`), home the steering, stop 5 s while the map updates,
drive straight, stop 5 s while the map updates. Targets a straight drive cannot reach safely
(occupied or unknown space within the robot's half width of the segment) get a path over the
known free space inflated by the robot's radius (:mod:`reflex_gym.motion.paths`); with none the
step ends without moving, with the reason.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.localization import LocalizationStatus, LocalizerConfig, ReflectorLocalizer
from reflex_gym.localization.matching import poses_differ
from reflex_gym.mapping.clearance import clearance_map, with_free_disk
from reflex_gym.mapping.grid_search import segment_is_clear
from reflex_gym.mapping.occupancy import FREE, OccupancyGrid
from reflex_gym.motion.paths import plan_path
from reflex_gym.motion.turns import facing_error, plan_turn
from reflex_gym.robot import RobotParameters, body_outline
from reflex_gym.scan import S300_SCAN_PERIOD_S
from reflex_gym.sim.base import SimulatedBase
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.model import World

__all__ = ["FIDELITIES", "MoveReport", "RobotSystem", "StartPoseError"]

FIDELITIES = ("full", "fast")
_HEADING_TOLERANCE_RAD = math.radians(2.0)
_SAFETY_MARGIN_M = 0.05


class StartPoseError(ValueError):
    """The world's start pose puts the robot inside a wall or an obstacle."""


@dataclass
class MoveReport:
    """What one move did.

    Attributes:
        reached: the robot ended within ``goal_tolerance_m`` of the target.
        reason: why the move ended ("reached", "no path ...", "collision", ...).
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


class RobotSystem:
    """The simulated robot with its scanner, localization and map.

    Args:
        world: ground truth.
        fidelity: ``"full"`` or ``"fast"`` (module docstring).
        params: the robot.
        map_size_cells, map_resolution_m: the occupancy grid (map frame at its centre).
        stop_s: the thesis's 5 s stops.
        seed: seeds the scanner's noise.
        noise: the scanner's noise model.
        base, sensor: a hardware backend (:mod:`hardware.backend`) instead of the simulated
            base and scanner; ``world`` may then be ``None``. The same moves, stops and
            localization run on the robot, in real time.
        map_while_moving: also map while driving (full fidelity: every scan; fast: a scan at
            the end of each stretch) and mark the swept footprint free. The thesis maps during
            its stops only; without this, the 270 degree scanner never sees the space behind
            the robot, and K-turns, which reverse, find no room.
    """

    def __init__(
        self,
        world: World | None,
        *,
        fidelity: str = "full",
        params: RobotParameters | None = None,
        map_size_cells: int = 800,
        map_resolution_m: float = 0.05,
        stop_s: float = 5.0,
        seed: int | None = None,
        noise: S300NoiseModel | None = None,
        map_while_moving: bool = True,
        base=None,
        sensor=None,
    ) -> None:
        if fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES}, got {fidelity!r}")
        self.world = world
        self.fidelity = fidelity
        self.params = params or RobotParameters()
        self.stop_s = stop_s
        self.map_while_moving = map_while_moving
        if (base is None) != (sensor is None):
            raise ValueError("give both base and sensor (a hardware backend), or neither")
        self._hardware = base is not None
        if base is not None:
            if fidelity != "full":
                raise ValueError("a hardware backend needs fidelity='full' (it localizes)")
            self.sensor, self.base = sensor, base
        else:
            if world is None:
                raise ValueError("a simulated robot needs a world")
            self.sensor = SimulatedS300(
                world, noise=noise, mount=self.params.sensor_mount, seed=seed
            )
            self.base = SimulatedBase(
                world, self.params, physics_dt_s=0.04 if fidelity == "full" else 0.1
            )
        overlaps = self.base.space.shape_query(self.base.shape) if base is None else []
        if overlaps:
            st = world.start_pose
            raise StartPoseError(
                f"world {world.name!r}: the robot at the start pose (x {st.x_m:.2f} m, "
                f"y {st.y_m:.2f} m, heading {math.degrees(st.heading_rad):.1f} deg) overlaps "
                f"{len(overlaps)} wall or obstacle shape(s); move `start:` into free space with "
                f"room for the {self.params.length_m:.2f} x {self.params.width_m:.2f} m body"
            )
        self.localizer = ReflectorLocalizer(config=LocalizerConfig(init_scans=1))
        self.grid = OccupancyGrid(map_size_cells, map_size_cells, map_resolution_m)
        # the map frame: the sensor pose of the first scan, in the world frame
        self.map_in_world = self.base.pose.compose(self.params.sensor_mount)
        self._to_map = self.map_in_world.inverse()
        self.last_localization = None
        self.scans_taken = 0
        #: wall-clock seconds spent per stage (motion, scans, localization, map), for profiling
        self.timings: dict[str, float] = dict.fromkeys(
            ("motion", "scans", "localization", "map"), 0.0
        )
        self._clearance: tuple[int, np.ndarray] | None = None  # (grid version, map)
        self._footprint_pose: Pose2D | None = None
        self._ticks_moving = 0
        #: the robot centre's true path in the map frame, a point per centimetre or more
        #: (on the robot: the localized path)
        self.trajectory: list[tuple[float, float]] = [self._true_xy()]
        self._first_scan()

    # -- frames and estimates -----------------------------------------------------------------
    def true_sensor_pose_map(self) -> Pose2D:
        """The sensor's true pose in the map frame."""
        return self._to_map.compose(self.base.pose.compose(self.params.sensor_mount))

    def sensor_pose_map(self) -> Pose2D:
        """The sensor pose the robot system believes (localized in full fidelity)."""
        if self.fidelity == "full" and self.localizer.pose is not None:
            return self.localizer.pose
        return self.true_sensor_pose_map()

    def robot_pose_map(self) -> Pose2D:
        """The robot centre's believed pose in the map frame."""
        return self.sensor_pose_map().compose(self.params.sensor_mount.inverse())

    @property
    def time_s(self) -> float:
        """Simulated time."""
        return self.base.time_s

    @property
    def localization_status(self) -> str:
        """The last localization status ("ok", "degraded", ...; "truth" in fast fidelity)."""
        if self.fidelity == "fast":
            return "truth"
        return self.last_localization.status.value if self.last_localization else "none"

    # -- the clock ------------------------------------------------------------------------------
    def _first_scan(self) -> None:
        scan = self._scan()
        if self.fidelity == "full":
            t = time.perf_counter()
            self.last_localization = self.localizer.update(scan)
            self.timings["localization"] += time.perf_counter() - t
        self._map(scan)

    def _scan(self):
        t = time.perf_counter()
        s = self.sensor.scan_at(self.base.pose, self.time_s)
        self.scans_taken += 1
        self.timings["scans"] += time.perf_counter() - t
        return s

    def _map(self, scan) -> None:
        t = time.perf_counter()
        self.grid.update(scan, self.sensor_pose_map())
        self._clear_footprint()
        self.timings["map"] += time.perf_counter() - t

    def _advance(self, duration_s: float) -> None:
        t = time.perf_counter()
        moved0 = self.base.distance_m
        self.base.idle(duration_s)  # physics only while a motor runs
        self.timings["motion"] += time.perf_counter() - t
        if self.base.distance_m == moved0:
            return
        x, y = self._true_xy()
        lx, ly = self.trajectory[-1]
        if (x - lx) ** 2 + (y - ly) ** 2 >= 1e-4:  # a point every centimetre or more
            self.trajectory.append((x, y))

    def _true_xy(self) -> tuple[float, float]:
        if self._hardware:  # no truth on the robot: the localized path
            r = self.robot_pose_map()
            return (r.x_m, r.y_m)
        p = self._to_map.compose(self.base.pose)
        return (p.x_m, p.y_m)

    def _clear_footprint(self) -> None:
        """The cells under the robot are free (the scanner cannot see behind itself). Skipped
        while the robot has not moved 2 cm or turned 2 degrees since the last time."""
        p = self.params
        pose = self.robot_pose_map()
        last = self._footprint_pose
        if last is not None and not poses_differ(pose, last, 0.02, math.radians(2.0)):
            return
        self._footprint_pose = pose
        self.grid.mark_free_rectangle(pose.x_m, pose.y_m, pose.heading_rad, p.length_m, p.width_m)

    def _tick(self, scan: bool, map_update: bool) -> None:
        """Advance one scanner period; scan, localize and map as asked."""
        commanded = self.base.commanded_motion(S300_SCAN_PERIOD_S)
        self._advance(S300_SCAN_PERIOD_S)
        if not scan:
            return
        s = self._scan()
        if self.fidelity == "full":
            t = time.perf_counter()
            mount = self.params.sensor_mount
            motion = mount.inverse().compose(commanded).compose(mount)
            self.last_localization = self.localizer.update(s, motion)
            self.timings["localization"] += time.perf_counter() - t
        if map_update:
            self._map(s)

    def wait(self, duration_s: float, map_update: bool = True) -> None:
        """Stand still for ``duration_s`` (the thesis's stops), updating the map.

        Full fidelity localizes every scan and maps every fifth (5 Hz: scans from one pose
        differ only by noise, and the thesis's map thread runs beside localization)."""
        self.base.set_drive(0.0)
        n = max(1, int(round(duration_s / S300_SCAN_PERIOD_S)))
        if self.fidelity == "full":
            for k in range(n):
                self._tick(scan=True, map_update=map_update and k % 5 == 0)
        else:
            self.base.idle(S300_SCAN_PERIOD_S * (n - 1))
            self._tick(scan=True, map_update=map_update)

    def _run(self, until, max_s: float, remaining=None) -> bool:
        """Tick while moving until ``until()`` is true; False on timeout or collision.

        In fast fidelity, ``remaining()`` (seconds left, from the kinematics) lets the base
        advance in one call per stretch instead of tick by tick; the result is the same
        motion to within a scanner period.
        """
        start_c = self.base.collisions
        t_end = self.time_s + max_s
        fast = self.fidelity == "fast" and remaining is not None
        moved = False
        while not until():
            if self.time_s >= t_end or self.base.collisions > start_c:
                return False
            if fast:
                left = min(remaining(), t_end - self.time_s)
                n = max(1, math.ceil(left / S300_SCAN_PERIOD_S - 1e-9))
                # in chunks of at most 0.4 s (12 cm at cruising speed, a quarter of the body's
                # length), so the swept footprint can be marked free
                for k in range(0, n, 10):
                    self._advance(min(10, n - k) * S300_SCAN_PERIOD_S)
                    if self.map_while_moving and self.base.drive_command != 0.0:
                        self._clear_footprint()
                moved = moved or self.base.drive_command != 0.0
            else:
                # full fidelity: every scan is localized; while driving every second one is
                # mapped (12.5 Hz, 2.4 cm apart at cruising speed, finer than a cell)
                driving = self.base.drive_command != 0.0
                self._ticks_moving += driving
                self._tick(
                    scan=self.fidelity == "full",
                    map_update=self.map_while_moving and driving and self._ticks_moving % 2 == 1,
                )
        if fast and moved and self.map_while_moving:
            self._map(self._scan())  # fast fidelity: one scan at the end of each stretch
        return True

    # -- steering -------------------------------------------------------------------------------
    def home(self) -> None:
        """Home the steering to the centre mark (time passes while the motor runs)."""
        self.base.set_drive(0.0)
        self.base.home_steering()
        rate = self.params.steer_rate_rad_s
        self._run(
            lambda: not self.base.status().homing,
            5.0,
            remaining=lambda: abs(self.base.steer_angle_rad) / rate,
        )

    def _steer_to_lock(self, direction: int) -> None:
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
                abs(direction * p.max_steer_rad - self.base.steer_angle_rad) / p.steer_rate_rad_s
            ),
        )

    # -- safety -----------------------------------------------------------------------------------
    def clearance(self) -> np.ndarray:
        """Clearance map of the current occupancy grid (cached until the map changes)."""
        if self._clearance is None or self._clearance[0] != self.grid.version:
            self._clearance = (self.grid.version, clearance_map(self.grid))
        return self._clearance[1]

    # -- manoeuvres ------------------------------------------------------------------------------
    def _outline_clearance(self, pose: Pose2D) -> float:
        """Smallest clearance at the body's outline at ``pose`` (map frame), metres."""
        pts = pose.transform_points(body_outline(self.params))
        clr = self.clearance()
        ix = np.floor((pts[:, 0] - self.grid.origin_x_m) / self.grid.resolution_m).astype(int)
        iy = np.floor((pts[:, 1] - self.grid.origin_y_m) / self.grid.resolution_m).astype(int)
        ok = (ix >= 0) & (ix < clr.shape[1]) & (iy >= 0) & (iy < clr.shape[0])
        return float(clr[iy[ok], ix[ok]].min()) if ok.all() else 0.0

    def turn_to(
        self,
        heading_rad: float | None = None,
        *,
        face: tuple[float, float] | None = None,
        max_plans: int = 3,
    ) -> str:
        """Turn until the heading is within 2 degrees of ``heading_rad``, or of the direction
        to the point ``face``.

        The car cannot turn on the spot: :func:`reflex_gym.motion.turns.plan_turn` finds a K-turn
        of short full-lock or straight moves whose swept body outline stays in the known free
        space; the moves are driven (the steering set by its limit switches or homed), and the
        turn is re-planned from the reached pose up to ``max_plans`` times. Returns a reason.
        """
        p = self.params
        err = facing_error(heading_rad, face)
        for _ in range(max_plans):
            here = self.robot_pose_map()
            if err(here) <= _HEADING_TOLERANCE_RAD:
                return "turned"
            margin = min(0.03, max(self._outline_clearance(here) - 0.01, 0.0))
            st = self.base.status()
            steer = 1 if st.left_limit else (-1 if st.right_limit else 0)
            plan = plan_turn(
                self.clearance(),
                (self.grid.origin_x_m, self.grid.origin_y_m),
                self.grid.resolution_m,
                p,
                here,
                err,
                tolerance_rad=_HEADING_TOLERANCE_RAD,
                margin_m=margin,
                current_steer=steer,
            )
            if plan is None:
                return "no room to turn"
            for move in plan:
                if move.steer == 0:
                    self.home()
                else:
                    self._steer_to_lock(move.steer)
                v = p.drive_speed_m_s if move.direction > 0 else p.reverse_speed_m_s
                self.base.set_drive(move.direction * v / p.max_speed_m_s)
                t_end = self.time_s + move.length_m / v
                ok = self._run(
                    lambda t=t_end: (
                        self.time_s >= t - 1e-9
                        or err(self.robot_pose_map()) <= _HEADING_TOLERANCE_RAD / 2
                    ),
                    move.length_m / v + 1.0,
                    remaining=lambda t=t_end: t - self.time_s,
                )
                self.base.set_drive(0.0)
                if not ok:
                    return (
                        "collision while turning"
                        if self.base.last_error == "collision"
                        else "turn timed out"
                    )
                if err(self.robot_pose_map()) <= _HEADING_TOLERANCE_RAD:
                    return "turned"
        return (
            "turned"
            if err(self.robot_pose_map()) <= _HEADING_TOLERANCE_RAD
            else "turn did not converge"
        )

    def drive_to(self, xy: tuple[float, float], tolerance_m: float = 0.03) -> str:
        """Drive straight (steering homed) until the target is abeam; returns a reason."""
        p = self.params
        self.base.set_drive(p.drive_speed_m_s / p.max_speed_m_s)

        half_tick_m = p.drive_speed_m_s * S300_SCAN_PERIOD_S / 2

        def along(r: Pose2D) -> float:
            """Distance still to go along the heading to the target's abeam point."""
            return (xy[0] - r.x_m) * math.cos(r.heading_rad) + (xy[1] - r.y_m) * math.sin(
                r.heading_rad
            )

        def arrived() -> bool:
            r = self.robot_pose_map()
            return (
                along(r) <= half_tick_m or math.hypot(xy[0] - r.x_m, xy[1] - r.y_m) <= tolerance_m
            )

        def remaining() -> float:
            return (along(self.robot_pose_map()) - half_tick_m) / p.drive_speed_m_s

        r = self.robot_pose_map()
        dist = math.hypot(xy[0] - r.x_m, xy[1] - r.y_m)
        ok = self._run(
            lambda: arrived() or self._lost(),
            max_s=dist / p.drive_speed_m_s * 1.5 + 2.0,
            remaining=remaining,
        )
        self.base.set_drive(0.0)
        if self._lost():
            return "localization lost"
        if not ok:
            return (
                "collision while driving"
                if self.base.last_error == "collision"
                else "drive timed out"
            )
        return "reached"

    def _lost(self) -> bool:
        return (
            self.fidelity == "full"
            and self.last_localization is not None
            and self.last_localization.status
            in (LocalizationStatus.LOST, LocalizationStatus.AMBIGUOUS)
        )

    def segment_is_safe(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """No occupied or unknown cell near the straight drive ``a -> b``: within the robot's
        half width, a 5 cm margin, and the lateral drift that the 2 degree heading tolerance
        and the homing residual allow over the segment's length."""
        p = self.params
        length = math.hypot(b[0] - a[0], b[1] - a[1])
        drift = length * (
            math.tan(_HEADING_TOLERANCE_RAD)
            + length * math.tan(p.home_tolerance_rad / 2) / p.wheelbase_m / 2
        )
        ok = self.clearance() >= p.width_m / 2 + _SAFETY_MARGIN_M + drift
        ca, cb = self.grid.cell_of(*a), self.grid.cell_of(*b)
        ok = self._free_around_robot(ok)
        return segment_is_clear(ok, ca, cb)

    def _free_around_robot(self, ok: np.ndarray) -> np.ndarray:
        """``ok`` with the free cells under the robot allowed: it stands there already, so a
        move may start closer to a wall than the margins (after a collision, say)."""
        r = self.robot_pose_map()
        rad = int(math.ceil(self.params.radius_m / self.grid.resolution_m))
        return with_free_disk(ok, self.grid.cells, self.grid.cell_of(r.x_m, r.y_m), rad)

    def _plan_from_here(self, target_xy: tuple[float, float]) -> list[tuple[float, float]] | None:
        """A path from the robot to ``target_xy`` over the inflated known free space."""
        p = self.params
        here = self.robot_pose_map()
        allowed = self._free_around_robot(self.clearance() >= p.radius_m + _SAFETY_MARGIN_M)
        return plan_path(
            self.grid,
            (here.x_m, here.y_m),
            target_xy,
            p.radius_m,
            clearance=self.clearance(),
            allowed=allowed,
        )

    def initial_lookaround(self) -> MoveReport:
        """Thesis 3.5.2.1: home, forward 1 m, turn 90 degrees clockwise, update the map."""
        t0, d0, c0 = self.time_s, self.base.distance_m, self.base.collisions
        self.home()
        start = self.robot_pose_map()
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
            r = self.turn_to(start.heading_rad - math.pi / 2)
            if r != "turned":
                reason = r if reason == "look-around done" else f"{reason}; {r}"
            self.home()
        self.wait(self.stop_s)
        return MoveReport(
            reason == "look-around done",
            reason,
            self.base.distance_m - d0,
            self.time_s - t0,
            self.base.collisions - c0,
        )

    def move_to(self, target_xy: tuple[float, float], goal_tolerance_m: float = 0.15) -> MoveReport:
        """Go to ``target_xy`` (map frame) the thesis's way; never raises for bad targets."""
        t0, d0, c0 = self.time_s, self.base.distance_m, self.base.collisions
        p = self.params
        here = self.robot_pose_map()
        h, w = self.grid.shape
        tc = self.grid.cell_of(*target_xy)
        if not (0 <= tc[0] < h and 0 <= tc[1] < w):
            return MoveReport(False, "target outside the map")
        if self.grid.cells[tc] != FREE:
            return MoveReport(False, "target not in known free space")
        if self.clearance()[tc] < p.radius_m:
            return MoveReport(False, "target too close to obstacles or unknown space for the robot")
        if self.segment_is_safe((here.x_m, here.y_m), target_xy):
            legs = [tuple(target_xy)]
        else:
            path = self._plan_from_here(target_xy)
            if path is None:
                return MoveReport(False, "no path over known free space")
            legs = [tuple(q) for q in path[1:]]
        reason = "reached"
        k = 0
        replans = 0
        driven = list(legs)
        while legs:
            leg = legs[0]
            r = self.robot_pose_map()
            if math.hypot(leg[0] - r.x_m, leg[1] - r.y_m) < 0.05:
                legs.pop(0)
                continue
            t = self.turn_to(face=leg)
            if t != "turned":
                reason = t
                break
            self.home()
            if k == 0:
                self.wait(self.stop_s)  # the thesis's stop after turning and homing
            k += 1
            here = self.robot_pose_map()
            if not self.segment_is_safe((here.x_m, here.y_m), leg):
                # the turn moved the robot: the straight drive from here was never checked
                path = self._plan_from_here(target_xy)
                replans += 1
                if path is None or replans > 3:
                    reason = "no safe straight drive after turning"
                    break
                legs = [tuple(q) for q in path[1:]]
                driven += legs
                continue
            d = self.drive_to(leg)
            if d != "reached":
                reason = d
                break
            legs.pop(0)
        self.base.set_drive(0.0)
        self.wait(self.stop_s)  # the thesis's stop at the point
        end = self.robot_pose_map()
        reached = math.hypot(target_xy[0] - end.x_m, target_xy[1] - end.y_m) <= goal_tolerance_m
        if reason == "reached" and not reached:
            reason = "stopped short of the target"
        return MoveReport(
            reached,
            reason,
            self.base.distance_m - d0,
            self.time_s - t0,
            self.base.collisions - c0,
            [tuple(map(float, q)) for q in legs],
        )
