"""``reflex scan`` and ``reflex map``: the simulated S300 and the occupancy grid at known poses."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from reflex_gym.apps.common import (
    finite_float,
    load_world_arg,
    noise_from_args,
    non_negative_int,
    output_dir,
    output_file,
    pose_from_args,
    positive_float,
    positive_int,
)
from reflex_gym.mapping.map_files import save_map_server, save_png, save_preview_png
from reflex_gym.mapping.occupancy import OccupancyGrid
from reflex_gym.render import draw_poses, draw_scan, draw_world, save_image
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.coverage import coverage_report
from reflex_gym.world.load import DEFAULT_WORLD
from reflex_gym.world.raster import rasterize_world

__all__ = ["add_parsers"]


def _cmd_scan(args: argparse.Namespace) -> int:

    world = load_world_arg(args.world, args.seed)
    pose = pose_from_args(args.pose)
    sensor = SimulatedS300(world, noise=noise_from_args(args), seed=args.seed)
    scan = sensor.scan_at(pose)
    canvas = draw_world(world, reference_poses=False)
    draw_scan(canvas, scan, sensor.sensor_pose(pose))
    out = save_image(canvas.image, args.out)
    valid = scan.valid()
    runs = np.flatnonzero(np.diff(np.concatenate([[0], scan.reflector.astype(np.int8), [0]])) != 0)
    clusters = list(zip(runs[::2], runs[1::2] - 1, strict=True))
    print(
        f"scan at ({pose.x_m:.2f}, {pose.y_m:.2f}, {math.degrees(pose.heading_rad):.1f} deg) in {world.name}: "
        f"{int(valid.sum())}/541 returns, range {scan.ranges_m[valid].min():.2f}..{scan.ranges_m[valid].max():.2f} m"
        if valid.any()
        else "no returns"
    )
    print(f"{len(clusters)} groups of reflector beams:")
    for a, b in clusters:
        ang = np.degrees(scan.angles_rad[a : b + 1]).mean()
        print(
            f"  beams {a}..{b} ({b - a + 1}): bearing {ang:+.1f} deg, range {scan.ranges_m[a : b + 1].min():.2f} m"
        )
    if args.words:
        Path(args.words).write_bytes(scan.to_bytes())
        print(f"wrote {args.words} (541 little-endian measurement words)")
    print(f"wrote {out}")
    return 0


def _cmd_map(args: argparse.Namespace) -> int:

    world = load_world_arg(args.world or DEFAULT_WORLD, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.pose:
        poses = [(f"pose {i + 1}", pose_from_args(p)) for i, p in enumerate(args.pose)]
    else:
        steps = [rp for rp in world.reference_poses if rp.label.startswith("step")]
        chosen = steps or list(world.reference_poses)
        poses = [("start", world.start_pose)] + [
            (rp.label, rp.pose) for rp in chosen if rp.pose != world.start_pose
        ]
    sensor = SimulatedS300(world, noise=noise_from_args(args), seed=args.seed)
    grid = OccupancyGrid(args.size, args.size, args.resolution)
    map_frame = sensor.sensor_pose(poses[0][1])
    to_map = map_frame.inverse()
    canvas = draw_world(world, reference_poses=False)
    raster = rasterize_world(world)
    print(
        f"{'pose':10s} {'x (m)':>7s} {'y (m)':>7s} {'theta (deg)':>11s} {'returns':>7s} {'searched':>9s}"
    )
    for label, pose in poses:
        scan = sensor.scan_at(pose)
        spose = sensor.sensor_pose(pose)
        grid.update(scan, to_map.compose(spose))
        draw_scan(canvas, scan, spose, label=False)
        cov = coverage_report(grid, raster, map_frame)
        print(
            f"{label:10s} {pose.x_m:7.2f} {pose.y_m:7.2f} {math.degrees(pose.heading_rad):11.1f} "
            f"{int(scan.valid().sum()):7d} {100 * cov.searched_fraction:8.1f}%"
        )
    cov = coverage_report(grid, raster, map_frame)
    draw_poses(canvas, [sensor.sensor_pose(p) for _, p in poses])
    save_png(grid, out / "map.png")
    save_preview_png(grid, out / "map_preview.png")
    save_map_server(grid, out / "map")
    save_image(canvas.image, out / "scans.png")
    save_image(draw_world(world).image, out / "world.png")
    summary = {
        "world": world.name,
        "poses": len(poses),
        "resolution_m": grid.resolution_m,
        "map_cells": list(grid.shape),
        "cells": grid.counts(),
        "searched_fraction": cov.searched_fraction,
        "occupied_precision": cov.occupied_precision,
        "occupied_recall": cov.occupied_recall,
        "free_area_m2": cov.free_area_m2,
        "searched_area_m2": cov.searched_area_m2,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    print(
        f"searched {100 * cov.searched_fraction:.1f} % of {cov.free_area_m2:.1f} m^2 reachable free area; "
        f"occupied precision {100 * cov.occupied_precision:.1f} %, recall {100 * cov.occupied_recall:.1f} %"
    )
    print(
        f"wrote {out}/map.png, map_preview.png, map.pgm, map.yaml, scans.png, world.png, summary.json"
    )
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``scan`` and ``map`` to the ``reflex`` command line."""
    sc = sub.add_parser("scan", help="one simulated S300 scan drawn over the world")
    sc.add_argument("world")
    sc.add_argument(
        "--pose",
        nargs=3,
        type=finite_float,
        required=True,
        metavar=("X", "Y", "THETA"),
        help="robot pose: metres, metres, degrees CCW (world frame)",
    )
    sc.add_argument("--out", type=output_file, default="scan.png")
    sc.add_argument("--seed", type=non_negative_int, default=0, help="noise seed")
    sc.add_argument("--noiseless", action="store_true", help="exact ranges, no dropouts")
    sc.add_argument(
        "--words", default=None, help="also write the 541 measurement words (1082 bytes)"
    )
    sc.set_defaults(func=_cmd_scan)

    mp = sub.add_parser("map", help="build an occupancy map from scans at known poses")
    mp.add_argument("world", nargs="?", default=None, help="default: the default world")
    mp.add_argument(
        "--pose",
        nargs=3,
        type=finite_float,
        action="append",
        metavar=("X", "Y", "THETA"),
        help="scan pose (repeatable); default: start + the world's reference poses",
    )
    mp.add_argument(
        "--out", type=output_dir, default="out/map", help="output folder (default out/map)"
    )
    mp.add_argument("--size", type=positive_int, default=800, help="map size in cells (square)")
    mp.add_argument("--resolution", type=positive_float, default=0.05, help="cell size, m")
    mp.add_argument("--seed", type=non_negative_int, default=0)
    mp.add_argument("--noiseless", action="store_true")
    mp.set_defaults(func=_cmd_map)
