"""The main job: explore one world with one agent, print the thesis's step table, write the
results (``reflex explore``).

Written to ``out_dir`` (each file as soon as it exists, so Ctrl-C keeps everything so far):

* ``steps/step-NN.png``: the map after each step (thesis figures 4.1, 4.4, 4.7); step 0 is
  the look-around;
* ``steps.csv``: the step table, a row per step as it happens;
* ``map.png`` (800 x 800, the thesis's three colours), ``map.pgm`` + ``map.yaml`` (ROS
  map_server) and ``trajectory.png`` (figure 4.2), rewritten after every step;
* at the end: ``map_vs_truth.png`` (figure 4.3: map, ground truth, differences; not on the
  robot), ``explore.mp4`` and ``summary.json``.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reflex_gym.agents.base import MapAgent
from reflex_gym.apps.flight_recorder import FlightRecorder
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.map_files import save_map_server, save_png
from reflex_gym.render import (
    LegendItem,
    annotate,
    crop_known,
    map_vs_truth_image,
    save_image,
    truth_in_map_cells,
    write_video,
)

__all__ = [
    "STEP_TABLE_HEADER",
    "StepRecord",
    "Terminated",
    "format_step",
    "raise_if_terminated",
    "run_exploration",
    "terminate_like_ctrl_c",
]


@dataclass
class StepRecord:
    """One row of the step table. Poses and points in the map frame (the first sensor pose):
    metres and degrees counter-clockwise; the ``thesis_*`` fields give the pose in the
    thesis's frame (X right and Y forward of the start, cm, heading clockwise)."""

    step: int
    x_m: float
    y_m: float
    heading_deg: float
    thesis_x_cm: float
    thesis_y_cm: float
    thesis_heading_deg: float
    target_x_m: float
    target_y_m: float
    how: str
    step_time_s: float
    sim_time_s: float
    planner_ms: float
    reason: str
    reached: bool
    path_m: float
    total_path_m: float
    collisions: int
    coverage: float
    localization: str
    occupied: str
    termination: str


STEP_TABLE_HEADER = (
    f"{'step':>4s}  {'pose x, y (m), heading (deg)':>28s}  {'next point (m)':>14s}  "
    f"{'step s':>6s}  {'plan ms':>7s}  {'searched':>8s}  {'occupied':>8s}  result"
)


def format_step(r: StepRecord) -> str:
    """One line of the printed step table."""
    target = "-" if math.isnan(r.target_x_m) else f"{r.target_x_m:6.2f},{r.target_y_m:6.2f}"
    planner = "-" if math.isnan(r.planner_ms) else f"{r.planner_ms:7.1f}"
    occupied = ("closed" if r.occupied.startswith("closed") else "open") if r.occupied else "-"
    searched = "-" if math.isnan(r.coverage) else f"{100 * r.coverage:7.1f}%"  # no truth: robot
    return (
        f"{r.step:4d}  {r.x_m:8.2f},{r.y_m:8.2f},{r.heading_deg:8.1f}  {target:>14s}  "
        f"{r.step_time_s:6.1f}  {planner:>7s}  {searched:>8s}  {occupied[:8]:>8s}  "
        f"{r.reason}"
    )


def _pose_fields(obs: dict[str, np.ndarray]) -> dict[str, float]:
    x, y, th = (float(v) for v in obs["pose"])
    return {
        "x_m": x,
        "y_m": y,
        "heading_deg": math.degrees(th),
        "thesis_x_cm": -100.0 * y + 0.0,
        "thesis_y_cm": 100.0 * x + 0.0,
        "thesis_heading_deg": -math.degrees(th) + 0.0,
    }


def _write_map(env: ExploreEnv, out: Path) -> None:
    grid = env.system.grid
    save_png(grid, out / "map.png")
    save_map_server(grid, out / "map")


#: the map's colours (the thesis's), RGB
_MAP_LEGEND: list[LegendItem] = [
    ("free", (255, 255, 255), "box"),
    ("occupied", (0, 0, 0), "box"),
    ("unknown", (128, 128, 128), "box"),
]
_ROBOT = ("robot (heading tick)", (0, 0, 255), "ring")
_PATH = ("path", (220, 0, 0), "line")
_REFLECTORS = ("reflectors", (0, 80, 200), "box")
#: the legend of a step's picture and of the frames along its drive
_STEP_LEGEND: list[LegendItem] = [
    _PATH,
    _ROBOT,
    ("target", (0, 170, 0), "square"),
    _REFLECTORS,
    *_MAP_LEGEND,
]


def step_picture(env: ExploreEnv, name: str, step: int, record: StepRecord | None) -> np.ndarray:
    """The step's figure, RGB: the env's picture with a title (world and agent, step), what
    the step did, a metre scale bar and a legend."""
    frame = env.render()
    what = "look-around" if step == 0 else f"step {step}"
    sub = ""
    if record is not None:
        searched = (
            "" if math.isnan(record.coverage) else f", searched {100 * record.coverage:.1f} %"
        )
        sub = f"{record.reason}{searched}, path {record.total_path_m:.1f} m"
    return annotate(
        frame,
        f"{name}: {what}",
        _STEP_LEGEND,
        env.picture_pixels_per_m,
        subtitle=sub,
    )


#: the video's frame rate; a step's own picture is held for a second
VIDEO_FPS = 8
#: a frame every this many metres driven along a move
VIDEO_FRAME_SPACING_M = 0.25


def moving_pictures(
    env: ExploreEnv, name: str, step: int, cells_before: np.ndarray, path_start: int
) -> list[np.ndarray]:
    """Frames of the robot driving during ``step``, RGB: the map as it was when the move
    began, the robot every :data:`VIDEO_FRAME_SPACING_M` along the path it took (heading:
    the direction of travel), framed as the step's own picture."""
    path = env.trajectory
    if path_start < 1 or len(path) - path_start < 1:
        return []
    seg = np.asarray(path[path_start - 1 :], float)
    d = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(seg, axis=0).T))])
    if d[-1] < VIDEO_FRAME_SPACING_M:
        return []
    out = []
    grid_cells = env.system.grid.cells
    for s in np.arange(VIDEO_FRAME_SPACING_M, d[-1], VIDEO_FRAME_SPACING_M)[:120]:
        k = int(np.searchsorted(d, s))
        a, b = seg[max(k - 1, 0)], seg[min(k, len(seg) - 1)]
        heading = math.atan2(b[1] - a[1], b[0] - a[0]) if np.any(a != b) else 0.0
        frame = env.render_moving(
            cells_before,
            [tuple(p) for p in path[: path_start + k]],
            Pose2D(float(b[0]), float(b[1]), heading),
            window_cells=grid_cells,
        )
        out.append(
            annotate(
                frame,
                f"{name}: step {step}, driving",
                _STEP_LEGEND,
                env.picture_pixels_per_m,
                subtitle=f"{s:.1f} m of {d[-1]:.1f} m",
            )
        )
    return out


def trajectory_picture(env: ExploreEnv, name: str) -> np.ndarray:
    """The thesis's figure 4.2, RGB, with a title, scale bar and legend."""
    img = env.render_trajectory()
    return annotate(
        img,
        f"{name}: path and targets",
        [
            _PATH,
            ("target reached", (0, 170, 0), "square"),
            ("target not reached", (255, 140, 0), "square"),
            _ROBOT,
            _REFLECTORS,
            *_MAP_LEGEND,
        ],
        env.picture_pixels_per_m,
        subtitle=f"{len(env.targets)} steps (targets numbered), "
        f"{env.system.sensing.odometry.distance_m:.1f} m driven",
    )


def _final_pictures(env: ExploreEnv, out: Path, frames: list[np.ndarray], name: str) -> list[str]:
    """The end's pictures (``trajectory.png`` is already written after every step)."""
    if not (out / "trajectory.png").exists():  # interrupted before the first step's record
        save_image(trajectory_picture(env, name)[..., ::-1], out / "trajectory.png")
    written = ["trajectory.png"]
    grid = env.system.grid
    save_image(crop_known(grid.cells), out / "map-cropped.png")
    written.append("map-cropped.png")
    if env.ground_truth is not None:  # on the robot there is no ground truth to compare with
        rows, cols = grid.known_window(margin_cells=10)
        truth = truth_in_map_cells(
            env.ground_truth,
            env.system.map_in_world,
            grid.frame,
            rows,
            cols,
        )
        scale = 2
        img = map_vs_truth_image(grid.cells[rows, cols], truth, scale=scale)
        bgr = [
            ("matches a true wall", (0, 0, 0), "box"),
            ("free where a wall is (red)", (0, 0, 230), "box"),
            ("obstacle where none is (blue; reflector posts too)", (230, 80, 0), "box"),
            ("not searched", (170, 170, 170), "box"),
        ]
        img = annotate(
            img,
            f"{name}: map, ground truth, differences",
            bgr,
            scale / grid.resolution_m,
        )
        save_image(img, out / "map_vs_truth.png")
        written.append("map_vs_truth.png")
    if frames:
        write_video(frames, out / "explore.mp4", fps=VIDEO_FPS)
        written.append("explore.mp4")
    return written


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread by :func:`terminate_like_ctrl_c`'s handler: the run
    stops as on Ctrl-C (motors stopped, everything so far written)."""


#: set by :func:`terminate_like_ctrl_c`'s handler: a SIGTERM arrived
_TERMINATE_REQUESTED = threading.Event()


@contextlib.contextmanager
def terminate_like_ctrl_c() -> Iterator[None]:
    """Within the block, SIGTERM stops the run as Ctrl-C does (:class:`Terminated`); the
    previous handler is restored after. Only in the main thread (elsewhere a no-op).

    The handler raises where the main thread happens to be; when that is a destructor
    (numba's compiler frees LLVM objects while it compiles a kernel the first time), Python
    prints the exception and goes on, so the handler also leaves a mark that
    :func:`raise_if_terminated` turns into :class:`Terminated` at the next step."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame) -> None:
        _TERMINATE_REQUESTED.set()
        raise Terminated()

    _TERMINATE_REQUESTED.clear()
    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
        _TERMINATE_REQUESTED.clear()


def raise_if_terminated() -> None:
    """Raise :class:`Terminated` if a SIGTERM arrived within :func:`terminate_like_ctrl_c`
    (its own exception may have been lost in a destructor)."""
    if _TERMINATE_REQUESTED.is_set():
        raise Terminated()


def run_exploration(
    env: ExploreEnv,
    agent: MapAgent | Any,
    out_dir: str | Path | None,
    *,
    seed: int | None = 0,
    max_steps: int | None = None,
    on_step: Callable[[StepRecord], None] | None = None,
    write_step_pngs: bool = True,
    load_time_s: float = 0.0,
    recorder: FlightRecorder | None = None,
    run_facts: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Explore until the env terminates, ``max_steps`` steps, or Ctrl-C; return the summary.

    ``env`` must be an :class:`ExploreEnv` made with ``render_mode="rgb_array"`` (unwrapped:
    this job reads the ground truth for the summary; the agent sees only observations).
    ``agent`` is anything with SB3's ``predict``. ``out_dir=None`` writes nothing.
    ``on_step`` gets each :class:`StepRecord` as it happens (the CLI prints it).
    ``max_steps=None`` takes the env's budget for the world (:meth:`ExploreEnv.step_budget`).
    ``load_time_s``: the seconds spent making the env (loading the world, placing reflectors),
    reported as ``load_time_s`` and counted in ``wall_time_s``. ``recorder``: a
    :class:`~reflex_gym.apps.flight_recorder.FlightRecorder` that logs the run (every scan,
    localization, map update and base command, the map after every step, the step table;
    ``run_facts`` are kept in its first message); it is closed at the end.
    """
    if env.render_mode != "rgb_array":
        raise ValueError("run_exploration needs an ExploreEnv made with render_mode='rgb_array'")
    out = Path(out_dir) if out_dir is not None else None
    if out is not None:
        (out / "steps").mkdir(parents=True, exist_ok=True)
    records: list[StepRecord] = []
    frames: list[np.ndarray] = []
    stopped = "step limit"
    csv_file = None
    writer = None
    wall0 = time.perf_counter()
    episode_start = True
    facts = run_facts or {}
    agent_name = facts.get("agent") or type(agent).__name__

    def title() -> str:
        """The figures' titles: the world (on the robot: the real one) and the agent."""
        world = facts.get("world") or (env.world.name if env.world is not None else None)
        return f"{world or 'the real world'}, {agent_name}"

    if recorder is not None:
        recorder.run_info(
            fidelity=env.fidelity,
            map_size_cells=env.map_size_cells,
            map_resolution_m=env.map_resolution_m,
            params=env.params,
            map_rule=env.map_rule,
            **(run_facts or {}),
        )
        env.recorder = recorder
    try:
        if out is not None:
            csv_file = open(out / "steps.csv", "w", newline="", encoding="utf-8")
            writer = csv.DictWriter(csv_file, fieldnames=list(StepRecord.__dataclass_fields__))
            writer.writeheader()
            csv_file.flush()
        # the look-around runs in reset(): inside the try, so Ctrl-C there keeps the map too
        obs, info = env.reset(seed=seed)
        raise_if_terminated()
        if max_steps is None:
            max_steps = env.step_budget()

        def record(step: int, obs, info, target, how, planner_s) -> None:
            r = StepRecord(
                step=step,
                **_pose_fields(obs),
                target_x_m=target[0],
                target_y_m=target[1],
                how=how,
                step_time_s=info["step_time_s"],
                sim_time_s=info["sim_time_s"],
                planner_ms=planner_s * 1e3,
                reason=info["step_reason"],
                reached=bool(info["reached"]),
                path_m=info["path_length_m"],
                total_path_m=info["total_path_m"],
                collisions=int(info["collisions"]),
                coverage=info["coverage"],
                localization=info["localization"],
                occupied=info["occupied_check"],
                termination=info["termination"],
            )
            records.append(r)
            if recorder is not None:
                t_s = env.system.sensing.time_s
                recorder.step(asdict(r), t_s)
                recorder.grid(env.system.grid, t_s)
            frame = step_picture(env, title(), step, r)
            frames.extend([frame] * VIDEO_FPS)  # a second on each step's own picture
            if out is not None:
                if write_step_pngs:
                    save_image(frame[..., ::-1], out / "steps" / f"step-{step:02d}.png")
                writer.writerow(asdict(r))
                csv_file.flush()
                _write_map(env, out)
                save_image(trajectory_picture(env, title())[..., ::-1], out / "trajectory.png")
            if on_step is not None:
                on_step(r)

        record(0, obs, info, (math.nan, math.nan), "look-around", math.nan)
        for step in range(1, max_steps + 1):
            t = time.perf_counter()
            action, _ = agent.predict(obs, None, np.array([episode_start]), True)
            planner_s = time.perf_counter() - t
            raise_if_terminated()
            episode_start = False
            explanation = {}
            if hasattr(agent, "last_explanations") and agent.last_explanations:
                explanation = agent.last_explanations[0]
            target = tuple(
                float(v) for v in np.asarray(action, float).reshape(2) * env.half_extent_m
            )
            cells_before = env.system.grid.cells.copy() if out is not None else None
            path_start = len(env.trajectory)
            obs, _, terminated, truncated, info = env.step(action)
            if out is not None:
                frames.extend(moving_pictures(env, title(), step, cells_before, path_start))
            record(step, obs, info, target, str(explanation.get("how", "")), planner_s)
            raise_if_terminated()
            if terminated:
                stopped = info["termination"]
                break
            if truncated:
                stopped = "truncated"
                break
    except KeyboardInterrupt as exc:
        how = "SIGTERM" if isinstance(exc, Terminated) else "Ctrl-C"
        stopped = f"interrupted ({how})" + ("" if records else " during the look-around")
    except Exception:
        # a lost port, a failed scanner...: keep the map so far, then report the error
        if csv_file is not None:
            csv_file.close()
            csv_file = None
        if out is not None and env.system is not None:
            _write_map(env, out)
        raise
    finally:
        if csv_file is not None:
            csv_file.close()
        if recorder is not None:
            if env.system is not None:
                recorder.grid(env.system.grid, env.system.sensing.time_s)  # the map at the end
            recorder.close()
            env.recorder = None
    if env.system is None:  # interrupted before the robot system was made: nothing to keep
        summary = {"stopped": stopped, "steps": 0, "wall_time_s": time.perf_counter() - wall0}
    else:
        summary = _summary(env, records, stopped, load_time_s + time.perf_counter() - wall0)
    summary["load_time_s"] = load_time_s
    summary["max_steps"] = max_steps
    if out is not None:
        summary["files"] = ["steps.csv", "steps/"]
        if env.system is not None:
            _write_map(env, out)
            summary["files"] += ["map.png", "map.pgm", "map.yaml"]
            summary["files"] += _final_pictures(env, out, frames, title())
        summary["files"].append("summary.json")
    if recorder is not None:
        summary["log"] = {
            "path": str(recorder.path),
            "messages": dict(sorted(recorder.counts.items())),
        }
    if out is not None:
        (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return summary


def _summary(env: ExploreEnv, records: list[StepRecord], stopped: str, wall_s: float) -> dict:
    cov = env.coverage_report()
    planner = [r.planner_ms for r in records if not math.isnan(r.planner_ms)]
    last = records[-1] if records else None
    return {
        "world": env.world.name if env.world is not None else "the real world",
        "fidelity": env.fidelity,
        "steps": max(len(records) - 1, 0),
        "stopped": stopped,
        "map_closed": bool(last and last.termination.startswith("occupied map check")),
        "path_length_m": last.total_path_m if last else 0.0,
        "sim_time_s": last.sim_time_s if last else 0.0,
        "wall_time_s": wall_s,
        "coverage": cov.searched_fraction,
        "searched_m2": cov.searched_area_m2,
        "reachable_free_m2": cov.free_area_m2,
        "occupied_precision": cov.occupied_precision,
        "occupied_recall": cov.occupied_recall,
        "collisions": int(sum(r.collisions for r in records)),
        "planner_ms_p50": float(np.percentile(planner, 50)) if planner else None,
        "planner_ms_p95": float(np.percentile(planner, 95)) if planner else None,
        "observation_points_m": [[r.target_x_m, r.target_y_m] for r in records[1:]],
    }
