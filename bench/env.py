"""The exploration env: steps per second, real-time factor, time per stage, memory."""

from __future__ import annotations

import os
import time

import numpy as np

from reflex_gym.envs.explore import ExploreEnv


def _rss_mb(pid: int | None = None) -> float:
    with open(f"/proc/{pid or os.getpid()}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def _episode_steps(fidelity: str, actions: str, steps: int, seed: int) -> dict:
    env = ExploreEnv("generate:rooms", fidelity=fidelity)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    wall = sim = 0.0
    env_overhead = 0.0
    reached = 0
    stages0 = dict(env.system.timings)
    done = 0
    while done < steps:
        if actions == "random":
            a = rng.uniform(-1, 1, 2).astype(np.float32)
        else:  # a random known-free target the robot fits on
            cand = np.argwhere(env.system.clearance() >= 0.35)
            iy, ix = cand[rng.integers(len(cand))]
            a = (np.array(env.system.grid.cell_centre(iy, ix)) / env.half_extent_m).astype(
                np.float32
            )
        t = time.perf_counter()
        before = sum(env.system.timings.values())
        _, _, term, trunc, info = env.step(a)
        dt = time.perf_counter() - t
        wall += dt
        env_overhead += dt - (sum(env.system.timings.values()) - before)
        sim += info["step_time_s"]
        reached += info["reached"]
        done += 1
        if term or trunc:
            for k, v in env.system.timings.items():
                stages0[k] = stages0.get(k, 0.0) - v
            _obs, info = env.reset()
            for k, v in env.system.timings.items():
                stages0[k] += v
    stages = {k: env.system.timings[k] - stages0.get(k, 0.0) for k in env.system.timings}
    stages["env (obs, reward, termination, info, planning)"] = env_overhead
    total = sum(stages.values())
    return {
        "fidelity": fidelity,
        "actions": actions,
        "steps": steps,
        "reached": reached,
        "steps_per_s": steps / wall,
        "realtime_x": sim / wall,
        "shares": {k: v / total for k, v in stages.items()},
    }


def _memory() -> dict:
    import tracemalloc

    import gymnasium as gym

    import reflex_gym  # noqa: F401 - registers the ids

    tracemalloc.start()
    env = ExploreEnv("thesis-corridor", fidelity="full")
    env.reset(seed=0)
    env.step(np.zeros(2, np.float32))
    one = tracemalloc.get_traced_memory()[0] / 2**20
    tracemalloc.stop()
    envs = gym.make_vec(
        "reflex_gym/ExploreFast-v0", num_envs=8, vectorization_mode="async", world="thesis-corridor"
    )
    envs.reset(seed=0)
    workers = sum(_rss_mb(p.pid) for p in envs.processes)
    envs.close()
    return {"one_env_mb": one, "eight_async_workers_mb": workers}


def run(quick: bool = False) -> dict:
    """Throughput rows and the memory figures."""
    steps = 10 if quick else 40
    rows = [
        _episode_steps(f, a, steps, seed=0)
        for f in ("fast", "full")
        for a in ("random", "reachable")
    ]
    return {"throughput": rows, "memory": _memory()}


def format_table(result: dict) -> str:
    """Markdown tables of :func:`run`'s result."""
    lines = [
        "| fidelity | actions | steps | targets reached | steps/s | real-time factor | motion | scans | localization | map | env |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in result["throughput"]:
        sh = r["shares"]
        env_share = next(v for k, v in sh.items() if k.startswith("env"))
        lines.append(
            f"| {r['fidelity']} | {r['actions']} | {r['steps']} | {r['reached']} | {r['steps_per_s']:.1f} | "
            f"{r['realtime_x']:.0f}x | {100 * sh['motion']:.0f} % | {100 * sh['scans']:.0f} % | "
            f"{100 * sh['localization']:.0f} % | {100 * sh['map']:.0f} % | {100 * env_share:.0f} % |"
        )
    m = result["memory"]
    lines += [
        "",
        f"Memory: one full-fidelity env after reset and a step holds {m['one_env_mb']:.1f} MB of "
        f"Python/numpy allocations; 8 async fast envs: worker processes together "
        f"{m['eight_async_workers_mb']:.0f} MB RSS (each a Python with numpy, numba, OpenCV and pymunk).",
    ]
    return "\n".join(lines)
