"""Scoring agents on a world suite (``reflex evaluate``).

Every agent runs one episode on every world of a named suite (:data:`reflex_gym.train.envs.SUITES`),
with fixed seeds, in the env an explorer meets at deployment: :class:`ExploreEnv` with the
default ending (the thesis's occupied map check or no reachable unsearched area; ``until=
"explored"``: only the latter) and a step limit. Measured per episode, from the ground truth:

* coverage (share of the reachable free area searched) after each step, so coverage after
  k steps and after d metres;
* T_90 / T_99: steps, metres and simulated seconds until 90 % / 99 % coverage (``inf`` when
  never reached), and the same for 95 % (the shipped policy's target measure);
* final coverage, success of the occupied map check, path length, collisions, planner time
  per decision (wall clock).

An agent may be trained with several seeds (``NAME=MODEL1,MODEL2,MODEL3``): each runs the
suite, and its statistics are over runs x worlds. Beside the medians and quartiles, the
interquartile mean of final coverage and T95 with 95 % bootstrap intervals over worlds (and
runs), and each agent's median T95 over a baseline's with a paired interval
(:mod:`reflex_gym.train.statistics`).

Writes ``evaluation.md`` and ``evaluation.csv`` (a row per agent, medians over the worlds,
with quartiles; intervals as value, low, high), ``episodes.csv`` (a row per agent, run and
world), ``coverage_vs_path.png``
(median coverage against metres driven per agent, with the interquartile band) and
``trajectories.png`` (one world's paths, one panel per agent).
"""

from __future__ import annotations

import csv
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from reflex_gym.envs.explore import STOP_CONDITIONS, ExploreEnv
from reflex_gym.train.envs import suite_worlds
from reflex_gym.train.statistics import bootstrap_interval, paired_ratio_interval
from reflex_gym.world.load import load_world
from reflex_gym.world.model import World

__all__ = ["COVERAGE_LEVELS", "aggregate_table", "evaluate", "run_episode", "worlds_from_paths"]

#: the env's termination reason when nothing reachable is left to search
NOTHING_LEFT = "no reachable unsearched area left"

COVERAGE_LEVELS = (0.90, 0.95, 0.99)


def run_episode(
    env: ExploreEnv, agent: Any, seed: int, max_steps: int | None = None
) -> dict[str, Any]:
    """One episode; the per-step curve (steps, metres, simulated s, coverage), the totals,
    every step's ``info`` and, with ``render_mode="rgb_array"``, the trajectory picture.
    ``max_steps=None``: the world's budget (:meth:`ExploreEnv.step_budget`)."""
    obs, info = env.reset(seed=seed)
    if max_steps is None:
        max_steps = env.step_budget()
    curve = [(0, info["total_path_m"], info["sim_time_s"], info["coverage"])]
    planner = []
    infos = []
    collisions = int(info["collisions"])
    end = "step limit"
    closed = False
    for k in range(max_steps):
        t = time.perf_counter()
        action, _ = agent.predict(obs, None, np.array([k == 0]), True)
        planner.append(time.perf_counter() - t)
        obs, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        collisions += int(info["collisions"])
        closed = closed or info["occupied_check"].startswith("closed")
        curve.append((k + 1, info["total_path_m"], info["sim_time_s"], info["coverage"]))
        if terminated or truncated:
            end = info["termination"] or "truncated"
            break
    arr = np.array(curve, dtype=float)
    out: dict[str, Any] = {
        "world": env.world.name,
        "steps": int(arr[-1, 0]),
        "max_steps": int(max_steps),
        "path_m": float(arr[-1, 1]),
        "sim_s": float(arr[-1, 2]),
        "coverage": float(arr[-1, 3]),
        "map_closed": closed,
        "end": end,
        "collisions": collisions,
        "planner_ms_p50": 1e3 * float(np.median(planner)) if planner else math.nan,
        "planner_ms": [1e3 * p for p in planner],
        "infos": infos,
        "curve": arr,
        "trajectory": list(env.trajectory),
        "render": _thumbnail(env.render_trajectory()) if env.render_mode == "rgb_array" else None,
    }
    for level in COVERAGE_LEVELS:
        hit = np.flatnonzero(arr[:, 3] >= level)
        tag = f"T{int(round(100 * level))}"
        if len(hit):
            i = hit[0]
            out[f"{tag}_steps"], out[f"{tag}_m"], out[f"{tag}_s"] = (
                int(arr[i, 0]),
                float(arr[i, 1]),
                float(arr[i, 2]),
            )
        else:
            out[f"{tag}_steps"] = out[f"{tag}_m"] = out[f"{tag}_s"] = math.inf
    return out


def _thumbnail(image: np.ndarray, side_px: int = 320) -> np.ndarray:
    """``image`` shrunk to at most ``side_px`` on its long side (every episode keeps one)."""
    h, w = image.shape[:2]
    f = side_px / max(h, w)
    if f >= 1.0:
        return image
    return cv2.resize(
        image, (max(1, round(w * f)), max(1, round(h * f))), interpolation=cv2.INTER_AREA
    )


def _coverage_at(curve: np.ndarray, column: int, x: float) -> float:
    """Coverage once ``column`` (0 steps, 1 metres) reached ``x`` (the last value before)."""
    ok = np.flatnonzero(curve[:, column] <= x + 1e-9)
    return float(curve[ok[-1], 3]) if len(ok) else 0.0


def _quartiles(values: list[float]) -> tuple[float, float, float]:
    """25th, 50th, 75th percentiles; with ``inf`` (never reached) among the values, taken
    from the data without interpolating (so a median may be ``inf``, never NaN)."""
    a = np.asarray(values, dtype=float)
    method = "linear" if np.isfinite(a).all() else "inverted_cdf"
    return tuple(float(np.percentile(a, q, method=method)) for q in (25, 50, 75))  # type: ignore[return-value]


def worlds_from_paths(paths: list[str | Path], fidelity: str = "fast") -> list[World]:
    """The worlds in ``paths``: world files and ROS map ``.yaml`` files; a folder stands for
    every ``.yaml`` under it, subfolders included (sorted by path; ``.yaml`` files that are
    neither are refused with their path). Reflectors are placed only for ``fidelity="full"``."""
    files: list[Path] = []
    for p in paths:
        path = Path(p)
        if path.is_dir():
            found = sorted(path.rglob("*.yaml"))
            if not found:
                raise FileNotFoundError(f"{path}: no .yaml world or map in this folder")
            files += found
        elif path.exists():
            files.append(path)
        else:
            raise FileNotFoundError(f"{path}: no such world file, map or folder")
    return [load_world(f, place_reflectors=fidelity == "full") for f in files]


def evaluate(
    agents: dict[str, Any],
    suite: str | None,
    out_dir: str | Path | None,
    *,
    worlds: list[World] | None = None,
    fidelity: str = "fast",
    until: str = "closed",
    max_steps: int | None = None,
    seed: int = 0,
    k_steps: tuple[int, ...] = (1, 3, 5, 10),
    d_metres: tuple[float, ...] = (10.0, 25.0, 50.0),
    progress: Callable[[int, int, str, dict[str, Any]], None] | None = None,
    baseline: str | None = None,
    map_rule: str = "thesis",
) -> dict[str, Any]:
    """Run every agent on ``suite`` (a name in :data:`~reflex_gym.train.envs.SUITES`), or on
    ``worlds`` (then ``suite`` only labels them); write the tables and plots to ``out_dir``
    (if given). An agent may be a list: the same agent trained with several seeds, one run
    of the suite each (its statistics are over runs x worlds). ``max_steps=None`` gives
    each world its budget (:meth:`ExploreEnv.step_budget`). ``progress(done, total, agent,
    episode)`` is called after every episode. ``baseline``: the agent the others' T95 is
    compared with (default ``frontier`` when evaluated, else the first). ``map_rule``: the
    maps' update rule (:class:`~reflex_gym.envs.explore.ExploreEnv`)."""
    if worlds is None:
        if suite is None:
            raise ValueError("give a suite name or worlds")
        worlds = suite_worlds(suite, reflectors=fidelity == "full")
    if not worlds:
        raise ValueError("no worlds to evaluate on")
    stop_on = ("no_frontier", "stall") if until == "explored" else STOP_CONDITIONS
    if baseline is not None and baseline not in agents:
        raise ValueError(f"baseline {baseline!r} is not among the agents {sorted(agents)}")
    if baseline is None:
        baseline = "frontier" if "frontier" in agents else next(iter(agents))
    runs = {name: list(a) if isinstance(a, (list, tuple)) else [a] for name, a in agents.items()}
    if any(not r for r in runs.values()):
        raise ValueError("an agent given as a list needs at least one run")
    episodes: dict[str, list[dict[str, Any]]] = {}
    total, done = sum(len(r) for r in runs.values()) * len(worlds), 0
    for name, agent_runs in runs.items():
        episodes[name] = []
        for run, agent in enumerate(agent_runs):
            for i, world in enumerate(worlds):
                env = ExploreEnv(
                    world,
                    fidelity=fidelity,
                    render_mode="rgb_array",
                    stop_on=stop_on,
                    map_rule=map_rule,
                )
                episodes[name].append(run_episode(env, agent, seed + i, max_steps) | {"run": run})
                done += 1
                if progress is not None:
                    progress(done, total, name, episodes[name][-1])

    def scores(name: str, key: str) -> np.ndarray:
        """(runs, worlds) of one episode value."""
        eps = episodes[name]
        return np.array([[e[key] for e in eps if e["run"] == r] for r in range(len(runs[name]))])

    summary = {}
    for name, eps in episodes.items():
        row: dict[str, Any] = {"agent": name, "worlds": len(worlds), "runs": len(runs[name])}
        for k in k_steps:
            row[f"coverage@{k} steps"] = _quartiles([_coverage_at(e["curve"], 0, k) for e in eps])
        for d in d_metres:
            row[f"coverage@{d:g} m"] = _quartiles([_coverage_at(e["curve"], 1, d) for e in eps])
        for level in COVERAGE_LEVELS:
            tag = f"T{int(round(100 * level))}"
            for unit in ("steps", "m", "s"):
                row[f"{tag}_{unit}"] = _quartiles([e[f"{tag}_{unit}"] for e in eps])
            row[f"{tag}_reached"] = sum(math.isfinite(e[f"{tag}_m"]) for e in eps)
        row["final coverage"] = _quartiles([e["coverage"] for e in eps])
        row["map closed"] = sum(e["map_closed"] for e in eps)
        row["path_m"] = _quartiles([e["path_m"] for e in eps])
        row["collisions"] = sum(e["collisions"] for e in eps)
        row["searched_95"] = sum(e["coverage"] >= 0.95 for e in eps)
        row["ended_nothing_left"] = sum(e["end"] == NOTHING_LEFT for e in eps)
        row["ended_step_limit"] = sum(e["end"] in ("step limit", "truncated") for e in eps)
        planner = np.concatenate([e["planner_ms"] for e in eps]) if eps else np.zeros(1)
        row["planner ms p50"] = float(np.percentile(planner, 50))
        row["planner ms p95"] = float(np.percentile(planner, 95))
        # interquartile means with 95 % bootstrap intervals over worlds (and runs)
        row["IQM coverage"] = list(bootstrap_interval(scores(name, "coverage")))
        row["IQM T95_m"] = list(bootstrap_interval(scores(name, "T95_m")))
        row["IQM T95_s"] = list(bootstrap_interval(scores(name, "T95_s")))
        for unit in ("m", "s"):
            row[f"T95_{unit} ratio"] = list(
                paired_ratio_interval(scores(name, f"T95_{unit}"), scores(baseline, f"T95_{unit}"))
            )
        summary[name] = row
    result = {
        "suite": suite or "worlds",
        "baseline": baseline,
        "worlds": [w.name for w in worlds],
        "summary": summary,
        "episodes": episodes,
    }
    if out_dir is not None:
        _write(result, Path(out_dir), fidelity, until, max_steps)
    return result


#: how to read evaluation.md's tables (written into the file itself)
READING_THE_TABLES = """How to read these tables:

- Each cell is the median over the worlds, with the 25th and 75th percentiles in brackets.
- T90, T95 and T99 are the metres driven (or steps, or simulated seconds) until 90 %, 95 %
  and 99 % of the reachable free area was searched. An episode that never got there counts
  as infinitely long: it stays in the statistics instead of being dropped, which would flatter
  an agent that fails often.
- With such episodes among the worlds the percentiles are taken from the values themselves,
  without interpolating between them (numpy's `inverted_cdf`): a bracket ending in `inf`
  means more than a quarter of the worlds never reached the level, and `never` in place of
  the median means more than half did not. "reached 95 %" counts the worlds that did.
- "ended: nothing left / step limit" counts episodes that ended because no reachable
  unsearched area was left, and those stopped by the step limit instead.
- Coverage at k steps or d metres is the share searched once the agent had taken k steps or
  driven d metres (its final value for an episode that ended sooner).
- The interquartile mean (IQM) is the mean of the middle half of the episodes' values (a
  quarter cut at each end; `inf` once more than a quarter never reached the level). Its
  interval is a 95 % bootstrap interval: worlds drawn again with replacement (and, for an
  agent trained with several seeds, runs within each world), 2000 times. "T95 m / baseline"
  is the agent's median T95 over the baseline's on the same worlds, with a paired interval
  (both agents on the same drawn worlds): below 1 means the agent gets to 95 % sooner. With
  few worlds the intervals are wide; they say how far the numbers can be trusted.
"""


def _fmt(q: tuple[float, float, float], scale: float = 1.0, digits: int = 1) -> str:
    lo, med, hi = (v * scale for v in q)
    if not math.isfinite(med):
        return "never"
    hi_s = f"{hi:.{digits}f}" if math.isfinite(hi) else "inf"
    return f"{med:.{digits}f} ({lo:.{digits}f}-{hi_s})"


def markdown_table(result: dict[str, Any]) -> str:
    """The summary as Markdown: medians with the interquartile range in brackets."""
    rows = list(result["summary"].values())
    n = len(result["worlds"])
    lines = [
        f"Suite `{result['suite']}`: {n} worlds; medians over the worlds (x runs, for an agent "
        "trained with several seeds; 25th-75th percentile); counts out of the episodes.",
        "",
        "| agent | final coverage % | T90 m | T95 m | T99 m | T95 steps | T95 sim s | reached 95 % | ended: nothing left / step limit | map closed | path m | collisions | planner ms p50 / p95 |",
        "|---|---|---|---|---|---|---|---:|---:|---:|---|---:|---:|",
    ]
    for r in rows:
        n = r["worlds"] * r["runs"]  # episodes: worlds x training seeds
        lines.append(
            f"| {r['agent']} | {_fmt(r['final coverage'], 100)} | {_fmt(r['T90_m'])} | {_fmt(r['T95_m'])} | "
            f"{_fmt(r['T99_m'])} | {_fmt(r['T95_steps'], digits=0)} | {_fmt(r['T95_s'], digits=0)} | "
            f"{r['T95_reached']}/{n} | {r['ended_nothing_left']}/{n} / {r['ended_step_limit']}/{n} | "
            f"{r['map closed']}/{n} | {_fmt(r['path_m'])} | {r['collisions']} | "
            f"{r['planner ms p50']:.1f} / {r['planner ms p95']:.1f} |"
        )
    lines += ["", aggregate_table(result)]
    keys = [k for k in rows[0] if k.startswith("coverage@")] if rows else []
    lines += ["", "| agent | " + " | ".join(keys) + " |", "|---|" + "---|" * len(keys)]
    for r in rows:
        lines.append(f"| {r['agent']} | " + " | ".join(_fmt(r[k], 100) for k in keys) + " |")
    return "\n".join(lines)


def _interval(v: list[float], scale: float = 1.0, digits: int = 1) -> str:
    point, lo, hi = (x * scale for x in v)

    def f(x: float) -> str:
        return "inf" if x == math.inf else ("n/a" if math.isnan(x) else f"{x:.{digits}f}")

    return f"{f(point)} [{f(lo)}, {f(hi)}]"


def aggregate_table(result: dict[str, Any]) -> str:
    """The second table: interquartile means over worlds (and runs) with 95 % bootstrap
    intervals, and each agent's median T95 over the baseline's with a paired interval
    (:mod:`reflex_gym.train.statistics`)."""
    base = result["baseline"]
    lines = [
        f"Interquartile mean over worlds x runs [95 % bootstrap interval]; median T95 over "
        f"`{base}`'s on the same worlds [paired 95 % bootstrap interval].",
        "",
        f"| agent | runs | IQM final coverage % | IQM T95 m | IQM T95 sim s | T95 m / {base} | T95 sim s / {base} |",
        "|---|---:|---|---|---|---|---|",
    ]  # fmt: skip
    for r in result["summary"].values():
        lines.append(
            f"| {r['agent']} | {r['runs']} | {_interval(r['IQM coverage'], 100)} | "
            f"{_interval(r['IQM T95_m'])} | {_interval(r['IQM T95_s'], digits=0)} | "
            f"{_interval(r['T95_m ratio'], digits=2)} | {_interval(r['T95_s ratio'], digits=2)} |"
        )
    return "\n".join(lines)


def _write(
    result: dict[str, Any], out: Path, fidelity: str, until: str, max_steps: int | None
) -> None:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown_table(result)
    limit = f"at most {max_steps} steps" if max_steps is not None else "each world's step budget"
    head = f"Fidelity `{fidelity}`, until `{until}`, {limit}.\n\n"
    (out / "evaluation.md").write_text(head + md + "\n\n" + READING_THE_TABLES, encoding="utf-8")
    rows = list(result["summary"].values())
    with open(out / "evaluation.csv", "w", newline="", encoding="utf-8") as f:
        fields = ["agent", "worlds"] + [k for k in rows[0] if k not in ("agent", "worlds")]
        # quartile tuples give their median; [value, low, high] intervals three columns
        header = []
        for k in fields:
            header += [k, f"{k} low", f"{k} high"] if isinstance(rows[0][k], list) else [k]
        w = csv.writer(f)
        w.writerow(header)
        for r in rows:
            cells: list[Any] = []
            for k in fields:
                v = r[k]
                cells += v if isinstance(v, list) else [v[1] if isinstance(v, tuple) else v]
            w.writerow(cells)
    with open(out / "episodes.csv", "w", newline="", encoding="utf-8") as f:
        cols = ["agent", "run", "world", "steps", "max_steps", "path_m", "sim_s", "coverage", "map_closed", "end", "collisions",
                "planner_ms_p50", "T90_steps", "T90_m", "T90_s", "T95_steps", "T95_m", "T95_s",
                "T99_steps", "T99_m", "T99_s"]  # fmt: skip
        w = csv.writer(f)
        w.writerow(cols)
        for name, eps in result["episodes"].items():
            for e in eps:
                w.writerow([name] + [e[c] for c in cols[1:]])
    _plots(result, out)


def _plots(result: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    # the x range: up to 1.5 x the largest 75th percentile of the agents' path lengths, so a
    # few very long random walks do not squash the curves that matter
    top = 1.5 * max(
        float(np.percentile([e["curve"][-1, 1] for e in eps], 75))
        for eps in result["episodes"].values()
    )
    grid = np.linspace(0, max(top, 1.0), 200)
    for name, eps in result["episodes"].items():
        cov = np.array([[_coverage_at(e["curve"], 1, d) for d in grid] for e in eps])
        med = np.median(cov, axis=0)
        lo, hi = np.percentile(cov, 25, axis=0), np.percentile(cov, 75, axis=0)
        (line,) = ax.plot(grid, 100 * med, label=name)
        ax.fill_between(grid, 100 * lo, 100 * hi, color=line.get_color(), alpha=0.15)
    ax.set_xlim(0, grid[-1])
    ax.set_xlabel("path driven (m)")
    ax.set_ylabel("reachable free area searched (%)")
    ax.set_title(f"coverage against path length, suite {result['suite']} (median, 25-75 %)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(out / "coverage_vs_path.png", dpi=120)
    plt.close(fig)

    # every world of the suite: a row per world, a column per agent
    names = list(result["episodes"])
    n_worlds = len(result["worlds"])
    side = 2.4 if n_worlds <= 20 else 1.8
    fig, axes = plt.subplots(
        n_worlds, len(names), figsize=(side * len(names), side * n_worlds), squeeze=False
    )
    for col, name in enumerate(names):
        # the first run of an agent trained with several seeds
        first = [e for e in result["episodes"][name] if e.get("run", 0) == 0]
        for row, e in enumerate(first):
            ax = axes[row][col]
            if e["render"] is not None:
                ax.imshow(e["render"])
            ax.set_title(
                f"{name}: {e['world']}\n{e['path_m']:.0f} m, {100 * e['coverage']:.0f} %, "
                f"{e['steps']} steps",
                fontsize=7,
            )
            ax.set_axis_off()
    fig.suptitle(
        f"paths and targets on every world of suite {result['suite']}\n(red: path; green: "
        "targets reached, orange: not)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out / "trajectories.png", dpi=70 if n_worlds > 20 else 90)
    plt.close(fig)
