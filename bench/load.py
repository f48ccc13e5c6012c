"""Loading floors: a ROS map read, its pixel edges turned into walls, reflectors placed.

Three maps: the two SLAM maps of ``bench/maps`` and a generated building of 40 m x 26 m
(about 900 m^2 of free space) written as a ROS map first. Each is loaded the way ``reflex
explore --fidelity full`` loads it (:func:`reflex_gym.world.load.load_world` with automatic
reflector placement), best of three, after one load that compiles the kernels.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from reflex_gym.world.building import building_raster, save_building
from reflex_gym.world.load import load_world
from reflex_gym.world.placement import evaluate_placement
from reflex_gym.world.raster import rasterize_world

from .common import SLAM_MAPS


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t


def run(quick: bool = False) -> list[dict]:
    """One row per map: free area, segments, reflectors placed, seconds to load."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        b = building_raster(0, width_m=40.0, height_m=26.0)
        _, yml = save_building(b, Path(tmp) / "building-40x26")
        paths = [*SLAM_MAPS, yml]
        load_world(paths[1])  # compile / load the kernels' cache
        for path in paths:
            best_full = best_walls = float("inf")
            for _ in range(1 if quick else 3):
                world, t_full = _timed(lambda p=path: load_world(p, place_reflectors=True))
                _, t_walls = _timed(lambda p=path: load_world(p, place_reflectors=False))
                best_full, best_walls = min(best_full, t_full), min(best_walls, t_walls)
            raster = rasterize_world(world)
            report = evaluate_placement(world, raster=raster)
            rows.append(
                {
                    "map": Path(path).stem,
                    "free_m2": float(raster.free_connected.sum()) * raster.resolution_m**2,
                    "segments": len(world.segments),
                    "reflectors": len(world.reflectors),
                    "min_visible": report.min_visible,
                    "p95_gdop": report.p95_gdop,
                    "walls_s": best_walls,
                    "load_s": best_full,
                }
            )
    return rows


def format_table(rows: list[dict]) -> str:
    """Markdown table of :func:`run`'s rows."""
    lines = [
        "| map | free m^2 | segments | reflectors placed | fewest seen | GDOP p95 | read + walls s | with placement s |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(
            f"| {r['map']} | {r['free_m2']:.0f} | {r['segments']} | {r['reflectors']} | "
            f"{r['min_visible']} | {r['p95_gdop']:.2f} | "
            f"{r['walls_s']:.2f} | {r['load_s']:.2f} |"
        )
    return "\n".join(lines)
