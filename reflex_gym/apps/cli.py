"""The ``reflex`` command line.

Subcommands (``reflex COMMAND --help`` for each):

* ``reflex world list``: the built-in worlds.
* ``reflex world show WORLD --out world.png``: draw a world's ground truth.
* ``reflex world generate --kind rooms|corridor|obstacles --seed N --out world.yaml``.
* ``reflex world check WORLD``: reflector visibility and GDOP over the reachable free space.
* ``reflex world place WORLD --out world.yaml``: place reflectors automatically.
* ``reflex scan WORLD --pose X Y THETA --out scan.png``: one simulated S300 scan.
* ``reflex explore [--world W] [--agent A]``: explore a world end to end (the main job).
* ``reflex train`` / ``reflex evaluate``: learned explorers (:mod:`train`).
* ``reflex deploy`` / ``reflex rehearse`` / ``reflex emulate s300``: the robot (:mod:`hardware.cli`).
* ``reflex map [WORLD] --out DIR``: scans at the world's reference poses into an occupancy map.
* ``reflex localize [WORLD]``: the thesis's localization resolution experiment (Table 4.1).
* ``reflex s300 record|decode|view``: bring-up tools for a real scanner.

``WORLD`` is a built-in name, a world file (``.yaml``) or a ROS map_server ``.yaml``.
Poses on the command line are metres and degrees (counter-clockwise), world frame.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path

from reflex_gym import __version__

__all__ = ["main"]


class CliError(Exception):
    """An error to report to the user as ``reflex: error: ...`` with exit code 2."""


def _load(name: str, seed: int = 0):
    from reflex_gym.world.load import load_world

    return load_world(name, seed=seed)


def _cmd_world_list(args: argparse.Namespace) -> int:
    from reflex_gym.world.load import BUILTIN_WORLDS, DEFAULT_WORLD

    print(f"{'name':22s} {'size (m)':>12s} {'segments':>8s} {'reflectors':>10s}  description")
    for name in BUILTIN_WORLDS:
        w = _load(name)
        x0, y0, x1, y1 = w.bounds
        mark = " (default)" if name == DEFAULT_WORLD else ""
        desc = w.description.split(". ")[0]
        print(
            f"{name:22s} {x1 - x0:5.1f} x {y1 - y0:4.1f} {len(w.segments):8d} "
            f"{len(w.reflectors):10d}  {desc}{mark}"
        )
    print("\nAlso: any world file (.yaml), a ROS map_server .yaml, or `reflex world generate`.")
    return 0


def _cmd_world_show(args: argparse.Namespace) -> int:
    from reflex_gym.render import draw_world, save_image

    world = _load(args.world, args.seed)
    canvas = draw_world(world)
    out = save_image(canvas.image, args.out)
    print(world.summary())
    print(f"wrote {out}")
    return 0


def _cmd_world_generate(args: argparse.Namespace) -> int:
    from reflex_gym.world.format import save_world
    from reflex_gym.world.generate import generate_world

    world = generate_world(args.kind, args.seed, num_obstacles=args.num_obstacles)
    out = Path(args.out) if args.out else Path(f"{world.name}.yaml")
    save_world(world, out)
    print(world.summary())
    print(f"wrote {out}")
    if args.png:
        from reflex_gym.render import draw_world, save_image

        print(f"wrote {save_image(draw_world(world).image, args.png)}")
    return 0


def _cmd_world_check(args: argparse.Namespace) -> int:
    from reflex_gym.world.placement import evaluate_placement
    from reflex_gym.world.raster import rasterize_world

    world = _load(args.world, args.seed)
    raster = rasterize_world(world, robot_radius_m=args.robot_radius)
    report = evaluate_placement(
        world,
        raster=raster,
        max_range_m=args.range,
        sample_spacing_m=args.spacing,
        robot_radius_m=args.robot_radius,
    )
    print(world.summary())
    print(report.summary())
    bad_poses = [
        rp.label
        for rp in world.reference_poses
        if not raster.is_free_point(rp.pose.x_m, rp.pose.y_m, clearance_m=0.0)
    ]
    if world.reference_poses:
        print(
            f"reference poses in free space: {len(world.reference_poses) - len(bad_poses)}/"
            f"{len(world.reference_poses)}"
            + (f" (not: {', '.join(bad_poses)})" if bad_poses else "")
        )
    return 0 if report.ok and not bad_poses else 1


def _cmd_world_place(args: argparse.Namespace) -> int:
    from reflex_gym.world.format import save_world
    from reflex_gym.world.placement import place_reflectors

    world = _load(args.world, args.seed)
    report = place_reflectors(
        world,
        diameter_m=args.diameter,
        count=args.count,
        seed=args.seed,
        max_gdop=args.max_gdop,
        max_range_m=args.range,
    )
    placed = world.with_reflectors(report.reflectors)
    save_world(placed, args.out)
    print(report.summary())
    print(f"wrote {args.out}")
    if args.png:
        from reflex_gym.render import draw_world, save_image

        print(f"wrote {save_image(draw_world(placed).image, args.png)}")
    return 0 if report.ok else 1


def _pose_from_args(values: Sequence[float]):
    from reflex_gym.geometry import Pose2D, wrap_angle

    x, y, theta_deg = (float(v) for v in values)
    if not all(math.isfinite(v) for v in (x, y, theta_deg)):
        raise CliError(f"--pose must be finite numbers, got {list(values)}")
    return Pose2D(x, y, float(wrap_angle(math.radians(theta_deg))))


def _noise(args: argparse.Namespace):
    from reflex_gym.sim.s300 import S300NoiseModel

    return S300NoiseModel.noiseless() if args.noiseless else S300NoiseModel()


def _cmd_scan(args: argparse.Namespace) -> int:
    import numpy as np

    from reflex_gym.render import draw_scan, draw_world, save_image
    from reflex_gym.sim.s300 import SimulatedS300

    world = _load(args.world, args.seed)
    pose = _pose_from_args(args.pose)
    sensor = SimulatedS300(world, noise=_noise(args), seed=args.seed)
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
    from reflex_gym.mapping.map_files import save_map_server, save_png, save_preview_png
    from reflex_gym.mapping.occupancy import OccupancyGrid
    from reflex_gym.render import draw_poses, draw_scan, draw_world, save_image
    from reflex_gym.sim.s300 import SimulatedS300
    from reflex_gym.world.coverage import coverage_report
    from reflex_gym.world.load import DEFAULT_WORLD
    from reflex_gym.world.raster import rasterize_world

    world = _load(args.world or DEFAULT_WORLD, args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.pose:
        poses = [(f"pose {i + 1}", _pose_from_args(p)) for i, p in enumerate(args.pose)]
    else:
        steps = [rp for rp in world.reference_poses if rp.label.startswith("step")]
        chosen = steps or list(world.reference_poses)
        poses = [("start", world.start_pose)] + [
            (rp.label, rp.pose) for rp in chosen if rp.pose != world.start_pose
        ]
    sensor = SimulatedS300(world, noise=_noise(args), seed=args.seed)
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


def _make_agent(spec: str, resolution_m: float, seed: int):
    """An agent by name (reference, frontier, random, learned) or a saved model's path."""
    from reflex_gym.agents import AGENTS, make_agent

    if spec in AGENTS:
        kwargs = {"map_resolution_m": resolution_m}
        if spec == "random":
            kwargs["seed"] = seed
        return make_agent(spec, **kwargs)
    from reflex_gym.agents.learned import load_learned_agent

    return load_learned_agent(spec)


def _cmd_explore(args: argparse.Namespace) -> int:
    from reflex_gym.apps.explore_job import STEP_TABLE_HEADER, format_step, run_exploration
    from reflex_gym.envs.explore import STOP_CONDITIONS, ExploreEnv
    from reflex_gym.world.load import DEFAULT_WORLD

    world = args.world or DEFAULT_WORLD
    env = ExploreEnv(
        world,
        fidelity=args.fidelity,
        map_size_cells=args.size,
        map_resolution_m=args.resolution,
        render_mode="rgb_array",
        stop_on=("no_frontier",) if args.until == "explored" else STOP_CONDITIONS,
    )
    agent = _make_agent(args.agent, args.resolution, args.seed)
    out = Path(args.out)
    print(
        f"exploring {world} with the {args.agent} agent ({args.fidelity} fidelity, seed {args.seed}); "
        f"writing to {out}/"
    )
    print(STEP_TABLE_HEADER)

    def show(r) -> None:
        print(format_step(r), flush=True)

    summary = run_exploration(
        env, agent, out, seed=args.seed, max_steps=args.max_steps, on_step=show
    )
    s = summary
    print(
        f"\nstopped: {s['stopped']}\n"
        f"steps {s['steps']}, path {s['path_length_m']:.1f} m, simulated time {s['sim_time_s']:.1f} s "
        f"(wall {s['wall_time_s']:.1f} s), collisions {s['collisions']}\n"
        f"searched {100 * s['coverage']:.1f} % of the {s['reachable_free_m2']:.1f} m^2 reachable free area; "
        f"occupied precision {100 * s['occupied_precision']:.1f} %, recall {100 * s['occupied_recall']:.1f} %\n"
        f"planner time per decision p50 {s['planner_ms_p50'] or 0:.1f} ms, p95 {s['planner_ms_p95'] or 0:.1f} ms"
    )
    print(f"wrote {out}/: " + ", ".join(s["files"]))
    return 130 if s["stopped"].startswith("interrupted") else 0


def _thesis_frame(pose) -> tuple[float, float, float]:
    """(X_t cm, Y_t cm, heading deg clockwise) of a REP-103 pose (SPEC.md section 2)."""
    return (-100.0 * pose.y_m + 0.0, 100.0 * pose.x_m + 0.0, -math.degrees(pose.heading_rad) + 0.0)


def _cmd_localize(args: argparse.Namespace) -> int:
    from reflex_gym.apps.localization_experiment import resolution_experiment

    world = _load(args.world, args.seed)
    rep = resolution_experiment(world, repetitions=args.repetitions, seed=args.seed)
    print(
        f"Resolution of the localization system in {world.name}: {rep.repetitions} repetitions, "
        f"default S300 noise; thesis frame (X right, Y forward, cm; heading clockwise, deg)"
    )
    print("estimates of the first repetition:")
    head = f"{'target':8s} {'calculated':>22s} | {'thesis method':>22s} {'error':>18s} | {'default (wls)':>22s} {'error':>18s}"
    print(head)
    print("-" * len(head))

    def fmt(p) -> str:
        x, y, t = p
        return f"({x:6.1f}, {y:6.1f}, {t:6.1f})"

    for k, truth in enumerate(rep.targets):
        tc = _thesis_frame(truth)
        row = f"{k + 1:<8d} {fmt(tc):>22s}"
        for m in ("thesis", "wls"):
            est = rep.first_run[m][k]
            if est is None:
                row += f" | {'not ok':>22s} {'':>18s}"
                continue
            te = _thesis_frame(est)
            dt = (te[2] - tc[2] + 180.0) % 360.0 - 180.0
            err = f"{abs(te[0] - tc[0]):4.2f} {abs(te[1] - tc[1]):4.2f} {abs(dt):5.3f}"
            row += f" | {fmt(te):>22s} {err:>18s}"
        print(row)
    print()
    print(f"RMSE over all repetitions ({rep.repetitions} x {len(rep.targets)} fixes):")
    print(
        f"{'method':16s} {'X (cm)':>8s} {'Y (cm)':>8s} {'theta (deg)':>12s} {'max pos (cm)':>13s} {'not ok':>7s}"
    )
    for m, label in (("thesis", "thesis method"), ("wls", "default (wls)")):
        st = rep.stats[m]
        # thesis X is -y, thesis Y is x
        print(
            f"{label:16s} {100 * st.rmse_y_m:8.2f} {100 * st.rmse_x_m:8.2f} {st.rmse_heading_deg:12.3f} "
            f"{100 * st.max_position_m:13.2f} {rep.failures[m]:7d}"
        )
    print(f"{'thesis real S300':16s} {1.24:8.2f} {1.50:8.2f} {0.728:12.3f} {'(Table 4.2)':>13s}")
    return 0


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="reflex", description="reflex-gym: S300 + reflectors exploration"
    )
    p.add_argument("--version", action="version", version=f"reflex-gym {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    world = sub.add_parser("world", help="list, show, generate, check and place worlds")
    wsub = world.add_subparsers(dest="world_command", required=True, metavar="ACTION")
    wl = wsub.add_parser("list", help="the built-in worlds")
    wl.set_defaults(func=_cmd_world_list)

    ws = wsub.add_parser("show", help="draw a world's ground truth to PNG")
    ws.add_argument("world", help="built-in name, world file or ROS map_server .yaml")
    ws.add_argument("--out", default="world.png", help="PNG to write (default world.png)")
    ws.add_argument("--seed", type=int, default=0, help="seed for automatic reflector placement")
    ws.set_defaults(func=_cmd_world_show)

    wg = wsub.add_parser("generate", help="a seeded procedural world")
    wg.add_argument("--kind", choices=("rooms", "corridor", "obstacles"), default="rooms")
    wg.add_argument("--seed", type=int, default=0)
    wg.add_argument("--num-obstacles", type=int, default=None, help="obstacles kind: clutter count")
    wg.add_argument("--out", default=None, help="world file to write (default gen-KIND-SEED.yaml)")
    wg.add_argument("--png", default=None, help="also draw it to this PNG")
    wg.set_defaults(func=_cmd_world_generate)

    wc = wsub.add_parser("check", help="reflector visibility and GDOP over the reachable space")
    wc.add_argument("world")
    wc.add_argument(
        "--range", type=float, default=None, help="visibility range, m (default: from diameter)"
    )
    wc.add_argument("--spacing", type=float, default=0.25, help="sample spacing, m")
    wc.add_argument("--robot-radius", type=float, default=0.25, help="robot radius, m")
    wc.add_argument("--seed", type=int, default=0)
    wc.set_defaults(func=_cmd_world_check)

    wp = wsub.add_parser("place", help="place reflectors automatically and write a world file")
    wp.add_argument("world")
    wp.add_argument("--out", required=True, help="world file to write")
    wp.add_argument(
        "--count", type=int, default=None, help="exactly this many (default: as needed)"
    )
    wp.add_argument("--diameter", type=float, default=0.08, help="reflector diameter, m")
    wp.add_argument("--max-gdop", type=float, default=3.0)
    wp.add_argument("--range", type=float, default=None, help="visibility range, m")
    wp.add_argument("--png", default=None, help="also draw the result to this PNG")
    wp.add_argument("--seed", type=int, default=0)
    wp.set_defaults(func=_cmd_world_place)

    sc = sub.add_parser("scan", help="one simulated S300 scan drawn over the world")
    sc.add_argument("world")
    sc.add_argument(
        "--pose",
        nargs=3,
        type=float,
        required=True,
        metavar=("X", "Y", "THETA"),
        help="robot pose: metres, metres, degrees CCW (world frame)",
    )
    sc.add_argument("--out", default="scan.png")
    sc.add_argument("--seed", type=int, default=0, help="noise seed")
    sc.add_argument("--noiseless", action="store_true", help="exact ranges, no dropouts")
    sc.add_argument(
        "--words", default=None, help="also write the 541 measurement words (1082 bytes)"
    )
    sc.set_defaults(func=_cmd_scan)

    lo = sub.add_parser(
        "localize", help="the thesis's localization resolution experiment, both methods"
    )
    lo.add_argument(
        "world",
        nargs="?",
        default="thesis-localization",
        help="a world with target points as reference poses",
    )
    lo.add_argument("--repetitions", type=int, default=100, help="noise repetitions (default 100)")
    lo.add_argument("--seed", type=int, default=0)
    lo.set_defaults(func=_cmd_localize)

    from reflex_gym.apps.s300_commands import add_parser as add_s300_parser

    add_s300_parser(sub)

    from reflex_gym.apps.train_commands import add_parsers as add_train_parsers

    add_train_parsers(sub)

    from reflex_gym.apps.robot_commands import add_parsers as add_hardware_parsers

    add_hardware_parsers(sub)

    ex = sub.add_parser(
        "explore",
        help="explore a world with an agent: step table, map, trajectory (the main job)",
        description="Explore a world end to end the thesis's way and write the map, the step "
        "table and the pictures. With no arguments: the default world and the reference agent.",
    )
    ex.add_argument("--world", default=None, help="built-in name, world file or ROS map .yaml")
    ex.add_argument(
        "--agent",
        default="reference",
        help="reference (the thesis planner), frontier, random, learned, or a saved model's path",
    )
    ex.add_argument("--seed", type=int, default=0, help="seeds the scanner noise and the world")
    ex.add_argument("--fidelity", choices=("full", "fast"), default="full")
    ex.add_argument("--out", default="out/explore", help="output folder (default out/explore)")
    ex.add_argument("--max-steps", type=int, default=60, help="step limit (default 60)")
    ex.add_argument(
        "--until",
        choices=("closed", "explored"),
        default="closed",
        help="closed: stop when the thesis's occupied map check closes the map (or nothing "
        "reachable is left); explored: only when nothing reachable is left to search",
    )
    ex.add_argument("--size", type=int, default=800, help="map size in cells (square)")
    ex.add_argument("--resolution", type=float, default=0.05, help="cell size, m")
    ex.set_defaults(func=_cmd_explore)

    mp = sub.add_parser("map", help="build an occupancy map from scans at known poses")
    mp.add_argument("world", nargs="?", default=None, help="default: the default world")
    mp.add_argument(
        "--pose",
        nargs=3,
        type=float,
        action="append",
        metavar=("X", "Y", "THETA"),
        help="scan pose (repeatable); default: start + the world's reference poses",
    )
    mp.add_argument("--out", default="out/map", help="output folder (default out/map)")
    mp.add_argument("--size", type=int, default=800, help="map size in cells (square)")
    mp.add_argument("--resolution", type=float, default=0.05, help="cell size, m")
    mp.add_argument("--seed", type=int, default=0)
    mp.add_argument("--noiseless", action="store_true")
    mp.set_defaults(func=_cmd_map)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``reflex`` console script; returns the exit code."""
    from reflex_gym.hardware.arduino.base import ArduinoError
    from reflex_gym.mapping.map_files import MapFormatError
    from reflex_gym.world.format import WorldFormatError
    from reflex_gym.world.load import UnknownWorldError

    parser = _parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the command, for saved configs
    try:
        return int(args.func(args))
    except (
        CliError,
        WorldFormatError,
        UnknownWorldError,
        MapFormatError,
        ValueError,
        ConnectionError,  # a serial port that cannot be opened or was lost (S300, Arduino)
        TimeoutError,  # a device that does not answer
        ArduinoError,
    ) as exc:
        print(f"reflex: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("reflex: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
