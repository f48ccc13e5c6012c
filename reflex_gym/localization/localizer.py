"""The localization system: initialise, localize globally, track, grow the reflector map.

``ReflectorLocalizer.update(scan, motion)`` is the one call a robot loop makes per scan:

1. Reflector observations are extracted from the scan (:mod:`.extraction`).
2. With no reflector map yet, the scan (or the first ``init_scans`` scans, averaged, while the
   robot stands still) defines the map frame with the sensor at the origin (thesis 3.4).
3. With no usable prior (start-up, or lost), observations are matched to the map by their
   pairwise distances (:mod:`.matching`); an ambiguous match is reported, never guessed.
4. With a prior, the pose is predicted from ``motion`` (the sensor's displacement since the
   last scan, in the sensor frame, from odometry or the command; ``None`` = unknown, treated
   as a random walk at walking speed), each observation is gated against the predicted
   reflectors (Mahalanobis distance), and the matched ranges and bearings update the pose
   (an iterated EKF: a Gauss-Newton fit with the prediction as prior). Observations whose
   residual stays large are dropped and the fit repeated, so one bad scan cannot make the
   pose jump.
5. Reflectors seen for the first time while the pose is good are added once seen
   ``new_reflector_sightings`` times at the same place; known ones are refined.

``method="thesis"`` keeps the thesis's system: every scan is matched by pairwise distances
and the pose comes from three reflectors by trilateration (3.7)-(3.10), with the thesis's
centre reading of the reflector beams (mean bearing, mean range) and a map from the first
scan. The default ``method="wls"`` is everything above.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numba
import numpy as np

from reflex_gym.geometry import Pose2D, gdop
from reflex_gym.localization.extraction import ExtractionConfig, extract_reflectors
from reflex_gym.localization.matching import match_constellation, poses_differ
from reflex_gym.localization.reflector_map import ReflectorMap, ReflectorMapError
from reflex_gym.localization.solvers import (
    SolverError,
    fit_pose_wls,
    inv3,
    robust_fit_kernel,
    thesis_trilateration,
)
from reflex_gym.localization.types import (
    LocalizationResult,
    LocalizationStatus,
    ObservationTable,
    ReflectorObservation,
)
from reflex_gym.scan import Scan

__all__ = ["LocalizerConfig", "ReflectorLocalizer"]

_ZERO3 = np.zeros((3, 3))
_OK = LocalizationStatus.OK
_DEGRADED = LocalizationStatus.DEGRADED
_LOST = LocalizationStatus.LOST
_AMBIGUOUS = LocalizationStatus.AMBIGUOUS


@dataclass(frozen=True)
class LocalizerConfig:
    """Parameters of :class:`ReflectorLocalizer` (units in the names).

    Attributes:
        method: ``"wls"`` (default) or ``"thesis"``.
        extraction: reflector extraction parameters (``method="thesis"`` forces the thesis's
            centre reading).
        init_scans: scans averaged into the initial map (the robot standing still).
        distance_tolerance_m: pairwise-distance tolerance of global matching.
        gate_chi2: Mahalanobis gate for tracking (2 dof; 13.8 = 99.9 %).
        residual_chi2: an observation whose normalised squared residual (range + bearing)
            exceeds this after the fit is dropped.
        ambiguity_rms_ratio: a second hypothesis explaining as many reflectors with an RMS
            within this factor of the best makes the match ambiguous.
        motion_sigma_per_m, motion_sigma_rad_per_rad, motion_sigma_rad_per_m: odometry noise
            growth (one sigma) per metre travelled and per radian turned.
        unknown_motion_sigma_m, unknown_motion_sigma_rad: random-walk sigma per scan when the
            motion is not given.
        lost_sigma_m: position sigma beyond which a pose without fixes counts as lost.
        grow_map, new_reflector_sightings, new_reflector_max_pose_sigma_m: map growth.
        growth_spacing_m, growth_spacing_rad: sightings are fused into the map once the pose
            has moved this far since the last fusion (not once per scan).
    """

    method: str = "wls"
    extraction: ExtractionConfig = field(default_factory=ExtractionConfig)
    init_scans: int = 1
    distance_tolerance_m: float = 0.08
    gate_chi2: float = 13.8
    residual_chi2: float = 16.0
    ambiguity_rms_ratio: float = 2.0
    motion_sigma_per_m: float = 0.05
    motion_sigma_rad_per_rad: float = 0.05
    motion_sigma_rad_per_m: float = 0.02
    unknown_motion_sigma_m: float = 0.02
    unknown_motion_sigma_rad: float = math.radians(2.0)
    lost_sigma_m: float = 0.5
    grow_map: bool = True
    new_reflector_sightings: int = 3
    new_reflector_max_pose_sigma_m: float = 0.05
    growth_spacing_m: float = 0.05
    growth_spacing_rad: float = math.radians(2.0)

    def __post_init__(self) -> None:
        if self.method not in ("wls", "thesis"):
            raise ValueError(f"method must be 'wls' or 'thesis', got {self.method!r}")
        if self.init_scans < 1:
            raise ValueError("init_scans must be >= 1")
        if self.method == "thesis" and self.extraction.method != "thesis":
            object.__setattr__(self, "extraction", replace(self.extraction, method="thesis"))


@dataclass
class _Candidate:
    xy: np.ndarray
    weight: float
    count: int
    last_scan: int


def _lost(obs: ObservationTable, t: float, message: str) -> LocalizationResult:
    """A LOST result: no pose, with why."""
    return LocalizationResult(_LOST, None, None, (), obs, message=message, timestamp_s=t)


def _obs_arrays(obs: ObservationTable) -> tuple[np.ndarray, ...]:
    return obs.range_m, obs.bearing_rad, obs.range_sigma_m, obs.bearing_sigma_rad, obs.xy


@numba.njit(cache=True, nogil=True)
def _refine_kernel(obs_xy, weights, match_map, positions, map_weights, sightings):
    """Fuse matched sightings into the map in place; return each observation's distance to
    the nearest map reflector (before fusing)."""
    k = obs_xy.shape[0]
    nearest = np.full(k, np.inf)
    for i in range(k):
        for j in range(positions.shape[0]):
            d = math.hypot(obs_xy[i, 0] - positions[j, 0], obs_xy[i, 1] - positions[j, 1])
            nearest[i] = min(nearest[i], d)
    for i in range(k):
        j = match_map[i]
        if j >= 0:
            w0 = map_weights[j]
            w = weights[i]
            positions[j, 0] = (w0 * positions[j, 0] + w * obs_xy[i, 0]) / (w0 + w)
            positions[j, 1] = (w0 * positions[j, 1] + w * obs_xy[i, 1]) / (w0 + w)
            map_weights[j] = w0 + w
            sightings[j] += 1
    return nearest


@numba.njit(cache=True, nogil=True)
def _predict_kernel(state, cov, u, sigma_pos, sigma_rad):
    """In place: ``state <- state (+) u``, ``cov <- F cov F^T + G Q G^T`` (Q in the sensor frame)."""
    c = math.cos(state[2])
    s = math.sin(state[2])
    f = np.eye(3)
    f[0, 2] = -s * u[0] - c * u[1]
    f[1, 2] = c * u[0] - s * u[1]
    g = np.zeros((3, 3))
    g[0, 0] = c
    g[0, 1] = -s
    g[1, 0] = s
    g[1, 1] = c
    g[2, 2] = 1.0
    q = np.array([sigma_pos * sigma_pos, sigma_pos * sigma_pos, sigma_rad * sigma_rad])
    out = np.zeros((3, 3))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for a in range(3):
                for b in range(3):
                    acc += f[i, a] * cov[a, b] * f[j, b]
            for a in range(3):
                acc += g[i, a] * q[a] * g[j, a]
            out[i, j] = acc
    cov[:, :] = out
    state[0] += c * u[0] - s * u[1]
    state[1] += s * u[0] + c * u[1]
    th = state[2] + u[2]
    state[2] = th - 2.0 * math.pi * math.floor((th + math.pi) / (2.0 * math.pi))


@numba.njit(cache=True, nogil=True)
def _gate_kernel(rng, brg, s_r, s_b, map_xy, map_var, state, cov, gate):
    """(d2, observation, map reflector) for every pair inside the Mahalanobis gate."""
    out = []
    for j in range(map_xy.shape[0]):
        dx = map_xy[j, 0] - state[0]
        dy = map_xy[j, 1] - state[1]
        q = max(dx * dx + dy * dy, 1e-12)
        r = math.sqrt(q)
        b = math.atan2(dy, dx) - state[2]
        # S = H P H^T with H = [[-dx/r, -dy/r, 0], [dy/q, -dx/q, -1]]
        a0, a1 = -dx / r, -dy / r
        b0, b1 = dy / q, -dx / q
        p = cov
        pa0 = p[0, 0] * a0 + p[0, 1] * a1
        pa1 = p[1, 0] * a0 + p[1, 1] * a1
        pb0 = p[0, 0] * b0 + p[0, 1] * b1 - p[0, 2]
        pb1 = p[1, 0] * b0 + p[1, 1] * b1 - p[1, 2]
        pb2 = p[2, 0] * b0 + p[2, 1] * b1 - p[2, 2]
        s00 = a0 * pa0 + a1 * pa1
        s01 = a0 * pb0 + a1 * pb1
        s11 = b0 * pb0 + b1 * pb1 - pb2
        for i in range(rng.shape[0]):
            nu_r = rng[i] - r
            nu_b = brg[i] - b
            nu_b -= 2.0 * math.pi * math.floor((nu_b + math.pi) / (2.0 * math.pi))
            if abs(nu_r) > 1.0 or abs(nu_b) > 0.3:
                continue
            a00 = s00 + s_r[i] ** 2 + map_var[j]
            a11 = s11 + s_b[i] ** 2 + map_var[j] / q
            det = a00 * a11 - s01 * s01
            if det <= 0.0:
                continue
            d2 = (a11 * nu_r * nu_r - 2.0 * s01 * nu_r * nu_b + a00 * nu_b * nu_b) / det
            if d2 < gate:
                out.append((d2, i, j))
    return out


def _best_trio(pairs: Sequence[tuple[int, int]], obs_xy: np.ndarray) -> list[tuple[int, int]]:
    """The three matched reflectors whose range-only fix has the smallest GDOP."""
    best, best_g = list(pairs[:3]), math.inf
    for trio in itertools.combinations(pairs, 3):
        g = gdop(np.zeros(2), obs_xy[[p[0] for p in trio]])
        if g < best_g:
            best, best_g = list(trio), g
    return best


def _obs_position_var(o: ReflectorObservation) -> float:
    return o.range_sigma_m**2 + (o.range_m * o.bearing_sigma_rad) ** 2


class ReflectorLocalizer:
    """Reflector-based localization of the S300 (sensor pose in the map frame).

    Args:
        reflector_map: a known map (e.g. :meth:`ReflectorMap.from_world` of a surveyed site);
            ``None`` builds it from the first scan(s).
        config: :class:`LocalizerConfig`.
    """

    def __init__(
        self, reflector_map: ReflectorMap | None = None, config: LocalizerConfig | None = None
    ) -> None:
        self.config = config or LocalizerConfig()
        self.map = reflector_map
        self.state: np.ndarray | None = None
        self.cov: np.ndarray | None = None
        self.last_result: LocalizationResult | None = None
        self._init_scans: list[Scan] = []
        self._candidates: list[_Candidate] = []
        self._scan_count = 0
        self._last_growth_pose: Pose2D | None = None

    # -- public API --------------------------------------------------------------------------
    @property
    def pose(self) -> Pose2D | None:
        """The current pose estimate (``None`` before the first fix or when lost)."""
        if self.state is None:
            return None
        return Pose2D(float(self.state[0]), float(self.state[1]), float(self.state[2]))

    def reset(self, keep_map: bool = True) -> None:
        """Forget the pose (next update localizes globally); optionally the map too."""
        self.state = None
        self.cov = None
        self._candidates.clear()
        self._last_growth_pose = None
        if not keep_map:
            self.map = None
            self._init_scans.clear()

    def set_pose(self, pose: Pose2D, covariance: np.ndarray) -> None:
        """Start tracking from a known pose with the given 3x3 covariance."""
        self.state = pose.as_array()
        self.cov = np.array(covariance, dtype=float).reshape(3, 3)

    def update(self, scan: Scan, motion: Pose2D | None = None) -> LocalizationResult:
        """Localize one scan; ``motion`` is the sensor's displacement since the previous scan."""
        if motion is not None and not all(
            math.isfinite(v) for v in (motion.x_m, motion.y_m, motion.heading_rad)
        ):
            raise ValueError(f"motion must be finite, got {motion}")
        self._scan_count += 1
        obs = extract_reflectors(scan, self.config.extraction).observations
        if self.map is None:
            result = self._initialise(scan, obs)
        elif self.config.method == "thesis":
            result = self._thesis_fix(obs, scan.timestamp_s)
        else:
            if self.state is not None:
                self._predict(motion)
            if self.state is None or self._position_sigma() > self.config.lost_sigma_m:
                result = self._global(obs, scan.timestamp_s)
            else:
                result = self._track(obs, scan.timestamp_s)
            if result.ok and self.config.grow_map and self._moved_since_growth(result.pose):
                self._grow(obs, result)
                self._last_growth_pose = result.pose
        self.last_result = result
        return result

    def _moved_since_growth(self, pose: Pose2D) -> bool:
        """Sightings from (nearly) the same pose share its error: fuse one per place, not one
        per scan, so a 5 s stop does not make the map 125 times too confident."""
        last = self._last_growth_pose
        return last is None or poses_differ(
            pose, last, self.config.growth_spacing_m, self.config.growth_spacing_rad
        )

    def localize_global(self, scan: Scan) -> LocalizationResult:
        """Localize ``scan`` against the map with no prior (does not change the tracked pose)."""
        if self.map is None:
            raise ReflectorMapError("no reflector map yet: update() with the first scan builds it")
        obs = extract_reflectors(scan, self.config.extraction).observations
        if self.config.method == "thesis":
            return self._thesis_fix(obs, scan.timestamp_s)
        saved = (self.state, self.cov)
        try:
            return self._global(obs, scan.timestamp_s)
        finally:
            self.state, self.cov = saved

    # -- initialisation ----------------------------------------------------------------------
    def _initialise(self, scan: Scan, obs: ObservationTable) -> LocalizationResult:
        self._init_scans.append(scan)
        need = 1 if self.config.method == "thesis" else self.config.init_scans
        if len(self._init_scans) < need:
            return LocalizationResult(
                _DEGRADED,
                Pose2D(0.0, 0.0, 0.0),
                np.diag([1e-6, 1e-6, 1e-8]),
                (),
                obs,
                message=f"initialising: scan {len(self._init_scans)} of {need}",
                timestamp_s=scan.timestamp_s,
            )
        groups: list[list[tuple[np.ndarray, float]]] = []
        for s in self._init_scans:
            for o in extract_reflectors(s, self.config.extraction).observations:
                xy = np.array(o.xy)
                w = 1.0 / _obs_position_var(o)
                for g in groups:
                    if np.linalg.norm(g[0][0] - xy) < 0.1:
                        g.append((xy, w))
                        break
                else:
                    groups.append([(xy, w)])
        keep = [g for g in groups if len(g) >= max(1, need // 2)]
        pts = np.array([sum(w * p for p, w in g) / sum(w for _, w in g) for g in keep]).reshape(
            -1, 2
        )
        weights = np.array([sum(w for _, w in g) for g in keep])
        try:
            self.map = ReflectorMap(pts, weights, np.array([len(g) for g in keep]))
        except ReflectorMapError as exc:
            self._init_scans.clear()
            return _lost(obs, scan.timestamp_s, f"initial map refused: {exc}")
        self._init_scans.clear()
        self.state = np.zeros(3)
        self.cov = np.diag([1e-8, 1e-8, 1e-10])
        matches = tuple((i, i) for i in range(min(len(obs), len(self.map)))) if need == 1 else ()
        status = _OK if len(self.map) >= 3 else _DEGRADED
        msg = f"map frame set: {len(self.map)} reflectors" + (
            "" if status is _OK else " (fewer than 3)"
        )
        return LocalizationResult(
            status, Pose2D(0.0, 0.0, 0.0), self.cov.copy(), matches, obs, 0.0, msg, scan.timestamp_s
        )

    # -- motion --------------------------------------------------------------------------------
    def _position_sigma(self) -> float:
        if self.cov is None:
            return math.inf
        a, b, c = self.cov[0, 0], self.cov[0, 1], self.cov[1, 1]
        largest = 0.5 * (a + c) + math.sqrt(0.25 * (a - c) ** 2 + b * b)
        return math.sqrt(max(largest, 0.0))

    def _predict(self, motion: Pose2D | None) -> None:
        cfg = self.config
        if motion is None:
            u = np.zeros(3)
            sp, sr = cfg.unknown_motion_sigma_m, cfg.unknown_motion_sigma_rad
        else:
            u = motion.as_array()
            dist = math.hypot(u[0], u[1])
            sp = cfg.motion_sigma_per_m * dist + 1e-4
            sr = cfg.motion_sigma_rad_per_rad * abs(u[2]) + cfg.motion_sigma_rad_per_m * dist + 1e-5
        _predict_kernel(self.state, self.cov, u, sp, sr)

    # -- global ----------------------------------------------------------------------------------
    def _match_globally(self, obs: ObservationTable, t: float, needs: str):
        """The best constellation match of ``obs``, or the lost/ambiguous result saying why."""
        cfg = self.config
        if len(obs) < 3:
            return None, _lost(obs, t, f"lost: {len(obs)} reflector(s) seen, {needs} needs 3")
        hyps = match_constellation(
            obs.xy, self.map.positions_m, distance_tolerance_m=cfg.distance_tolerance_m
        )
        if not hyps:
            return None, _lost(
                obs, t, f"lost: no 3 of the {len(obs)} reflectors seen match the map's distances"
            )
        best = hyps[0]
        rivals = [
            h
            for h in hyps[1:]
            if len(h.pairs) == len(best.pairs)
            and h.rms_m <= cfg.ambiguity_rms_ratio * max(best.rms_m, 0.01)
            and poses_differ(h.pose, best.pose)
        ]
        if rivals:
            return None, LocalizationResult(
                _AMBIGUOUS,
                None,
                None,
                (),
                obs,
                timestamp_s=t,
                message=f"ambiguous: {1 + len(rivals)} poses explain {len(best.pairs)} reflectors equally well",
                alternatives=tuple(h.pose for h in [best, *rivals]),
            )
        return best, None

    def _global(self, obs: ObservationTable, t: float) -> LocalizationResult:
        best, failure = self._match_globally(obs, t, "localizing without a prior")
        if failure is not None:
            self.state = self.cov = None
            return failure
        result = self._fit(obs, best.pairs, best.pose, None, t)
        if result.pose is not None:
            self.state = result.pose.as_array()
            self.cov = result.covariance.copy()
        return result

    # -- tracking ----------------------------------------------------------------------------------
    def _gate(self, obs: ObservationTable) -> list[tuple[int, int]]:
        msig2 = 1.0 / self.map.weights
        cand = _gate_kernel(
            obs.range_m,
            obs.bearing_rad,
            obs.range_sigma_m,
            obs.bearing_sigma_rad,
            self.map.positions_m,
            msig2,
            self.state,
            self.cov,
            self.config.gate_chi2,
        )
        pairs, used_o, used_m = [], set(), set()
        for _, i, j in sorted(cand):
            if i not in used_o and j not in used_m:
                pairs.append((int(i), int(j)))
                used_o.add(i)
                used_m.add(j)
        return sorted(pairs)

    def _track(self, obs: ObservationTable, t: float) -> LocalizationResult:
        pairs = self._gate(obs) if obs else []
        prior = self.pose
        if not pairs:
            sig = self._position_sigma()
            status = _DEGRADED if sig <= self.config.lost_sigma_m else _LOST
            msg = f"no reflector matched ({len(obs)} seen): pose predicted from motion, sigma {sig * 100:.1f} cm"
            return LocalizationResult(
                status,
                prior if status is _DEGRADED else None,
                self.cov.copy() if status is _DEGRADED else None,
                (),
                obs,
                math.nan,
                msg,
                t,
            )
        result = self._fit(obs, tuple(pairs), prior, self.cov, t)
        if result.pose is not None:
            self.state = result.pose.as_array()
            self.cov = result.covariance.copy()
        return result

    # -- the fit ---------------------------------------------------------------------------------
    def _fit(
        self, obs, pairs, initial: Pose2D, prior_cov: np.ndarray | None, t: float
    ) -> LocalizationResult:
        """Robust WLS / iterated-EKF fit of the matched ``pairs``; builds the result."""
        cfg = self.config
        if len(pairs) < 2 and prior_cov is None:
            return _lost(obs, t, "lost: fewer than 2 consistent reflectors")
        pair_arr = np.array(pairs, dtype=np.int64).reshape(-1, 2)
        if prior_cov is None:
            prior_info, has_prior = _ZERO3, False
        else:
            prior_info, ratio = inv3(prior_cov)
            has_prior = ratio > 0
        x, cov, ratio, keep, chi2, _ = robust_fit_kernel(
            self.map.positions_m,
            1.0 / self.map.weights,
            obs.range_m,
            obs.bearing_rad,
            obs.range_sigma_m,
            obs.bearing_sigma_rad,
            pair_arr[:, 0].copy(),
            pair_arr[:, 1].copy(),
            initial.as_array(),
            prior_info,
            has_prior,
            cfg.residual_chi2,
            3 if prior_cov is None else 0,
            10,
        )
        if not ratio > 1e-10:
            return self._track_without_fix(obs, t, "degenerate reflector geometry")
        # a handful of pairs: plain Python beats numpy's per-call overhead here
        keep_l = keep.tolist()
        kept = [p for p, k in zip(pairs, keep_l, strict=True) if k]
        dropped = len(pairs) - len(kept)
        if not kept:
            return self._track_without_fix(
                obs, t, f"all matched reflectors inconsistent ({dropped} dropped)"
            )
        kept_chi2 = [c for c, k in zip(chi2.tolist(), keep_l, strict=True) if k]
        worst = max(kept_chi2)
        rms = math.sqrt(sum(kept_chi2) / len(kept_chi2) / 2.0)
        k = len(kept)
        if k >= 3 and worst <= cfg.residual_chi2:
            status = _OK
            msg = f"{k} reflectors matched" + (
                f", {dropped} dropped as inconsistent" if dropped else ""
            )
        else:
            status = _DEGRADED
            msg = (
                f"only {k} reflector(s) matched: fewer than 3"
                if k < 3
                else f"residual check failed (worst {math.sqrt(worst):.1f} sigma)"
            )
        return LocalizationResult(
            status,
            Pose2D(float(x[0]), float(x[1]), float(x[2])),
            cov,
            tuple(sorted(kept)),
            obs,
            rms,
            msg,
            t,
        )

    def _track_without_fix(self, obs, t: float, why: str) -> LocalizationResult:
        sig = self._position_sigma()
        if self.state is not None and sig <= self.config.lost_sigma_m:
            return LocalizationResult(
                _DEGRADED, self.pose, self.cov.copy(), (), obs, math.nan, why, t
            )
        return _lost(obs, t, f"lost: {why}")

    # -- thesis method -----------------------------------------------------------------------------
    def _thesis_fix(self, obs: ObservationTable, t: float) -> LocalizationResult:
        best, failure = self._match_globally(obs, t, "the thesis method")
        if failure is not None:
            return failure
        rng, brg, s_r, s_b, xy = _obs_arrays(obs)
        # the thesis does not say which three: take the matched trio with the best geometry
        trio = _best_trio(best.pairs, xy)
        oi = [p[0] for p in trio]
        mi = [p[1] for p in trio]
        try:
            pose = thesis_trilateration(self.map.positions_m[mi], rng[oi], brg[oi])
            cov = fit_pose_wls(
                self.map.positions_m[mi], rng[oi], brg[oi], s_r[oi], s_b[oi], pose, max_iterations=0
            ).covariance
        except SolverError as exc:
            return _lost(obs, t, f"lost: {exc}")
        self.state, self.cov = pose.as_array(), cov
        return LocalizationResult(
            _OK,
            pose,
            cov,
            tuple(sorted(trio)),
            obs,
            best.rms_m,
            "thesis trilateration, 3 reflectors",
            t,
        )

    # -- map growth ----------------------------------------------------------------------------------
    def _grow(self, obs: ObservationTable, result: LocalizationResult) -> None:
        cfg = self.config
        pose = result.pose
        pose_var = float(np.trace(result.covariance[:2, :2]))
        if math.sqrt(pose_var) > cfg.new_reflector_max_pose_sigma_m:
            return
        if not obs:
            return
        matched = dict(result.matches)
        match_map = np.full(len(obs), -1, dtype=np.int64)
        for i, j in result.matches:
            match_map[i] = j
        all_xy = pose.transform_points(obs.xy)
        weights = 1.0 / (obs.position_var_m2 + pose_var)
        nearest = _refine_kernel(
            all_xy, weights, match_map, self.map.positions_m, self.map.weights, self.map.sightings
        )
        for i in range(len(obs)):
            if i in matched:
                continue
            xy, w = all_xy[i], weights[i]
            if nearest[i] < 0.3:
                continue  # next to a known reflector but not matched: not trustworthy
            for c in self._candidates:
                if np.linalg.norm(c.xy - xy) < 0.1:
                    c.xy = (c.weight * c.xy + w * xy) / (c.weight + w)
                    c.weight += w
                    c.count += 1
                    c.last_scan = self._scan_count
                    break
            else:
                self._candidates.append(_Candidate(xy, w, 1, self._scan_count))
        keep = []
        for c in self._candidates:
            if c.count >= cfg.new_reflector_sightings:
                # a candidate that drifted next to a known reflector is dropped, not added
                if (
                    np.min(np.linalg.norm(self.map.positions_m - c.xy, axis=1), initial=np.inf)
                    >= self.map.min_separation_m
                ):
                    self.map.add(c.xy, c.weight)
            elif self._scan_count - c.last_scan <= 25:
                keep.append(c)
        self._candidates = keep
