"""Ray casting throughput: exact-geometry S300 scans per second on one core.

Compares, on the same poses, the shipped caster (:class:`~reflex_gym.world.raycast.FanCaster`:
on map-derived floors the walls cast on their pixels, :mod:`reflex_gym.world.pixel_raycast`;
elsewhere the polar z-buffer, over the grid cells a fan can see on floors of >= 256 segments
and circles), the binned z-buffer on the map-derived floors too, the z-buffer over all the geometry (:func:`~reflex_gym.world.raycast.cast_fans`), a
brute-force kernel that tests every beam against every segment (also numba-compiled) and a
vectorised numpy brute force, so the method choice is justified by ratios from one run.
The floors (two SLAM maps, two generated buildings) carry automatically placed reflectors.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from reflex_gym.scan import (
    S300_ANGLE_MIN_RAD,
    S300_ANGLE_STEP_RAD,
    S300_MAX_RANGE_M,
    S300_NUM_BEAMS,
)
from reflex_gym.world.raycast import FanCaster, cast_fans

from .common import bench_worlds, best_of, floor_worlds, random_poses


@numba.njit(cache=True)
def _brute_numba(poses, segments, circles, out):
    n = out.shape[1]
    for i in range(poses.shape[0]):
        for k in range(n):
            a = poses[i, 2] + S300_ANGLE_MIN_RAD + S300_ANGLE_STEP_RAD * k
            dx, dy = math.cos(a), math.sin(a)
            best = S300_MAX_RANGE_M
            for s in range(segments.shape[0]):
                px = segments[s, 0] - poses[i, 0]
                py = segments[s, 1] - poses[i, 1]
                ex = segments[s, 2] - segments[s, 0]
                ey = segments[s, 3] - segments[s, 1]
                den = dx * ey - dy * ex
                if den == 0.0:
                    continue
                r = (px * ey - py * ex) / den
                u = (px * dy - py * dx) / den
                if 0.0 < r < best and 0.0 <= u <= 1.0:
                    best = r
            for c in range(circles.shape[0]):
                cx = circles[c, 0] - poses[i, 0]
                cy = circles[c, 1] - poses[i, 1]
                b = dx * cx + dy * cy
                disc = b * b - (cx * cx + cy * cy - circles[c, 2] ** 2)
                if disc >= 0 and b > 0:
                    r = b - math.sqrt(disc)
                    if 0.0 < r < best:
                        best = r
            out[i, k] = best


def _brute_numpy(poses, segments):
    ang = poses[:, 2:3] + S300_ANGLE_MIN_RAD + S300_ANGLE_STEP_RAD * np.arange(S300_NUM_BEAMS)
    dx, dy = np.cos(ang)[..., None], np.sin(ang)[..., None]
    px = segments[:, 0] - poses[:, 0:1]
    py = segments[:, 1] - poses[:, 1:2]
    ex, ey = segments[:, 2] - segments[:, 0], segments[:, 3] - segments[:, 1]
    den = dx * ey - dy * ex
    with np.errstate(divide="ignore", invalid="ignore"):
        r = (px[:, None, :] * ey - py[:, None, :] * ex) / den
        u = (px[:, None, :] * dy - py[:, None, :] * dx) / den
    r = np.where((r > 0) & (u >= 0) & (u <= 1), r, np.inf)
    return np.minimum(r.min(axis=2), S300_MAX_RANGE_M)


def run(quick: bool = False) -> list[dict]:
    """Measure every benchmark world; returns one row per world."""
    rows = []
    n_scans = 2000 if quick else 10000
    for world in bench_worlds() + floor_worlds():
        poses = random_poses(world, n_scans, seed=1)
        seg, kinds, circ = world.segments, world.segment_kinds, world.reflector_circles
        args = (
            S300_ANGLE_MIN_RAD,
            S300_ANGLE_STEP_RAD,
            S300_NUM_BEAMS,
            S300_MAX_RANGE_M,
            seg,
            kinds,
            circ,
            world.segment_one_sided,
        )
        caster = FanCaster(seg, kinds, circ, world.segment_one_sided, pixels=world.pixel_walls)
        binned = FanCaster(seg, kinds, circ, world.segment_one_sided)
        fan = args[:4]
        caster.cast_many(poses[:2], *fan)  # compile / load cache
        binned.cast_many(poses[:2], *fan)
        cast_fans(poses[:2], *args)
        t_fast = best_of(caster.cast_many, poses, *fan, repeats=3 if quick else 5) / n_scans
        t_binned = (
            best_of(binned.cast_many, poses, *fan, repeats=3 if quick else 5) / n_scans
            if caster.pixel_scene is not None
            else t_fast
        )
        t_plain = best_of(cast_fans, poses, *args, repeats=3 if quick else 5) / n_scans
        sub = poses[: max(50, n_scans // 20)]
        out = np.empty((len(sub), S300_NUM_BEAMS))
        _brute_numba(sub[:1], seg, circ, out[:1])
        t_brute = best_of(_brute_numba, sub, seg, circ, out, repeats=3) / len(sub)
        fast_r, fast_k, fast_i = caster.cast_many(sub, *fan)
        agree = float(np.max(np.abs(fast_r - out)))
        # the hit's segment or reflector, against the z-buffer over everything (a corner is
        # two surfaces at one range: either may be named)
        plain_r, plain_k, plain_i = cast_fans(sub, *args)
        same = (fast_k == plain_k) & ((fast_i == plain_i) | (np.abs(fast_r - plain_r) < 1e-9))
        sub_np = poses[:20]
        t_numpy = best_of(_brute_numpy, sub_np, seg, repeats=2) / len(sub_np)
        rows.append(
            {
                "world": world.name,
                "segments": len(seg),
                "reflectors": len(circ),
                "scans_per_s": 1.0 / t_fast,
                "mrays_per_s": S300_NUM_BEAMS / t_fast / 1e6,
                "us_per_scan": t_fast * 1e6,
                "method": "pixels"
                if caster.pixel_scene is not None
                else ("binned z-buffer" if caster.uses_grid else "z-buffer"),
                "binned_us": t_binned * 1e6,
                "same_hit_fraction": float(same.mean()),
                "plain_us": t_plain * 1e6,
                "brute_numba_us": t_brute * 1e6,
                "speedup_vs_brute_numba": t_brute / t_fast,
                "brute_numpy_us": t_numpy * 1e6,
                "max_abs_diff_m": agree,
            }
        )
    return rows


def format_table(rows: list[dict]) -> str:
    """Markdown table of :func:`run`'s rows."""
    lines = [
        "| world | segments | reflectors | method | scans/s | M rays/s | us/scan | binned z-buffer us/scan | z-buffer over all us/scan | brute numba us/scan | speed-up | numpy brute us/scan | max diff (m) | same hit |",
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['world']} | {r['segments']} | {r['reflectors']} | {r['method']} | {r['scans_per_s']:,.0f} | {r['mrays_per_s']:.1f} | "
            f"{r['us_per_scan']:.1f} | {r['binned_us']:.1f} | {r['plain_us']:.1f} | {r['brute_numba_us']:.0f} | {r['speedup_vs_brute_numba']:.1f}x | "
            f"{r['brute_numpy_us']:.0f} | {r['max_abs_diff_m']:.1e} | {r['same_hit_fraction']:.4f} |"
        )
    return "\n".join(lines)
