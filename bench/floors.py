"""Real floors: the reference and frontier agents on the generated buildings and the SLAM
maps (fast fidelity, until nothing reachable is left), and their decision times on a floor
of 40 m x 40 m.

Coverage part: ``reflex evaluate reference frontier --suite buildings --until explored``,
the same with ``--worlds bench/maps``, and on those two SLAM maps turned by 17, 30 and 45
degrees (:func:`~bench.common.turned_slam_maps`: walls at an angle to the map's cells, as on
a map made by a robot that started askew): per agent, how many floors were searched to 95 %,
how many ended with "no reachable unsearched area left", collisions. Latency part: the maps
a frontier agent sees exploring a generated building of 40 m x 40 m (the first 40 steps),
decided on in order, as one episode, twice by each agent (and by the shipped learned
policy, where torch is installed). Full-fidelity part: the reference agent on a 30 m floor in full and in fast
fidelity, with the status of every localized scan and the largest localization error.
"""

from __future__ import annotations

import math
import time

import numpy as np

from reflex_gym.agents import (
    ColourSequenceAgent,
    ModelLoadError,
    NearestFrontierAgent,
    RandomAgent,
    make_agent,
)
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.mapping.occupancy import MAP_RULES
from reflex_gym.robot import RobotParameters, SpaceNeeds
from reflex_gym.train.envs import HELD_OUT_SEED0, suite_worlds
from reflex_gym.train.evaluation import NOTHING_LEFT, evaluate, run_episode, worlds_from_paths
from reflex_gym.world.building import building_raster, generate_building
from reflex_gym.world.doorways import doorway_reports
from reflex_gym.world.rosmap import world_from_solid

from .common import (
    MAPS_DIR,
    decision_times,
    known_window_m,
    maps_while_exploring,
    turned_slam_maps,
)


def _agents() -> dict:
    return {"reference": ColourSequenceAgent(), "frontier": NearestFrontierAgent()}


def coverage(quick: bool = False) -> list[dict]:
    """One row per agent and floor set."""
    sets = {
        "buildings": suite_worlds("buildings")[: 3 if quick else None],
        "SLAM maps": worlds_from_paths([MAPS_DIR]),
        # the same floors on a map whose frame is not square to their walls
        "SLAM maps turned": turned_slam_maps()[: 2 if quick else None],
    }
    rows = []
    for set_name, worlds in sets.items():
        result = evaluate(_agents(), set_name, None, worlds=worlds, until="explored")
        for agent, eps in result["episodes"].items():
            cov = [e["coverage"] for e in eps]
            rows.append(
                {
                    "floors": set_name,
                    "agent": agent,
                    "n": len(eps),
                    "searched_95": sum(c >= 0.95 for c in cov),
                    "nothing_left": sum(e["end"] == NOTHING_LEFT for e in eps),
                    "step_limit": sum(e["end"] in ("step limit", "truncated") for e in eps),
                    "median_searched": float(np.median(cov)),
                    "min_searched": float(np.min(cov)),
                    "collisions": sum(e["collisions"] for e in eps),
                    "median_path_m": float(np.median([e["path_m"] for e in eps])),
                    "worst": sorted((round(100 * e["coverage"], 1), e["world"]) for e in eps)[:3],
                }
            )
    return rows


def latency(quick: bool = False) -> dict:
    """Decision times on the maps of a 40 m x 40 m building as it is explored, in order
    (:func:`~bench.common.decision_times`)."""
    b = building_raster(1, width_m=40.0, height_m=40.0)
    world = world_from_solid(b.cells != 0, b.frame, b.start, "building-40x40", b.description)
    env, maps = maps_while_exploring(world, 8 if quick else 40)
    out = {
        "map_cells": env.map_size_cells,
        "known_window_m": known_window_m(maps[-1], env.map_resolution_m),
        "maps": len(maps),
    }
    # the random agent's work (one reachability of the map) does not follow the map: the
    # host's yardstick, the shared machine's speed changing from one run to the next
    agents = {**_agents(), "random": RandomAgent(seed=0)}
    try:  # the shipped learned policy, where the train extra (torch) is installed
        agents["learned"] = make_agent("learned")
    except ModelLoadError as exc:  # no torch or SB3 here
        out["learned_missing"] = f"{type(exc).__name__}: {exc}"
    for name, agent in agents.items():
        agent.predict(maps[0], None, np.array([True]), True)  # compiled code loaded
        out[name] = decision_times(agent, maps, 2)
    return out


def full_fidelity(quick: bool = False) -> dict:
    """The reference agent on a 30 m x 24 m building (``gen-building-900000``, reflectors
    placed automatically) in full fidelity (every scan localized) and in fast fidelity, until
    nothing reachable is left: coverage, and the localization of every scan."""
    world = suite_worlds("buildings", reflectors=True)[0]
    out: dict = {"world": world.name}
    for fidelity in ("full", "fast"):
        env = ExploreEnv(world, fidelity=fidelity, stop_on=("no_frontier", "stall"))
        t = time.perf_counter()
        ep = run_episode(env, ColourSequenceAgent(), 0, 6 if quick else None)
        sensing = env.system.sensing
        out[fidelity] = {
            "coverage": ep["coverage"],
            "steps": ep["steps"],
            "end": ep["end"],
            "path_m": ep["path_m"],
            "collisions": ep["collisions"],
            "wall_s": time.perf_counter() - t,
            "scans_localized": dict(sensing.localization_counts),
            "max_localization_error_m": sensing.max_localization_error_m,
        }
    return out


def doorways(quick: bool = False) -> dict:
    """The doors of the first 10 generated buildings (2 quick) on the map the frontier agent
    made of each (fast fidelity, until nothing reachable is left): how many it saw and drove
    through, how much narrower the map shows them than they are, how many it shows closed to
    a straight drive (a free run under ``2 drive_m``, 0.50 m), the wrong occupied marks in
    the openings, and the occupied precision round the doors (openings and jambs); with
    each map update rule (``map_rule``, the thesis's and the evidence rule), one after the
    other on the same buildings."""
    n = 2 if quick else 10
    out = {"buildings": n}
    seeds = range(HELD_OUT_SEED0, HELD_OUT_SEED0 + n)
    floors = [(building_raster(seed), generate_building(seed)) for seed in seeds]
    for rule in MAP_RULES:
        reports = []
        for b, world in floors:
            env = ExploreEnv(
                world,
                fidelity="fast",
                stop_on=("no_frontier", "stall"),
                map_rule=rule,
            )
            run_episode(env, NearestFrontierAgent(), 0)
            reports += doorway_reports(
                env.system.grid, env.system.map_in_world, b, env.system.trajectory
            )
        out[rule] = _doorway_summary(reports)
    return out


def _doorway_summary(reports: list) -> dict:
    """:func:`doorways`' numbers of one rule's door reports."""
    needs = SpaceNeeds.of(RobotParameters())
    seen = [r for r in reports if r.seen]
    passed = [r for r in seen if r.driven_through]

    def summary(rs: list) -> dict:
        near = sum(r.occupied_near for r in rs)
        return {
            "doors": len(rs),
            "median_true_width_m": float(np.median([r.true_width_m for r in rs]))
            if rs
            else math.nan,
            "median_narrowed_m": float(np.median([r.narrowed_m for r in rs])) if rs else math.nan,
            "max_narrowed_m": max((r.narrowed_m for r in rs), default=math.nan),
            "narrowed_over_a_cell": sum(r.narrowed_m > 0.051 for r in rs),
            "closed_to_a_drive": sum(r.free_width_m < 2 * needs.drive_m for r in rs),
            "wrong_marks_in_openings": sum(r.occupied_in_opening for r in rs),
            "occupied_precision": sum(r.occupied_near_true for r in rs) / near
            if near
            else math.nan,
        }

    return {"all": len(reports), "seen": summary(seen), "driven_through": summary(passed)}


def run(quick: bool = False) -> dict:
    """All four parts."""
    return {
        "coverage": coverage(quick),
        "latency": latency(quick),
        "full_fidelity": full_fidelity(quick),
        "doorways": doorways(quick),
    }


def format_table(result: dict) -> str:
    """Markdown tables of :func:`run`'s result."""
    lines = [
        "| floors | agent | >= 95 % searched | ended: nothing left / step limit | searched, median (min) | collisions | path m, median | lowest three |",
        "|---|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in result["coverage"]:
        worst = ", ".join(f"{w} {c:.1f} %" for c, w in r["worst"])
        lines.append(
            f"| {r['floors']} | {r['agent']} | {r['searched_95']}/{r['n']} | "
            f"{r['nothing_left']}/{r['n']} / {r['step_limit']}/{r['n']} | "
            f"{100 * r['median_searched']:.1f} % ({100 * r['min_searched']:.1f} %) | "
            f"{r['collisions']} | {r['median_path_m']:.0f} | {worst} |"
        )
    lat = result["latency"]
    lines += [
        "",
        f"Decision time on a 40 m x 40 m building ({lat['map_cells']} x {lat['map_cells']} map, "
        f"known window {lat['known_window_m']:.0f} m, {lat['maps']} maps decided on in order; "
        "random: the host's yardstick):",
        "",
        "| agent | p50 ms | p95 ms | decisions |",
        "|---|---:|---:|---:|",
    ]
    for name in ("reference", "frontier", "learned", "random"):
        if name in lat:
            r = lat[name]
            lines.append(f"| {name} | {r['p50_ms']:.1f} | {r['p95_ms']:.1f} | {r['decisions']} |")
    if "learned_missing" in lat:
        lines.append(f"\n(learned: not timed, {lat['learned_missing']})")
    ff = result.get("full_fidelity")
    if ff:
        lines += [
            "",
            f"Full against fast fidelity, reference agent on {ff['world']}:",
            "",
            "| fidelity | searched | steps | ended | path m | collisions | scans localized (status: count) | largest localization error m | wall s |",
            "|---|---:|---:|---|---:|---:|---|---:|---:|",
        ]
        for fid in ("full", "fast"):
            r = ff[fid]
            counts = ", ".join(f"{k}: {v}" for k, v in sorted(r["scans_localized"].items()))
            lines.append(
                f"| {fid} | {100 * r['coverage']:.1f} % | {r['steps']} | {r['end']} | "
                f"{r['path_m']:.0f} | {r['collisions']} | {counts or '-'} | "
                f"{r['max_localization_error_m']:.3f} | {r['wall_s']:.0f} |"
            )
    dw = result.get("doorways")
    if dw:
        lines += [
            "",
            f"Doors of {dw['buildings']} generated buildings ({dw['thesis']['all']} doors) on the "
            "frontier agent's final maps, with each map rule (narrowed: the free run along the "
            "door's middle line against the floor's; closed: a run under 0.50 m, which no "
            "straight drive passes):",
            "",
            "| map rule | doors | count | true width, median m | narrowed, median / max m | narrowed > 1 cell | closed to a drive | wrong marks in openings | occupied precision at doors |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for rule, name in (
            (rule, name) for rule in MAP_RULES for name in ("seen", "driven_through")
        ):
            r = dw[rule][name]
            lines.append(
                f"| {rule} | {name.replace('_', ' ')} | {r['doors']} | {r['median_true_width_m']:.2f} | "
                f"{r['median_narrowed_m']:.2f} / {r['max_narrowed_m']:.2f} | "
                f"{r['narrowed_over_a_cell']} | {r['closed_to_a_drive']} | "
                f"{r['wrong_marks_in_openings']} | {100 * r['occupied_precision']:.1f} % |"
            )
    return "\n".join(lines)
