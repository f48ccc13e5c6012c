"""Where to put reflectors: visibility and geometry over the free space a robot can reach.

A robot localizes from at least three reflectors in line of sight (thesis 3.4). This module
answers, for a world and a set of reflectors, "from where is that not so, and how good is the
geometry?" (:func:`evaluate_placement`), and proposes a set that satisfies it
(:func:`place_reflectors`).

* Samples: centres of the cells the robot's centre can reach (``GroundTruthRaster.
  robot_reachable``), thinned to a grid of ``sample_spacing_m``.
* Visible: the straight line from a sample to the reflector centre crosses no wall or
  obstacle edge (exact test), and the distance is at most ``max_range_m``, by default the
  distance out to which the S300's 0.5 degree beams always hit a reflector of that diameter
  (9.17 m for 8 cm, :func:`~reflex_gym.scan.reflector_detection_range_m`).
* GDOP: the geometric dilution of precision of a range fix from the visible reflectors,
  ``sqrt(trace((H^T H)^-1))`` with ``H`` the unit vectors reflector -> robot. Three reflectors
  120 degrees apart give 1.15; near-collinear ones give large values; fewer than two, inf.

Placement is greedy: candidates on both sides of every wall and obstacle edge, 10 cm off the
surface (a reflector on a bracket), jittered along the wall by the seeded generator so the
layout has no symmetry that would make pairwise-distance matching ambiguous; pick the candidate
that covers the most samples still short of ``min_visible``, then, while any sample's GDOP is
above ``max_gdop``, the candidate that most reduces the number of such samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from reflex_gym.geometry import gdop_from_information
from reflex_gym.scan import reflector_detection_range_m
from reflex_gym.world.model import DEFAULT_REFLECTOR_DIAMETER_M, Reflector, World
from reflex_gym.world.raster import DEFAULT_ROBOT_RADIUS_M, GroundTruthRaster, rasterize_world
from reflex_gym.world.segment_index import SegmentGrid

_DEFICIT_WEIGHT = 40.0
_GDOP_CAP = 20.0

__all__ = ["PlacementReport", "evaluate_placement", "place_reflectors"]


@dataclass(frozen=True)
class PlacementReport:
    """Visibility and geometry of a reflector set over the reachable free space.

    Attributes:
        reflectors: the reflectors evaluated (or placed).
        num_samples: free-space sample points checked.
        sample_spacing_m: their spacing.
        max_range_m: the visibility range used.
        min_visible: the fewest reflectors visible from any sample.
        fraction_below_min: share of samples that see fewer than ``required_visible``.
        required_visible: the requirement (3 for trilateration).
        worst_gdop, p95_gdop, median_gdop: GDOP over the samples (inf where < 2 visible).
        worst_sample_xy: the sample with the worst GDOP (world frame, metres).
    """

    reflectors: tuple[Reflector, ...]
    num_samples: int
    sample_spacing_m: float
    max_range_m: float
    min_visible: int
    fraction_below_min: float
    required_visible: int
    worst_gdop: float
    p95_gdop: float
    median_gdop: float
    worst_sample_xy: tuple[float, float]

    @property
    def ok(self) -> bool:
        """True when every sample sees at least ``required_visible`` reflectors."""
        return self.min_visible >= self.required_visible

    def summary(self) -> str:
        """Human-readable two lines."""
        return (
            f"{len(self.reflectors)} reflectors, {self.num_samples} free-space samples at "
            f"{self.sample_spacing_m:.2f} m, range {self.max_range_m:.2f} m: fewest visible "
            f"{self.min_visible} (need {self.required_visible}; "
            f"{100 * self.fraction_below_min:.1f} % of samples short)\n"
            f"GDOP median {self.median_gdop:.2f}, p95 {self.p95_gdop:.2f}, worst "
            f"{self.worst_gdop:.2f} at ({self.worst_sample_xy[0]:.2f}, {self.worst_sample_xy[1]:.2f}) m"
        )


def _samples(raster: GroundTruthRaster, spacing_m: float) -> tuple[np.ndarray, float]:
    step = max(1, int(round(spacing_m / raster.resolution_m)))
    mask = np.zeros_like(raster.robot_reachable)
    mask[step // 2 :: step, step // 2 :: step] = True
    iy, ix = np.nonzero(raster.robot_reachable & mask)
    if len(iy) == 0:  # tiny reachable region: take all of it
        iy, ix = np.nonzero(raster.robot_reachable)
    return raster.cell_centres_xy(iy, ix), step * raster.resolution_m


def _visibility(
    samples: np.ndarray,
    points: np.ndarray,
    world: World,
    max_range_m: float,
    index: SegmentGrid | None = None,
) -> np.ndarray:
    s, p = len(samples), len(points)
    vis = np.zeros((s, p), dtype=bool)
    if s == 0 or p == 0:
        return vis
    d = np.linalg.norm(samples[:, None, :] - points[None, :, :], axis=2)
    si, pi = np.nonzero(d <= max_range_m)
    if len(si):
        index = index or SegmentGrid.build(world.segments)
        blocked = index.blocks(samples[si], points[pi])
        vis[si[~blocked], pi[~blocked]] = True
    return vis


def _info_terms(samples: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, ...]:
    d = samples[:, None, :] - points[None, :, :]
    n = np.linalg.norm(d, axis=2)
    n[n == 0] = np.inf
    ux, uy = d[..., 0] / n, d[..., 1] / n
    return (ux * ux).astype(np.float32), (ux * uy).astype(np.float32), (uy * uy).astype(np.float32)


def evaluate_placement(
    world: World,
    reflectors: tuple[Reflector, ...] | list[Reflector] | None = None,
    *,
    required_visible: int = 3,
    max_range_m: float | None = None,
    sample_spacing_m: float = 0.25,
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M,
    raster: GroundTruthRaster | None = None,
) -> PlacementReport:
    """Check ``reflectors`` (default: the world's own) over the reachable free space."""
    refl = tuple(world.reflectors if reflectors is None else reflectors)
    if max_range_m is None:
        diam = min((r.diameter_m for r in refl), default=DEFAULT_REFLECTOR_DIAMETER_M)
        max_range_m = reflector_detection_range_m(diam)
    raster = raster or rasterize_world(world, robot_radius_m=robot_radius_m)
    samples, spacing = _samples(raster, sample_spacing_m)
    pts = np.array([[r.x_m, r.y_m] for r in refl], dtype=float).reshape(-1, 2)
    vis = _visibility(samples, pts, world, max_range_m)
    return _report(refl, samples, spacing, max_range_m, vis, pts, required_visible)


def _report(refl, samples, spacing, max_range_m, vis, pts, required_visible) -> PlacementReport:
    counts = vis.sum(axis=1) if len(samples) else np.zeros(0, int)
    if len(pts) and len(samples):
        a, b, c = _info_terms(samples, pts)
        g = gdop_from_information((a * vis).sum(1), (b * vis).sum(1), (c * vis).sum(1))
    else:
        g = np.full(len(samples), np.inf)
    g = np.atleast_1d(g)
    worst_i = int(np.argmax(g)) if len(g) else 0
    return PlacementReport(
        reflectors=tuple(refl),
        num_samples=len(samples),
        sample_spacing_m=spacing,
        max_range_m=float(max_range_m),
        min_visible=int(counts.min()) if len(counts) else 0,
        fraction_below_min=float((counts < required_visible).mean()) if len(counts) else 1.0,
        required_visible=required_visible,
        worst_gdop=float(g.max()) if len(g) else math.inf,
        # "inverted_cdf": a sample's own value, so samples where GDOP is inf give inf, not nan
        p95_gdop=float(np.percentile(g, 95, method="inverted_cdf")) if len(g) else math.inf,
        median_gdop=float(np.percentile(g, 50, method="inverted_cdf")) if len(g) else math.inf,
        worst_sample_xy=(float(samples[worst_i, 0]), float(samples[worst_i, 1]))
        if len(samples)
        else (math.nan, math.nan),
    )


def _candidates(
    world: World,
    raster: GroundTruthRaster,
    diameter_m: float,
    spacing_m: float,
    rng: np.random.Generator,
    index: SegmentGrid,
) -> np.ndarray:
    offset = diameter_m / 2 + 0.06
    out = []
    for x1, y1, x2, y2 in world.segments:
        dx, dy = x2 - x1, y2 - y1
        length = math.hypot(dx, dy)
        if length < 1e-6:
            continue
        tx, ty = dx / length, dy / length
        n = max(1, int(length // spacing_m))
        ts = (np.arange(n) + 0.5 + rng.uniform(-0.35, 0.35, n)) * (length / n)
        for side in (-1.0, 1.0):
            nx, ny = -ty * side * offset, tx * side * offset
            for t in ts:
                out.append((x1 + tx * t + nx, y1 + ty * t + ny))
    pts = np.array(out, dtype=float).reshape(-1, 2)
    if len(pts) == 0:
        return pts
    # inside the explored free region and clear of every surface
    iy, ix = raster.frame.cells_of(pts)
    h, w = raster.shape
    ok = (iy >= 0) & (iy < h) & (ix >= 0) & (ix < w)
    ok[ok] = raster.free_connected[iy[ok], ix[ok]]
    pts = pts[ok]
    return pts[~index.near(pts, diameter_m / 2 + 0.03)]


@numba.njit(cache=True, nogil=True, inline="always")
def _gdop(a: float, b: float, c: float) -> float:
    det = a * c - b * b
    return math.sqrt((a + c) / det) if det > 1e-9 else math.inf


@numba.njit(cache=True, nogil=True, inline="always")
def _cost(count: int, g: float, required: int) -> float:
    return (
        _DEFICIT_WEIGHT * max(required - count, 0)
        + 0.5 * max(required + 1 - count, 0)
        + min(g, _GDOP_CAP)
    )


@numba.njit(cache=True, nogil=True)
def _greedy_kernel(
    ptr, rows, ux, uy, n_samples, cand, min_sep, limit, fixed_count, required, max_gdop
):
    """The greedy choice of :func:`place_reflectors` over the visibility lists: candidate
    ``j`` sees samples ``rows[ptr[j]:ptr[j+1]]`` along the unit vectors ``ux, uy``."""
    n_cand = cand.shape[0]
    chosen = np.empty(min(limit, n_cand), np.int64)
    n_chosen = 0
    available = np.ones(n_cand, np.bool_)
    cnt = np.zeros(n_samples, np.int64)
    ia = np.zeros(n_samples)
    ib = np.zeros(n_samples)
    ic = np.zeros(n_samples)
    g_now = np.full(n_samples, math.inf)
    cost_now = np.empty(n_samples)
    while n_chosen < limit:
        done = True
        for i in range(n_samples):
            g_now[i] = _gdop(ia[i], ib[i], ic[i])
            cost_now[i] = _cost(cnt[i], g_now[i], required)
            if cnt[i] < required or not g_now[i] <= max_gdop:
                done = False
        if done and not fixed_count:
            break
        best = -math.inf
        best_j = -1
        for j in range(n_cand):
            if not available[j]:
                continue
            score = 0.0
            for k in range(ptr[j], ptr[j + 1]):
                i = rows[k]
                x = ux[k]
                y = uy[k]
                g = _gdop(ia[i] + x * x, ib[i] + x * y, ic[i] + y * y)
                score += cost_now[i] - _cost(cnt[i] + 1, g, required)
            if score > best:
                best = score
                best_j = j
        if best_j < 0 or not math.isfinite(best) or (not fixed_count and best <= 1e-9):
            break
        chosen[n_chosen] = best_j
        n_chosen += 1
        for k in range(ptr[best_j], ptr[best_j + 1]):
            i = rows[k]
            x = ux[k]
            y = uy[k]
            cnt[i] += 1
            ia[i] += x * x
            ib[i] += x * y
            ic[i] += y * y
        for j in range(n_cand):
            dx = cand[j, 0] - cand[best_j, 0]
            dy = cand[j, 1] - cand[best_j, 1]
            if math.sqrt(dx * dx + dy * dy) < min_sep:
                available[j] = False
    return chosen[:n_chosen]


def place_reflectors(
    world: World,
    *,
    diameter_m: float = DEFAULT_REFLECTOR_DIAMETER_M,
    required_visible: int = 3,
    max_gdop: float = 3.0,
    max_range_m: float | None = None,
    count: int | None = None,
    max_reflectors: int = 400,
    min_separation_m: float = 0.8,
    sample_spacing_m: float = 0.25,
    candidate_spacing_m: float = 0.5,
    robot_radius_m: float = DEFAULT_ROBOT_RADIUS_M,
    seed: int = 0,
) -> PlacementReport:
    """Propose reflectors on the walls of ``world`` (its own reflectors are ignored).

    With ``count`` given, exactly that many are placed (best effort if it is too few);
    otherwise as many as needed, at most ``max_reflectors``. Returns the report of the set.
    """
    rng = np.random.default_rng(seed)
    if max_range_m is None:
        max_range_m = reflector_detection_range_m(diameter_m)
    raster = rasterize_world(world, robot_radius_m=robot_radius_m)
    area = float(raster.robot_reachable.sum()) * raster.resolution_m**2
    spacing = max(sample_spacing_m, math.sqrt(area / 4000.0))
    samples, spacing = _samples(raster, spacing)
    index = SegmentGrid.build(world.segments)
    cand = _candidates(world, raster, diameter_m, candidate_spacing_m, rng, index)
    if len(cand) > 1500:
        cand = cand[rng.choice(len(cand), 1500, replace=False)]
    vis = _visibility(samples, cand, world, max_range_m, index)
    # visibility by candidate (compressed columns) with the unit vectors reflector -> sample
    cols, rows = np.nonzero(vis.T)
    ptr = np.searchsorted(cols, np.arange(len(cand) + 1)).astype(np.int64)
    d = samples[rows] - cand[cols]
    n = np.linalg.norm(d, axis=1)
    n[n == 0] = np.inf
    limit = count if count is not None else max_reflectors
    chosen = _greedy_kernel(
        ptr,
        rows.astype(np.int64),
        d[:, 0] / n,
        d[:, 1] / n,
        len(samples),
        cand,
        float(min_separation_m),
        int(limit),
        count is not None,
        int(required_visible),
        float(max_gdop),
    )
    chosen = [int(j) for j in chosen]
    refl = tuple(Reflector(float(cand[j, 0]), float(cand[j, 1]), diameter_m) for j in chosen)
    pts = cand[chosen].reshape(-1, 2)
    return _report(refl, samples, spacing, max_range_m, vis[:, chosen], pts, required_visible)
