"""Helpers shared by the benchmarks: worlds, random poses, timing."""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from reflex_gym.agents import NearestFrontierAgent
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.map_files import read_map_server_yaml
from reflex_gym.world.generate import generate_world
from reflex_gym.world.load import BUILTIN_WORLDS, load_world
from reflex_gym.world.model import World
from reflex_gym.world.raster import rasterize_world
from reflex_gym.world.rosmap import default_start, world_from_solid

#: the third-party SLAM maps kept beside the benchmarks (their licences in the folders)
MAPS_DIR = Path(__file__).resolve().parent / "maps"
SLAM_MAPS = (
    MAPS_DIR / "turtlebot3_office" / "map_office_raw.yaml",
    MAPS_DIR / "aws_bookstore" / "bookstore.yaml",
)


#: the turns of :func:`turned_slam_maps`, degrees
TURNS_DEG = (17.0, 30.0, 45.0)


def turned_slam_maps(degrees: tuple[float, ...] = TURNS_DEG) -> list[World]:
    """The SLAM maps turned by each of ``degrees`` (counter-clockwise) about their image's
    centre, nearest pixel, unknown where the turn brings in nothing, and started as a map
    without ``reflex.start`` is (:func:`~reflex_gym.world.rosmap.default_start`, facing
    +x). A map's frame is square to the building only when the robot that made it started
    so: here every wall is a staircase of pixels on the robot's map too, as on such maps."""
    out = []
    for path in SLAM_MAPS:
        m = read_map_server_yaml(path)
        # rows grow with y, so a turn counter-clockwise in the map frame is cv2's clockwise
        # turn of the image as stored; what the turn brings in from outside is not free
        free_px = m.free.astype(np.uint8)
        h, w = free_px.shape
        for deg in degrees:
            turn = cv2.getRotationMatrix2D((w / 2, h / 2), -deg, 1.0)
            c, s = abs(turn[0, 0]), abs(turn[0, 1])
            nw, nh = int(math.ceil(h * s + w * c)), int(math.ceil(h * c + w * s))
            turn[0, 2] += nw / 2 - w / 2
            turn[1, 2] += nh / 2 - h / 2
            free = (
                cv2.warpAffine(free_px, turn, (nw, nh), flags=cv2.INTER_NEAREST, borderValue=0) > 0
            )
            frame = GridFrame(nh, nw, m.resolution_m, m.origin_x_m, m.origin_y_m)
            name = f"{path.stem}-turned-{deg:g}"
            world = world_from_solid(
                ~free,
                frame,
                default_start(free, frame),
                name,
                f"{path.name} turned by {deg:g} degrees (nearest pixel)",
            )
            out.append(world)
    return out


def bench_worlds() -> list[World]:
    """The built-in worlds plus a generated hall of >= 200 segments."""
    worlds = [load_world(n) for n in BUILTIN_WORLDS]
    worlds.append(generate_world("obstacles", 0, num_obstacles=50))
    worlds.append(generate_world("rooms", 0))
    return worlds


def floor_worlds(reflectors: bool = True) -> list[World]:
    """Real floors: the two SLAM maps and two generated buildings (594 and 669 m^2 free), as
    full fidelity sees them (``reflectors``: placed automatically)."""
    worlds = [load_world(p, place_reflectors=reflectors) for p in SLAM_MAPS]
    worlds += [generate_world("building", s, place=reflectors) for s in (3, 10)]
    return worlds


def random_poses(world: World, n: int, seed: int = 0) -> np.ndarray:
    """(n, 3) poses ``[x, y, heading]`` uniformly over the cells the robot can reach."""
    raster = rasterize_world(world)
    iy, ix = np.nonzero(raster.robot_reachable)
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(iy), n)
    xy = raster.cell_centres_xy(iy[pick], ix[pick])
    xy += rng.uniform(-0.5, 0.5, xy.shape) * raster.resolution_m
    return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)])


def best_of(fn: Callable[..., object], *args: object, repeats: int = 5) -> float:
    """Best wall time of ``repeats`` calls ``fn(*args)``, seconds (least disturbed by load)."""
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        fn(*args)
        best = min(best, time.perf_counter() - t)
    return best


def machine_line() -> str:
    """One line describing where the numbers come from."""
    return f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, numpy {np.__version__}"


def maps_while_exploring(world: World, steps: int) -> tuple[ExploreEnv, list[dict]]:
    """``(env, observations)``: the reset's and every step's observation while the frontier
    agent explores ``world`` (fast fidelity) for at most ``steps`` steps: the maps the
    latency benches decide on."""
    env = ExploreEnv(world, fidelity="fast", stop_on=("no_frontier", "stall"))
    obs, _ = env.reset(seed=0)
    maps = [obs]
    driver = NearestFrontierAgent()
    for k in range(steps):
        a, _ = driver.predict(obs, None, np.array([k == 0]), True)
        obs, _, term, trunc, _ = env.step(a)
        maps.append(obs)
        if term or trunc:
            break
    return env, maps


def decision_times(agent: Any, maps: list[dict], repeats: int) -> dict[str, float]:
    """p50 and p95 (ms) of ``agent`` deciding on the maps in order, as in an episode (the
    first decision starts it; an agent follows the map from one decision to the next, as on
    the robot), the whole sequence ``repeats`` times."""
    times = []
    for _ in range(repeats):
        for k, o in enumerate(maps):
            t = time.perf_counter()
            agent.predict(o, None, np.array([k == 0]), True)
            times.append(time.perf_counter() - t)
    return {
        "p50_ms": 1e3 * float(np.percentile(times, 50)),
        "p95_ms": 1e3 * float(np.percentile(times, 95)),
        "decisions": len(times),
    }


def known_window_m(obs: dict, resolution_m: float) -> float:
    """The larger side of the known part of an observation's map, metres."""
    known = np.nonzero(obs["map"][0] != 128)
    return float(max(np.ptp(known[0]), np.ptp(known[1])) * resolution_m)
