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
        else:
            a = _random_reachable_target(env, rng)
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


def _random_reachable_target(env, rng: np.random.Generator) -> np.ndarray:
    """The action for a random known-free cell the robot fits on (clearance >= 0.35 m)."""
    system = env.unwrapped.system
    cand = np.argwhere(system.clearance() >= 0.35)
    iy, ix = cand[rng.integers(len(cand))]
    xy = np.array(system.grid.cell_centre(iy, ix)) / env.unwrapped.half_extent_m
    return xy.astype(np.float32)


class RandomReachableTargets:
    """A wrapper factory for ``gymnasium.make_vec``: each sub-env replaces the action it is
    given by a random reachable target (:func:`_random_reachable_target`), so a vector of
    workers steps the same kind of moves as the single-env rows. A class, not a lambda, so
    the async workers can be sent it."""

    def __call__(self, env):
        import gymnasium as gym

        class _Targets(gym.ActionWrapper):
            def __init__(self, inner):
                super().__init__(inner)
                self._rng = np.random.default_rng(0)

            def reset(self, *, seed=None, options=None):
                if seed is not None:
                    self._rng = np.random.default_rng(seed)
                return super().reset(seed=seed, options=options)

            def action(self, action):
                return _random_reachable_target(self.env, self._rng)

        return _Targets(env)


def _cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far (Linux ``/proc``)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _vector_steps(num_envs: int, steps_per_env: int, env_id: str) -> dict:
    """Env steps per second of ``num_envs`` async workers of ``env_id`` on generated rooms,
    each driving to random reachable targets (steps summed over the workers), and how busy
    each worker was (its CPU time over the wall time: a vector env waits for its slowest
    worker at every step)."""
    import gymnasium as gym

    import reflex_gym  # noqa: F401 - registers the ids

    envs = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="async",
        wrappers=[RandomReachableTargets()],
        world="generate:rooms",
    )
    try:
        envs.reset(seed=list(range(num_envs)))
        action = np.zeros((num_envs, 2), np.float32)
        envs.step(action)  # the workers' first step compiles their kernels
        cpu0 = [_cpu_s(p.pid) for p in envs.processes]
        t = time.perf_counter()
        for _ in range(steps_per_env):
            envs.step(action)  # autoreset: a finished episode starts again in its worker
        wall = time.perf_counter() - t
        busy = [(_cpu_s(p.pid) - c) / wall for p, c in zip(envs.processes, cpu0, strict=True)]
    finally:
        envs.close()
    return {
        "fidelity": gym.spec(env_id).kwargs["fidelity"],
        "workers": num_envs,
        "steps": num_envs * steps_per_env,
        "steps_per_s": num_envs * steps_per_env / wall,
        "busy": busy,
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
        for f in ("kinematic", "fast", "full")
        for a in ("random", "reachable")
    ]
    # 4 workers on the 2 cores: one idles while the others finish their moves
    vector = [
        _vector_steps(n, steps // 2 if quick else steps, env_id)
        for env_id, counts in (
            ("reflex_gym/ExploreKinematic-v0", (1, 2, 4)),
            ("reflex_gym/ExploreFast-v0", (1, 2)),
        )
        for n in counts
    ]
    return {"throughput": rows, "vector": vector, "memory": _memory()}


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
    v = result.get("vector", [])
    if v:
        lines += [
            "",
            'Async vector envs (`gymnasium.make_vec(..., vectorization_mode="async")`, '
            "generated rooms, random reachable targets; steps summed over the workers):",
            "",
            "| fidelity | workers | env steps | env steps/s | per worker | workers' CPU / wall |",
            "|---|---:|---:|---:|---:|---|",
        ]
        lines += [
            f"| {r['fidelity']} | {r['workers']} | {r['steps']} | {r['steps_per_s']:.1f} | "
            f"{r['steps_per_s'] / r['workers']:.1f} | "
            f"{', '.join(f'{100 * b:.0f} %' for b in r['busy'])} |"
            for r in v
        ]
    m = result["memory"]
    lines += [
        "",
        f"Memory: one full-fidelity env after reset and a step holds {m['one_env_mb']:.1f} MB of "
        f"Python/numpy allocations; 8 async fast envs: worker processes together "
        f"{m['eight_async_workers_mb']:.0f} MB RSS (each a Python with numpy, numba, OpenCV and pymunk).",
    ]
    return "\n".join(lines)
