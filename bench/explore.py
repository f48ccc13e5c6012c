"""Exploration end to end: the thesis's experiments, generated worlds and ROS maps per agent.

Three parts:

* **thesis**: the reference agent on ``thesis-corridor``, ``thesis-room`` and
  ``thesis-obstacles`` in full fidelity (every scan localized), step by step beside the
  thesis's Tables 4.3-4.5;
* **suite**: every agent on generated worlds (fixed seeds, all three kinds) and on two
  user-style ROS map_server maps, in fast fidelity, with the env's default ending (the
  occupied map check or no reachable unsearched area), and the reference agent also with
  ``stop_on=("no_frontier", "stall")`` (explore on after the check closes);
* **latency**: the planners' decision time on the maps of a big hall, p50 and p95.

``python -m bench --only explore`` (about 10 minutes; ``--quick``: 2 worlds a kind).
Failures of the reference agent are drawn to ``out/bench/explore/``.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import cv2
import numpy as np

from reflex_gym.agents import ColourSequenceAgent, NearestFrontierAgent, RandomAgent
from reflex_gym.agents.colour_sequence import MIRRORED_SEQUENCES
from reflex_gym.envs.explore import STOP_CONDITIONS, ExploreEnv
from reflex_gym.train.evaluation import run_episode
from reflex_gym.world.generate import WORLD_KINDS, generate_world
from reflex_gym.world.load import load_world
from reflex_gym.world.rosmap import world_from_ros_map

from .common import decision_times, known_window_m, maps_while_exploring

OUT = Path("out/bench/explore")

#: Tables 4.3-4.5: target points (thesis frame: X right, Y forward, cm; heading deg cw)
#: and per-step times, s
THESIS = {
    "thesis-corridor": {
        "points": [(-452.4, 273.2, 41.5), (-431.8, 726.1, -3.2), (-231.2, 783.3, -58.6)],
        "step_s": [48.2, 25.8, 29.7],
        "total_s": 103.7,
    },
    "thesis-room": {
        "points": [(116.3, 341.4, -26.7), (-172.6, 374.8, 72.4), (-170.7, 705.2, -5.8)],
        "step_s": [],
        "total_s": 100.1,
    },
    "thesis-obstacles": {
        "points": [(-12.7, 358.4, 2.9), (87.2, 512.7, 15.9), (-304.7, 512.5, 88.4)],
        "step_s": [],
        "total_s": 105.9,
    },
}


def _agents(include_random: bool = True) -> dict:
    out = {
        "reference": lambda seed: ColourSequenceAgent(),
        "reference, mirrored sequences": lambda seed: ColourSequenceAgent(
            sequences=MIRRORED_SEQUENCES
        ),
        "frontier": lambda seed: NearestFrontierAgent(),
    }
    if include_random:
        out["random"] = lambda seed: RandomAgent(seed=seed)
    return out


def episode(env: ExploreEnv, agent, seed: int, max_steps: int = 60) -> dict:
    """One episode (:func:`reflex_gym.train.evaluation.run_episode`); "closed" means the occupied map
    check ended it."""
    r = run_episode(env, agent, seed, max_steps)
    return {
        "world": r["world"],
        "steps": r["steps"],
        "closed": r["end"].startswith("occupied map check"),
        "terminated": r["end"] != "step limit",
        "end": r["end"],
        "coverage": r["coverage"],
        "path_m": r["path_m"],
        "sim_s": r["sim_s"],
        "lookaround_s": float(r["curve"][0, 2]),
        "collisions": r["collisions"],
        "planner_s": [ms / 1e3 for ms in r["planner_ms"]],
        "infos": r["infos"],
        "render": r["render"],
    }


def _office_map(folder: Path, variant: int) -> Path:
    """A user-style ROS map: an office floor drawn like a SLAM map (thick walls, desks, a
    pillar, unknown outside), written as PGM + YAML."""
    res = 0.05
    w, h = (320, 220) if variant == 0 else (360, 260)
    img = np.full((h, w), 205, np.uint8)  # unknown
    m = 10
    cv2.rectangle(img, (m, m), (w - m, h - m), 254, -1)
    cv2.rectangle(img, (m, m), (w - m, h - m), 0, 3)  # outer walls, 15 cm
    # an inner wall with two doors, and a room wall with one
    x = w // 2 if variant == 0 else w // 3
    cv2.line(img, (x, m), (x, h - m), 0, 3)
    for y0 in (h // 4, 3 * h // 4):
        cv2.line(img, (x, y0 - 11), (x, y0 + 11), 254, 5)  # 1.1 m doors
    y = h // 2
    cv2.line(img, (x, y), (w - m, y), 0, 3)
    cv2.line(img, (x + 60, y), (x + 82, y), 254, 5)
    # desks and a pillar
    cv2.rectangle(img, (m + 30, m + 30), (m + 70, m + 50), 0, -1)
    cv2.rectangle(img, (m + 30, h - m - 60), (m + 60, h - m - 30), 0, -1)
    cv2.circle(img, (w - m - 50, h - m - 45), 8, 0, -1)
    if variant == 1:
        cv2.rectangle(img, (x + 40, m + 25), (x + 90, m + 45), 0, -1)
    pgm = folder / f"office-{variant}.pgm"
    cv2.imwrite(str(pgm), img)
    yaml_path = folder / f"office-{variant}.yaml"
    yaml_path.write_text(
        f"image: {pgm.name}\nresolution: {res}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
        "reflex:\n  start: {x_m: 1.2, y_m: 5.5, heading_deg: 0.0}\n",
        encoding="utf-8",
    )
    return yaml_path


def _suite_worlds(quick: bool) -> list:
    n = 2 if quick else 17  # 3 x 17 = 51 generated worlds
    worlds = [generate_world(k, 5000 + s, place=False) for k in WORLD_KINDS for s in range(n)]
    tmp = Path(tempfile.mkdtemp(prefix="reflex-bench-"))
    for v in (0, 1):
        # fast fidelity does not localize: no reflectors needed
        worlds.append(world_from_ros_map(_office_map(tmp, v), place_reflectors=False))
    return worlds


def suite(quick: bool = False) -> dict:
    """Every agent on every suite world (fast fidelity)."""
    worlds = _suite_worlds(quick)
    configs = [(name, make, STOP_CONDITIONS) for name, make in _agents().items()]
    configs.append(
        ("reference, explore on", lambda seed: ColourSequenceAgent(), ("no_frontier", "stall"))
    )
    rows: dict[str, list[dict]] = {}
    OUT.mkdir(parents=True, exist_ok=True)
    for name, make, stop_on in configs:
        rows[name] = []
        for i, world in enumerate(worlds):
            env = ExploreEnv(world, fidelity="fast", render_mode="rgb_array", stop_on=stop_on)
            r = episode(env, make(i), seed=i)
            r.pop("infos")
            img = r.pop("render")
            rows[name].append(r)
            if name == "reference" and (r["coverage"] < 0.98 or not r["terminated"]):
                cv2.imwrite(str(OUT / f"reference-{world.name}.png"), img[..., ::-1])
    return {"worlds": [w.name for w in worlds], "rows": rows}


def thesis() -> list[dict]:
    """The reference agent on the three thesis experiments, full fidelity."""
    out = []
    for name, ref in THESIS.items():
        env = ExploreEnv(load_world(name), fidelity="full", render_mode="rgb_array")
        r = episode(env, ColourSequenceAgent(), seed=0, max_steps=20)
        pts = []
        for info in r["infos"]:
            tx, ty = info["target_m"]
            pts.append((-100.0 * ty, 100.0 * tx))
        out.append(
            {
                "world": name,
                "steps": r["steps"] + 1,  # the thesis counts the start as step 1
                "thesis_steps": len(ref["points"]) + 1,
                "points_cm": pts,
                "thesis_points_cm": [p[:2] for p in ref["points"]],
                "step_s": [i["step_time_s"] for i in r["infos"]],
                "lookaround_s": r["lookaround_s"],
                "total_s": r["sim_s"],
                "move_s": r["sim_s"] - r["lookaround_s"],
                "thesis_total_s": ref["total_s"],
                "thesis_step_s": ref["step_s"],
                "coverage": r["coverage"],
                "end": r["end"],
                "collisions": r["collisions"],
                "planner_ms": [1e3 * p for p in r["planner_s"]],
            }
        )
        cv2.imwrite(str(OUT / f"thesis-{name}.png"), r["render"][..., ::-1])
    return out


def latency(quick: bool = False) -> dict:
    """Decision time on the maps of the largest generated hall (90 obstacles, about 24 x 19 m;
    the map holds it: 1056 x 1056 cells) as the frontier agent explores it, the maps decided
    on in order 3 times (:func:`~bench.common.decision_times`)."""
    world = generate_world("obstacles", 7, num_obstacles=90, place=False)
    _env, maps = maps_while_exploring(world, 6 if quick else 30)
    out = {}
    for name, agent in (
        ("reference", ColourSequenceAgent()),
        ("frontier", NearestFrontierAgent()),
        ("random", RandomAgent(seed=0)),
    ):
        out[name] = {
            **decision_times(agent, maps, 3),
            "map_cells": int(maps[-1]["map"].shape[-1]),
            "known_window_m": known_window_m(maps[-1], 0.05),
        }
    return out


def run(quick: bool = False) -> dict:
    """All three parts."""
    OUT.mkdir(parents=True, exist_ok=True)
    return {"thesis": thesis(), "suite": suite(quick), "latency": latency(quick)}


def _fmt_pts(pts) -> str:
    return " -> ".join(f"({x:.0f}, {y:.0f})" for x, y in pts)


def format_table(result: dict) -> str:
    """Markdown tables of :func:`run`'s result."""
    lines = [
        "Thesis experiments (reference agent, full fidelity; positions in the thesis frame, cm):",
        "",
        "| world | steps (thesis) | observation points | thesis's points | look-around s | step times s | total s (thesis) | searched | collisions |",
        "|---|---:|---|---|---:|---|---:|---:|---:|",
    ]
    for r in result["thesis"]:
        lines.append(
            f"| {r['world']} | {r['steps']} ({r['thesis_steps']}) | {_fmt_pts(r['points_cm'])} | "
            f"{_fmt_pts(r['thesis_points_cm'])} | {r['lookaround_s']:.1f} | "
            f"{' + '.join(f'{s:.1f}' for s in r['step_s'])} | {r['total_s']:.1f} ({r['thesis_total_s']}) | "
            f"{100 * r['coverage']:.1f} % | {r['collisions']} |"
        )
    s = result["suite"]
    n = len(s["worlds"])
    lines += [
        "",
        f"Suite: {n} worlds ({n - 2} generated, all three kinds, seeds 5000+; 2 ROS map_server office maps), fast fidelity, 60 steps at most:",
        "",
        "| agent | map check closed | ended (closed or nothing left) | searched >= 98 % | ended with >= 98 % and no collision | searched, median (min) | steps, median | path m, median | collisions | planner ms p50 / p95 |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, rows in s["rows"].items():
        cov = np.array([r["coverage"] for r in rows])
        plan = np.concatenate([r["planner_s"] for r in rows]) * 1e3
        good = sum(r["terminated"] and r["coverage"] >= 0.98 and r["collisions"] == 0 for r in rows)
        lines.append(
            f"| {name} | {sum(r['closed'] for r in rows)}/{n} | {sum(r['terminated'] for r in rows)}/{n} | "
            f"{int((cov >= 0.98).sum())}/{n} | {good}/{n} ({100 * good / n:.0f} %) | "
            f"{100 * np.median(cov):.1f} % ({100 * cov.min():.1f} %) | "
            f"{np.median([r['steps'] for r in rows]):.0f} | {np.median([r['path_m'] for r in rows]):.1f} | "
            f"{sum(r['collisions'] for r in rows)} | {np.percentile(plan, 50):.1f} / {np.percentile(plan, 95):.1f} |"
        )
    lat = result["latency"]
    lines += [
        "",
        f"Decision latency on {lat['reference']['map_cells']} x {lat['reference']['map_cells']} "
        "maps (a 90-obstacle hall as it is explored, known window up to "
        f"{lat['reference']['known_window_m']:.1f} m):",
        "",
        "| agent | decisions | p50 ms | p95 ms |",
        "|---|---:|---:|---:|",
    ]
    for name, v in lat.items():
        lines.append(f"| {name} | {v['decisions']} | {v['p50_ms']:.2f} | {v['p95_ms']:.2f} |")
    if math.isfinite(lat["reference"]["p95_ms"]):
        lines.append("")
    return "\n".join(lines)
