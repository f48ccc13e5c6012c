"""The localization experiments: the thesis's resolution experiment (Table 4.1) and more.

Used by ``reflex localize`` and by ``python -m bench --only localization``. Every function
is seeded and returns plain numbers; nothing here is timed except :func:`latency`.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from reflex_gym.geometry import Pose2D, wrap_angle
from reflex_gym.localization.localizer import LocalizerConfig, ReflectorLocalizer
from reflex_gym.localization.matching import poses_differ
from reflex_gym.localization.reflector_map import ReflectorMap
from reflex_gym.scan import S300_ANGLE_STEP_RAD, Scan
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.model import World
from reflex_gym.world.raster import rasterize_world

__all__ = [
    "ErrorStats",
    "ResolutionReport",
    "add_spurious_clusters",
    "latency",
    "random_pose_experiment",
    "resolution_experiment",
    "tracking_experiment",
]

#: Scans averaged into the initial map by the default method (1 s standing still at 25 Hz).
DEFAULT_INIT_SCANS = 25


@dataclass(frozen=True)
class ErrorStats:
    """Errors of a set of pose estimates (metres, degrees)."""

    count: int
    rmse_x_m: float
    rmse_y_m: float
    rmse_heading_deg: float
    rmse_position_m: float
    p99_position_m: float
    max_position_m: float
    max_heading_deg: float

    @classmethod
    def of(cls, errors: np.ndarray) -> ErrorStats:
        """From (N, 3) errors ``[dx_m, dy_m, dheading_deg]``."""
        e = np.asarray(errors, float).reshape(-1, 3)
        if len(e) == 0:
            return cls(0, *(math.nan,) * 7)
        pos = np.hypot(e[:, 0], e[:, 1])
        return cls(
            len(e),
            float(np.sqrt(np.mean(e[:, 0] ** 2))),
            float(np.sqrt(np.mean(e[:, 1] ** 2))),
            float(np.sqrt(np.mean(e[:, 2] ** 2))),
            float(np.sqrt(np.mean(pos**2))),
            float(np.percentile(pos, 99)),
            float(pos.max()),
            float(np.abs(e[:, 2]).max()),
        )


def _error(est: Pose2D, truth: Pose2D) -> tuple[float, float, float]:
    return (
        est.x_m - truth.x_m,
        est.y_m - truth.y_m,
        math.degrees(float(wrap_angle(est.heading_rad - truth.heading_rad))),
    )


@dataclass(frozen=True)
class ResolutionReport:
    """The resolution experiment for both methods on the same scans.

    ``first_run[method]`` holds, per target, the estimate of the first repetition (the
    thesis's Table 4.1 is one run); ``stats[method]`` the errors over all repetitions.
    """

    targets: tuple[Pose2D, ...]
    labels: tuple[str, ...]
    repetitions: int
    first_run: dict[str, list[Pose2D | None]]
    stats: dict[str, ErrorStats]
    failures: dict[str, int]
    per_target_rmse_m: dict[str, list[float]] = field(default_factory=dict)


def resolution_experiment(
    world: World, repetitions: int = 100, seed: int = 0, noise: S300NoiseModel | None = None
) -> ResolutionReport:
    """The thesis's resolution experiment (3.6.1) in ``world`` (``thesis-localization``).

    Per repetition, the sensor stands at the start for 1 s (25 scans), then is carried to each
    target point (one scan each, no prior: global localization). The thesis method builds its
    map from the first start scan and trilaterates; the default averages the 25 start scans
    into its map and fits every reflector. Both see the same scans.
    """
    if isinstance(repetitions, bool) or not isinstance(repetitions, int) or repetitions < 1:
        raise ValueError(f"repetitions must be a whole number of at least 1, got {repetitions!r}")
    targets = tuple(rp.pose for rp in world.reference_poses)
    labels = tuple(rp.label for rp in world.reference_poses)
    if not targets:
        raise ValueError(f"world {world.name} has no reference poses to use as target points")
    to_map = world.start_pose.inverse()
    truth = [to_map.compose(t) for t in targets]
    methods = ("thesis", "wls")
    errors: dict[str, list] = {m: [] for m in methods}
    per_target: dict[str, list[list]] = {m: [[] for _ in targets] for m in methods}
    first: dict[str, list[Pose2D | None]] = {m: [] for m in methods}
    failures = dict.fromkeys(methods, 0)
    for rep in range(repetitions):
        sensor = SimulatedS300(world, noise=noise, seed=seed + rep)
        init = [sensor.scan_at(world.start_pose) for _ in range(DEFAULT_INIT_SCANS)]
        scans = [sensor.scan_at(t) for t in targets]
        for m in methods:
            loc = ReflectorLocalizer(
                config=LocalizerConfig(method=m, init_scans=DEFAULT_INIT_SCANS)
            )
            for s in init if m == "wls" else init[:1]:
                loc.update(s)
            for k, (s, tp) in enumerate(zip(scans, truth, strict=True)):
                r = loc.localize_global(s)
                if rep == 0:
                    first[m].append(r.pose if r.ok else None)
                if not r.ok:
                    failures[m] += 1
                    continue
                e = _error(r.pose, tp)
                errors[m].append(e)
                per_target[m][k].append(math.hypot(e[0], e[1]))
    return ResolutionReport(
        targets=tuple(truth),
        labels=labels,
        repetitions=repetitions,
        first_run=first,
        stats={m: ErrorStats.of(np.array(errors[m])) for m in methods},
        failures=failures,
        per_target_rmse_m={
            m: [float(np.sqrt(np.mean(np.square(v)))) if v else math.nan for v in per_target[m]]
            for m in methods
        },
    )


def add_spurious_clusters(
    scan: Scan, rng: np.random.Generator, count: int, diameter_m: float = 0.08
) -> Scan:
    """Set the reflector bit on ``count`` runs of wall beams, as shiny surfaces do.

    Half the runs are as wide as a reflector at that range would be (they pass the width
    check and must be rejected by matching), half are 1-12 beams wide.
    """
    flags = scan.reflector.copy()
    valid = scan.valid() & ~scan.reflector
    cand = np.flatnonzero(valid)
    for c in range(count):
        if len(cand) == 0:
            break
        k = int(rng.choice(cand))
        if c % 2 == 0:
            half = math.asin(min(diameter_m / 2 / max(scan.ranges_m[k], 0.05), 1.0))
            width = max(1, int(round(2 * half / S300_ANGLE_STEP_RAD)))
        else:
            width = int(rng.integers(1, 13))
        lo, hi = k, min(k + width, len(flags))
        run = np.arange(lo, hi)
        run = run[valid[run]]
        flags[run] = True
    return Scan(
        scan.ranges_m,
        flags,
        scan.timestamp_s,
        scan.scan_number,
        scan.protective_field,
        scan.warning_field,
    )


@dataclass(frozen=True)
class RandomPoseReport:
    """Global localization from random free poses against the surveyed reflector map."""

    world: str
    trials: int
    stats_ok: ErrorStats  # over trials with status ok
    status_counts: dict[str, int]
    ok_with_fewer_than_3_visible: int
    error_over_10cm_with_3_visible: int
    not_ok_with_3_visible: int


def random_pose_experiment(
    world: World,
    trials: int = 1000,
    seed: int = 0,
    *,
    spurious: tuple[int, int] = (0, 0),
    occlude_fraction: float = 0.0,
) -> RandomPoseReport:
    """Localize ``trials`` random reachable poses without a prior.

    The localizer knows the world's surveyed reflector map (all reflectors); with
    ``occlude_fraction`` that share of them is removed from the world for each trial
    (occluded), and ``spurious=(lo, hi)`` adds lo..hi spurious clusters per scan.
    """
    rng = np.random.default_rng(seed)
    raster = rasterize_world(world)
    iy, ix = np.nonzero(raster.robot_reachable)
    rmap = ReflectorMap.from_world(world)
    counts = {"ok": 0, "degraded": 0, "lost": 0, "ambiguous": 0}
    errs = []
    bad_ok = over10 = not_ok3 = 0
    n_refl = len(world.reflectors)
    full_sensor = SimulatedS300(world, seed=seed)
    for _ in range(trials):
        pick = int(rng.integers(len(iy)))
        xy = raster.cell_centres_xy(iy[pick : pick + 1], ix[pick : pick + 1])[0]
        xy = xy + rng.uniform(-0.5, 0.5, 2) * raster.resolution_m
        pose = Pose2D(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)))
        if occlude_fraction > 0:
            keep = np.sort(
                rng.choice(n_refl, n_refl - int(round(occlude_fraction * n_refl)), replace=False)
            )
            sensor = SimulatedS300(
                world.with_reflectors([world.reflectors[i] for i in keep]),
                seed=int(rng.integers(1 << 31)),
            )
        else:
            sensor = full_sensor
        visible = len(sensor.visible_reflectors(pose))
        scan = sensor.scan_at(pose)
        if spurious[1] > 0:
            scan = add_spurious_clusters(scan, rng, int(rng.integers(spurious[0], spurious[1] + 1)))
        loc = ReflectorLocalizer(rmap)
        r = loc.update(scan)
        counts[r.status.value] += 1
        if r.ok:
            e = _error(r.pose, pose)
            errs.append(e)
            if visible < 3:
                bad_ok += 1
            elif math.hypot(e[0], e[1]) > 0.10:
                over10 += 1
        elif visible >= 3:
            not_ok3 += 1
    return RandomPoseReport(
        world.name, trials, ErrorStats.of(np.array(errs)), counts, bad_ok, over10, not_ok3
    )


def _route(world: World, poses: list[Pose2D]) -> list[Pose2D]:
    """The start, then every pose more than 5 cm from it."""
    return [
        world.start_pose,
        *[p for p in poses if poses_differ(p, world.start_pose, 0.05, math.inf)],
    ]


def _drive_path(
    waypoints: list[Pose2D], speed_m_s: float, turn_rad_s: float, dt: float
) -> list[Pose2D]:
    """Poses every ``dt`` s: turn in place towards each waypoint, then drive straight to it."""
    poses = [waypoints[0]]
    cur = waypoints[0]
    for wp in waypoints[1:]:
        target_heading = math.atan2(wp.y_m - cur.y_m, wp.x_m - cur.x_m)
        dth = float(wrap_angle(target_heading - cur.heading_rad))
        for _ in range(int(abs(dth) / (turn_rad_s * dt))):
            cur = Pose2D(
                cur.x_m,
                cur.y_m,
                float(wrap_angle(cur.heading_rad + math.copysign(turn_rad_s * dt, dth))),
            )
            poses.append(cur)
        cur = Pose2D(cur.x_m, cur.y_m, target_heading)
        dist = math.hypot(wp.x_m - cur.x_m, wp.y_m - cur.y_m)
        n = int(dist / (speed_m_s * dt))
        for k in range(1, n + 1):
            f = k / n
            poses.append(
                Pose2D(
                    cur.x_m + f * (wp.x_m - cur.x_m),
                    cur.y_m + f * (wp.y_m - cur.y_m),
                    target_heading,
                )
            )
        cur = poses[-1]
    return poses


@dataclass(frozen=True)
class TrackingReport:
    """Tracking along a drive: errors at every scan, statuses, map growth."""

    world: str
    scans: int
    path_length_m: float
    stats: ErrorStats
    status_counts: dict[str, int]
    reflectors_in_map_start: int
    reflectors_in_map_end: int
    reflectors_in_world: int


def tracking_experiment(
    world: World,
    seed: int = 0,
    *,
    speed_m_s: float = 0.3,
    turn_rad_s: float = 0.6,
    odometry_sigma_per_m: float = 0.03,
) -> TrackingReport:
    """Drive start -> every "step" reference pose (or all) -> ..., a scan every 40 ms.

    The map starts from the first scan at the start and grows; the localizer is given the
    odometry delta (the true delta with ``odometry_sigma_per_m`` noise).
    """
    rng = np.random.default_rng(seed)
    refs = [rp.pose for rp in world.reference_poses if rp.label.startswith("step")] or [
        rp.pose for rp in world.reference_poses
    ]
    waypoints = _route(world, refs)
    path = _drive_path(waypoints, speed_m_s, turn_rad_s, 0.04)
    sensor = SimulatedS300(world, seed=seed)
    loc = ReflectorLocalizer()
    to_map = world.start_pose.inverse()
    counts = {"ok": 0, "degraded": 0, "lost": 0, "ambiguous": 0}
    errs = []
    prev = path[0]
    n_start = 0
    length = 0.0
    for k, pose in enumerate(path):
        scan = sensor.scan_at(pose, timestamp_s=0.04 * k)
        motion = None
        if k > 0:
            delta = prev.inverse().compose(pose)
            d = math.hypot(delta.x_m, delta.y_m)
            length += d
            sig = odometry_sigma_per_m * d
            motion = Pose2D(
                delta.x_m + rng.normal(0, sig),
                delta.y_m + rng.normal(0, sig),
                delta.heading_rad + rng.normal(0, 0.01 * abs(delta.heading_rad) + 0.2 * sig),
            )
        r = loc.update(scan, motion)
        if k == 0:
            n_start = len(loc.map)
        counts[r.status.value] += 1
        if r.pose is not None:
            errs.append(_error(r.pose, to_map.compose(pose)))
        prev = pose
    return TrackingReport(
        world.name,
        len(path),
        length,
        ErrorStats.of(np.array(errs)),
        counts,
        n_start,
        len(loc.map),
        len(world.reflectors),
    )


def latency(world: World, scans: int = 500, seed: int = 0) -> dict[str, float]:
    """Per-scan time of ``update()`` while tracking along a drive (ms: p50, p95, max), and of
    global localization (no prior)."""
    refs = [rp.pose for rp in world.reference_poses] or [world.start_pose]
    path = _drive_path(_route(world, refs), 0.3, 0.6, 0.04)[:scans]
    sensor = SimulatedS300(world, seed=seed)
    data = [sensor.scan_at(p) for p in path]
    loc = ReflectorLocalizer()
    times = []
    prev = path[0]
    for k, (pose, scan) in enumerate(zip(path, data, strict=True)):
        motion = prev.inverse().compose(pose) if k else None
        t = time.perf_counter()
        loc.update(scan, motion)
        times.append(time.perf_counter() - t)
        prev = pose
    gl = []
    for scan in data[:: max(1, len(data) // 50)]:
        t = time.perf_counter()
        loc.localize_global(scan)
        gl.append(time.perf_counter() - t)
    tr = np.array(times[1:]) * 1e3
    g = np.array(gl) * 1e3
    return {
        "scans": len(tr),
        "track_p50_ms": float(np.percentile(tr, 50)),
        "track_p95_ms": float(np.percentile(tr, 95)),
        "track_max_ms": float(tr.max()),
        "global_p50_ms": float(np.percentile(g, 50)),
        "global_p95_ms": float(np.percentile(g, 95)),
    }
