"""Real floors: the reference and frontier agents on the generated buildings and the SLAM
maps (fast fidelity, until nothing reachable is left), and their decision times on a floor
of 40 m x 40 m.

Coverage part: ``reflex evaluate reference frontier --suite buildings --until explored``
and the same with ``--worlds bench/maps``: per agent, how many floors were searched to 95 %,
how many ended with "no reachable unsearched area left", collisions. Latency part: the maps
a frontier agent sees exploring a generated building of 40 m x 40 m (the first 40 steps),
every map decided on twice by each agent (and by the shipped learned policy, where torch is
installed). Full-fidelity part: the reference agent on a 30 m floor in full and in fast
fidelity, with the status of every localized scan and the largest localization error.
"""

from __future__ import annotations

import time

import numpy as np

from reflex_gym.agents import ColourSequenceAgent, ModelLoadError, NearestFrontierAgent, make_agent
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.train.envs import suite_worlds
from reflex_gym.train.evaluation import NOTHING_LEFT, evaluate, run_episode, worlds_from_paths
from reflex_gym.world.building import building_raster
from reflex_gym.world.rosmap import world_from_solid

from .common import MAPS_DIR, decision_times, known_window_m, maps_while_exploring


def _agents() -> dict:
    return {"reference": ColourSequenceAgent(), "frontier": NearestFrontierAgent()}


def coverage(quick: bool = False) -> list[dict]:
    """One row per agent and floor set."""
    sets = {
        "buildings": suite_worlds("buildings")[: 3 if quick else None],
        "SLAM maps": worlds_from_paths([MAPS_DIR]),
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
    """Decision times on the maps of a 40 m x 40 m building as it is explored."""
    b = building_raster(1, width_m=40.0, height_m=40.0)
    world = world_from_solid(b.cells != 0, b.frame, b.start, "building-40x40", b.description)
    env, maps = maps_while_exploring(world, 8 if quick else 40)
    out = {
        "map_cells": env.map_size_cells,
        "known_window_m": known_window_m(maps[-1], env.map_resolution_m),
        "maps": len(maps),
    }
    agents = _agents()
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


def run(quick: bool = False) -> dict:
    """All three parts."""
    return {
        "coverage": coverage(quick),
        "latency": latency(quick),
        "full_fidelity": full_fidelity(quick),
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
        f"known window {lat['known_window_m']:.0f} m, {lat['maps']} maps):",
        "",
        "| agent | p50 ms | p95 ms | decisions |",
        "|---|---:|---:|---:|",
    ]
    for name in ("reference", "frontier", "learned"):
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
    return "\n".join(lines)
