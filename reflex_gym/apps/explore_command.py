"""``reflex explore``: the main job on the command line (:mod:`reflex_gym.apps.explore_job`)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from reflex_gym.agents import make_agent
from reflex_gym.apps.common import (
    non_negative_int,
    output_dir,
    output_file,
    positive_float,
    positive_int,
)
from reflex_gym.apps.explore_job import (
    STEP_TABLE_HEADER,
    format_step,
    run_exploration,
    terminate_like_ctrl_c,
)
from reflex_gym.apps.flight_recorder import FlightRecorder
from reflex_gym.envs.explore import AREA_PER_STEP_M2, STOP_CONDITIONS, ExploreEnv
from reflex_gym.mapping.occupancy import MAP_RULES
from reflex_gym.motion.sensing import FIDELITIES
from reflex_gym.world.load import DEFAULT_WORLD

__all__ = ["add_parsers"]


def _cmd_explore(args: argparse.Namespace) -> int:

    world = args.world or DEFAULT_WORLD
    t0 = time.perf_counter()
    env = ExploreEnv(
        world,
        fidelity=args.fidelity,
        map_size_cells=args.size,
        map_resolution_m=args.resolution,
        render_mode="rgb_array",
        stop_on=("no_frontier", "stall") if args.until == "explored" else STOP_CONDITIONS,
        map_rule=args.map_rule,
    )
    agent = make_agent(args.agent, map_resolution_m=args.resolution, seed=args.seed)
    load_s = time.perf_counter() - t0
    out = Path(args.out)
    print(
        f"exploring {world} with the {args.agent} agent ({args.fidelity} fidelity, seed {args.seed}); "
        f"map {env.map_size_cells} x {env.map_size_cells} cells of {args.resolution} m; "
        f"writing to {out}/"
    )
    print(STEP_TABLE_HEADER)

    def show(r) -> None:
        print(format_step(r), flush=True)

    recorder = FlightRecorder(args.log) if args.log else None
    with terminate_like_ctrl_c():
        summary = run_exploration(
            env,
            agent,
            out,
            seed=args.seed,
            max_steps=args.max_steps,
            on_step=show,
            load_time_s=load_s,
            recorder=recorder,
            run_facts={
                "command": "explore",
                "world": str(world),
                "agent": args.agent,
                "seed": args.seed,
            },
        )
    s = summary
    if "coverage" not in s:  # stopped before the robot system was made
        print(f"\nstopped: {s['stopped']}\nwrote {out}/: " + ", ".join(s["files"]))
        return 130
    print(
        f"\nstopped: {s['stopped']}\n"
        f"steps {s['steps']}, path {s['path_length_m']:.1f} m, simulated time {s['sim_time_s']:.1f} s "
        f"(wall {s['wall_time_s']:.1f} s, of which loading {s['load_time_s']:.1f} s), "
        f"collisions {s['collisions']}\n"
        f"searched {100 * s['coverage']:.1f} % of the {s['reachable_free_m2']:.1f} m^2 reachable free area; "
        f"occupied precision {100 * s['occupied_precision']:.1f} %, recall {100 * s['occupied_recall']:.1f} %\n"
        f"planner time per decision p50 {s['planner_ms_p50'] or 0:.1f} ms, p95 {s['planner_ms_p95'] or 0:.1f} ms"
    )
    print(f"wrote {out}/: " + ", ".join(s["files"]))
    if "log" in s:
        print(f"flight log {s['log']['path']}: {sum(s['log']['messages'].values())} messages")
    return 130 if s["stopped"].startswith("interrupted") else 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``explore`` to the ``reflex`` command line."""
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
    ex.add_argument(
        "--seed", type=non_negative_int, default=0, help="seeds the scanner noise and the world"
    )
    ex.add_argument(
        "--fidelity",
        choices=FIDELITIES,
        default="full",
        help="full: every scan localized from the reflectors (default); fast: the exact pose, "
        "a scan per stretch driven; kinematic: as fast, the moves put in closed form without "
        "the physics (training)",
    )
    ex.add_argument(
        "--map-rule",
        choices=MAP_RULES,
        default="thesis",
        help="how scans go into the map: thesis (default: the thesis's rule, black cells "
        "never cleared; range noise grows the walls a cell into the room) or evidence (a "
        "cell is black while at least a third of the beams that reached it ended in it: "
        "walls keep their thickness and doors their width)",
    )
    ex.add_argument(
        "--out", type=output_dir, default="out/explore", help="output folder (default out/explore)"
    )
    ex.add_argument(
        "--max-steps",
        type=positive_int,
        default=None,
        help="step limit (default: the world's budget, 60 or one step per "
        f"{AREA_PER_STEP_M2:g} m^2 of reachable free area, whichever is more)",
    )
    ex.add_argument(
        "--until",
        choices=("closed", "explored"),
        default="closed",
        help="closed: stop when the thesis's occupied map check closes the map (or nothing "
        "reachable is left); explored: only when nothing reachable is left to search",
    )
    ex.add_argument(
        "--size",
        type=positive_int,
        default=None,
        help="map size in cells (square, centred on the first pose; default: 800, the "
        "thesis's 40 m at 5 cm, or larger when the world reaches farther from the start)",
    )
    ex.add_argument("--resolution", type=positive_float, default=0.05, help="cell size, m")
    ex.add_argument(
        "--log",
        type=output_file,
        default=None,
        help="write a flight log (MCAP: scans, localization, map updates, motor commands, "
        "steps) to this file; `reflex replay` reads it",
    )
    ex.set_defaults(func=_cmd_explore)
