"""``reflex world list|show|generate|check|place``: built-in, file, ROS-map and generated
worlds, and their reflectors."""

from __future__ import annotations

import argparse
from pathlib import Path

from reflex_gym.apps.common import (
    load_world_arg,
    non_negative_int,
    output_file,
    positive_float,
    positive_int,
)
from reflex_gym.render import draw_world, save_image
from reflex_gym.world.building import building_raster, save_building
from reflex_gym.world.format import save_world
from reflex_gym.world.generate import ALL_WORLD_KINDS, generate_world
from reflex_gym.world.load import BUILTIN_WORLDS, DEFAULT_WORLD
from reflex_gym.world.placement import evaluate_placement, place_reflectors
from reflex_gym.world.raster import rasterize_world

__all__ = ["add_parsers"]


def _cmd_world_list(args: argparse.Namespace) -> int:
    print(f"{'name':22s} {'size (m)':>12s} {'segments':>8s} {'reflectors':>10s}  description")
    for name in BUILTIN_WORLDS:
        w = load_world_arg(name)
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
    world = load_world_arg(args.world, args.seed)
    canvas = draw_world(world)
    out = save_image(canvas.image, args.out)
    print(world.summary())
    print(f"wrote {out}")
    return 0


def _cmd_world_generate(args: argparse.Namespace) -> int:
    if args.kind == "building":
        # a floor of pixels: written as a ROS map (PGM + YAML with the start and reflectors)
        building = building_raster(args.seed)
        world = generate_world("building", args.seed, place=not args.no_reflectors)
        out = Path(args.out) if args.out else Path(f"{world.name}.yaml")
        pgm, yml = save_building(
            building,
            out.with_suffix(""),
            None if args.no_reflectors else [(r.x_m, r.y_m) for r in world.reflectors],
        )
        print(world.summary())
        print(f"wrote {yml} and {pgm}")
    else:
        world = generate_world(
            args.kind, args.seed, num_obstacles=args.num_obstacles, place=not args.no_reflectors
        )
        out = Path(args.out) if args.out else Path(f"{world.name}.yaml")
        save_world(world, out)
        print(world.summary())
        print(f"wrote {out}")
    if args.png:
        print(f"wrote {save_image(draw_world(world).image, args.png)}")
    return 0


def _cmd_world_check(args: argparse.Namespace) -> int:

    world = load_world_arg(args.world, args.seed)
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

    world = load_world_arg(args.world, args.seed)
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
        print(f"wrote {save_image(draw_world(placed).image, args.png)}")
    return 0 if report.ok else 1


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``world`` and its actions to the ``reflex`` command line."""
    world = sub.add_parser("world", help="list, show, generate, check and place worlds")
    wsub = world.add_subparsers(dest="world_command", required=True, metavar="ACTION")
    wl = wsub.add_parser("list", help="the built-in worlds")
    wl.set_defaults(func=_cmd_world_list)

    ws = wsub.add_parser("show", help="draw a world's ground truth to PNG")
    ws.add_argument("world", help="built-in name, world file or ROS map_server .yaml")
    ws.add_argument(
        "--out", type=output_file, default="world.png", help="PNG to write (default world.png)"
    )
    ws.add_argument(
        "--seed", type=non_negative_int, default=0, help="seed for automatic reflector placement"
    )
    ws.set_defaults(func=_cmd_world_show)

    wg = wsub.add_parser("generate", help="a seeded procedural world")
    wg.add_argument(
        "--kind",
        choices=ALL_WORLD_KINDS,
        default="rooms",
        help="rooms, corridor, obstacles (small drawn worlds) or building (a 15-40 m floor "
        "with doors, furniture and SLAM-map artefacts, written as a ROS map: PGM + YAML)",
    )
    wg.add_argument("--seed", type=non_negative_int, default=0)
    wg.add_argument(
        "--num-obstacles", type=positive_int, default=None, help="obstacles kind: clutter count"
    )
    wg.add_argument(
        "--out",
        type=output_file,
        default=None,
        help="world file to write (default gen-KIND-SEED.yaml)",
    )
    wg.add_argument(
        "--no-reflectors", action="store_true", help="skip reflector placement (fast fidelity)"
    )
    wg.add_argument("--png", type=output_file, default=None, help="also draw it to this PNG")
    wg.set_defaults(func=_cmd_world_generate)

    wc = wsub.add_parser("check", help="reflector visibility and GDOP over the reachable space")
    wc.add_argument("world")
    wc.add_argument(
        "--range",
        type=positive_float,
        default=None,
        help="visibility range, m (default: from diameter)",
    )
    wc.add_argument("--spacing", type=positive_float, default=0.25, help="sample spacing, m")
    wc.add_argument("--robot-radius", type=positive_float, default=0.25, help="robot radius, m")
    wc.add_argument("--seed", type=non_negative_int, default=0)
    wc.set_defaults(func=_cmd_world_check)

    wp = wsub.add_parser("place", help="place reflectors automatically and write a world file")
    wp.add_argument("world")
    wp.add_argument("--out", type=output_file, required=True, help="world file to write")
    wp.add_argument(
        "--count", type=positive_int, default=None, help="exactly this many (default: as needed)"
    )
    wp.add_argument("--diameter", type=positive_float, default=0.08, help="reflector diameter, m")
    wp.add_argument("--max-gdop", type=positive_float, default=3.0)
    wp.add_argument("--range", type=positive_float, default=None, help="visibility range, m")
    wp.add_argument(
        "--png", type=output_file, default=None, help="also draw the result to this PNG"
    )
    wp.add_argument("--seed", type=non_negative_int, default=0)
    wp.set_defaults(func=_cmd_world_place)
