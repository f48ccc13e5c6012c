"""Occupancy-grid update time per S300 scan on the default 800 x 800 map at 5 cm, with the
evidence rule (the default) and the thesis's rule, alternating world by world."""

from __future__ import annotations

import time

import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import MAP_RULES, OccupancyGrid
from reflex_gym.scan import S300_MAX_RANGE_M, Scan
from reflex_gym.sim.s300 import SimulatedS300

from .common import bench_worlds, random_poses


def run(quick: bool = False) -> list[dict]:
    """Per world and rule: p50 / p95 / max of the update time over many scans, and mean
    beam length."""
    rows = []
    n = 300 if quick else 2000
    for world in bench_worlds():
        sensor = SimulatedS300(world, seed=0)
        poses = random_poses(world, n, seed=2)
        scans = [sensor.scan_at(Pose2D(*p)) for p in poses]
        for rule in MAP_RULES:
            rows.append(_world_row(world, rule, poses, scans))
    for rule in MAP_RULES:
        rows.append(_open_field_row(rule, n))
    return rows


def _world_row(world, rule: str, poses: np.ndarray, scans: list[Scan]) -> dict:
    """The update times of ``scans`` (taken at ``poses``, world frame) with ``rule``."""
    n = len(scans)
    grid = OccupancyGrid(rule=rule)
    grid.update(scans[0], Pose2D(0, 0, 0))  # compile / load cache
    times = np.empty(n)
    to_map = world.start_pose.inverse()
    map_poses = [to_map.compose(Pose2D(*p)) for p in poses]
    for i, (scan, mp) in enumerate(zip(scans, map_poses, strict=True)):
        t = time.perf_counter()
        grid.update(scan, mp)
        times[i] = time.perf_counter() - t
    valid = np.concatenate([s.ranges_m[s.valid()] for s in scans])
    return _row(world.name, rule, float(valid.mean()), times)


def _open_field_row(rule: str, n: int) -> dict:
    """The worst case: nothing within range, every beam clears 29.96 m (600 cells)."""
    grid = OccupancyGrid(rule=rule)
    empty = Scan(np.full(541, np.inf), np.zeros(541, bool))
    times = np.empty(n)
    for i in range(n):
        t = time.perf_counter()
        grid.update(empty, Pose2D(0.0, 0.0, 0.01 * i))
        times[i] = time.perf_counter() - t
    return _row("open field (no returns, worst case)", rule, S300_MAX_RANGE_M, times)


def _row(world: str, rule: str, mean_range_m: float, times: np.ndarray) -> dict:
    return {
        "world": world,
        "rule": rule,
        "scans": len(times),
        "mean_range_m": mean_range_m,
        "p50_ms": float(np.percentile(times, 50) * 1e3),
        "p95_ms": float(np.percentile(times, 95) * 1e3),
        "max_ms": float(times.max() * 1e3),
        "updates_per_s": float(1.0 / np.median(times)),
    }


def format_table(rows: list[dict]) -> str:
    """Markdown table of :func:`run`'s rows."""
    lines = [
        "| world | rule | scans | mean range (m) | p50 (ms) | p95 (ms) | max (ms) | updates/s |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['world']} | {r['rule']} | {r['scans']} | {r['mean_range_m']:.2f} | {r['p50_ms']:.3f} | "
            f"{r['p95_ms']:.3f} | {r['max_ms']:.3f} | {r['updates_per_s']:,.0f} |"
        )
    return "\n".join(lines)
