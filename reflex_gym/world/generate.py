"""Seeded procedural worlds for training and evaluation sets.

Three small kinds, each a closed enclosure with the robot's start inside and reflectors placed by
:func:`reflex_gym.world.placement.place_reflectors` (same seed, same reflectors):

* ``rooms``: a grid of 2-4 x 2-3 rooms of 3-6 m joined by 0.9-1.3 m doors; the doors form a
  spanning tree of the rooms plus a few extra, so every room is reachable.
* ``corridor``: a main corridor of 1.8-2.6 m x 12-24 m with 2-5 side branches of 3-8 m, some
  ending in a room; walls are the exact outline of the union (coordinates on a 10 cm lattice).
* ``obstacles``: a hall of 8-18 m x 8-14 m cluttered with rotated boxes and thin plates; every
  gap between two obstacles, or an obstacle and a wall, is at least 0.7 m wide, so the free
  space stays connected for a robot of 0.5 m diameter.

and ``building``, a floor of 15-40 m with corridors, rooms, doors, furniture and the artefacts
of SLAM maps (:mod:`reflex_gym.world.building`).

The start pose faces at least 1.6 m of free space (the thesis's look-around drives 1 m
ahead first). ``generate_world(kind, seed)`` is a pure function of its arguments.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.world.building import generate_building
from reflex_gym.world.model import World
from reflex_gym.world.placement import place_reflectors
from reflex_gym.world.raster import rasterize_world
from reflex_gym.world.rosmap import boundary_segments

__all__ = ["ALL_WORLD_KINDS", "WORLD_KINDS", "generate_world"]

#: the small kinds drawn by ``generate:any`` and the training and held-out suites
WORLD_KINDS = ("rooms", "corridor", "obstacles")
#: every kind, with the SLAM-map-like floors of :mod:`reflex_gym.world.building`
ALL_WORLD_KINDS = (*WORLD_KINDS, "building")
_MIN_GAP_M = 0.7


def _rooms(rng: np.random.Generator) -> tuple[list[np.ndarray], list[np.ndarray], Pose2D]:
    nx, ny = int(rng.integers(2, 5)), int(rng.integers(2, 4))
    xs = np.concatenate([[0.0], np.cumsum(np.round(rng.uniform(3.0, 6.0, nx), 1))])
    ys = np.concatenate([[0.0], np.cumsum(np.round(rng.uniform(3.0, 6.0, ny), 1))])
    walls = [
        np.array(
            [[xs[0], ys[0]], [xs[-1], ys[0]], [xs[-1], ys[-1]], [xs[0], ys[-1]], [xs[0], ys[0]]]
        )
    ]
    # edges between neighbouring rooms: (kind, i, j) vertical wall at xs[i] in row j, etc.
    edges = [("v", i, j) for i in range(1, nx) for j in range(ny)]
    edges += [("h", i, j) for i in range(nx) for j in range(1, ny)]
    parent = list(range(nx * ny))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    order = rng.permutation(len(edges))
    doors = set()
    for e in order:
        kind, i, j = edges[e]
        a, b = (j * nx + i - 1, j * nx + i) if kind == "v" else ((j - 1) * nx + i, j * nx + i)
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[ra] = rb
            doors.add(int(e))
        elif rng.random() < 0.25:
            doors.add(int(e))
    for e, (kind, i, j) in enumerate(edges):
        if kind == "v":
            x, lo, hi = xs[i], ys[j], ys[j + 1]
        else:
            x, lo, hi = ys[j], xs[i], xs[i + 1]
        pieces = [(lo, hi)]
        if e in doors:
            width = round(float(rng.uniform(0.9, 1.3)), 2)
            d0 = round(float(rng.uniform(lo + 0.3, hi - 0.3 - width)), 2)
            pieces = [(lo, d0), (d0 + width, hi)]
        for a, b in pieces:
            if b - a < 0.05:
                continue
            if kind == "v":
                walls.append(np.array([[x, a], [x, b]]))
            else:
                walls.append(np.array([[a, x], [b, x]]))
    i0, j0 = int(rng.integers(nx)), int(rng.integers(ny))
    start = Pose2D(
        float((xs[i0] + xs[i0 + 1]) / 2),
        float((ys[j0] + ys[j0 + 1]) / 2),
        float(rng.uniform(-math.pi, math.pi)),
    )
    return walls, [], start


def _corridor(rng: np.random.Generator) -> tuple[list[np.ndarray], list[np.ndarray], Pose2D]:
    lattice = 0.1
    width = round(float(rng.uniform(1.8, 2.6)), 1)
    length = round(float(rng.uniform(12.0, 24.0)), 1)
    rects = [(0.0, 0.0, length, width)]
    n_branches = int(rng.integers(2, 6))
    slots = np.sort(rng.choice(np.arange(1.5, length - 2.5, 0.1), n_branches, replace=False))
    last_end = {1: -10.0, -1: -10.0}
    for s in slots:
        side = 1 if rng.random() < 0.5 else -1
        bw = round(float(rng.uniform(1.4, 2.2)), 1)
        if s < last_end[side] + 0.8:
            side = -side
            if s < last_end[side] + 0.8:
                continue
        bl = round(float(rng.uniform(3.0, 8.0)), 1)
        x0 = round(float(s), 1)
        if side > 0:
            rects.append((x0, width, x0 + bw, width + bl))
            tip = width + bl
        else:
            rects.append((x0, -bl, x0 + bw, 0.0))
            tip = -bl
        last_end[side] = x0 + bw
        if rng.random() < 0.5:  # a room at the branch's end
            rw, rh = round(float(rng.uniform(3.0, 5.0)), 1), round(float(rng.uniform(2.5, 4.0)), 1)
            cx = x0 + bw / 2
            if side > 0:
                rects.append((round(cx - rw / 2, 1), tip, round(cx + rw / 2, 1), tip + rh))
            else:
                rects.append((round(cx - rw / 2, 1), tip - rh, round(cx + rw / 2, 1), tip))
    xs = [r[0] for r in rects] + [r[2] for r in rects]
    ys = [r[1] for r in rects] + [r[3] for r in rects]
    ox, oy = min(xs) - 1.0, min(ys) - 1.0
    w = int(round((max(xs) + 1.0 - ox) / lattice))
    h = int(round((max(ys) + 1.0 - oy) / lattice))
    free = np.zeros((h, w), dtype=bool)
    for x0, y0, x1, y1 in rects:
        free[
            int(round((y0 - oy) / lattice)) : int(round((y1 - oy) / lattice)),
            int(round((x0 - ox) / lattice)) : int(round((x1 - ox) / lattice)),
        ] = True
    segs = boundary_segments(~free, ox, oy, lattice)
    walls = [s.reshape(2, 2) for s in np.round(segs, 6)]
    start = Pose2D(round(float(rng.uniform(0.8, 2.5)), 2), width / 2, 0.0)
    return walls, [], start


def _obstacles(
    rng: np.random.Generator, num_obstacles: int | None
) -> tuple[list[np.ndarray], list[np.ndarray], Pose2D]:
    wx, wy = round(float(rng.uniform(8.0, 18.0)), 1), round(float(rng.uniform(8.0, 14.0)), 1)
    if num_obstacles is not None:  # scale the hall so the clutter fits
        side = max(8.0, math.sqrt(num_obstacles * 4.0))
        wx, wy = round(side * 1.25, 1), round(side, 1)
    walls = [np.array([[0, 0], [wx, 0], [wx, wy], [0, wy], [0, 0]], dtype=float)]
    start = Pose2D(
        round(float(rng.uniform(1.0, wx - 1.0)), 2),
        round(float(rng.uniform(1.0, wy - 1.0)), 2),
        float(rng.uniform(-math.pi, math.pi)),
    )
    target = num_obstacles if num_obstacles is not None else int(rng.integers(4, 13))
    placed: list[tuple[float, float, float]] = []  # bounding circles
    obstacles = []
    tries = 0
    while len(obstacles) < target and tries < 200 * max(target, 1):
        tries += 1
        if rng.random() < 0.3:  # thin plate
            hl, hw = rng.uniform(0.3, 1.0), rng.uniform(0.01, 0.025)
        else:
            hl, hw = rng.uniform(0.15, 0.75), rng.uniform(0.15, 0.6)
        rad = math.hypot(hl, hw)
        cx, cy = (
            rng.uniform(rad + _MIN_GAP_M, wx - rad - _MIN_GAP_M),
            rng.uniform(rad + _MIN_GAP_M, wy - rad - _MIN_GAP_M),
        )
        if cx <= rad or cy <= rad:
            continue
        if math.hypot(cx - start.x_m, cy - start.y_m) < rad + 1.0:
            continue
        if any(math.hypot(cx - px, cy - py) < rad + pr + _MIN_GAP_M for px, py, pr in placed):
            continue
        yaw = rng.uniform(0, math.pi) if rng.random() < 0.5 else rng.choice([0.0, math.pi / 2])
        c, s = math.cos(yaw), math.sin(yaw)
        corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]]) @ np.array(
            [[c, s], [-s, c]]
        )
        obstacles.append(np.round(corners + np.array([cx, cy]), 4))
        placed.append((cx, cy, rad))
    return walls, obstacles, start


def _look_around_heading(world: World, ahead_m: float = 1.6, half_width_m: float = 0.3) -> Pose2D:
    """The start pose turned, if need be, so the thesis's look-around fits: ``ahead_m`` of
    free space straight ahead (1 m of driving plus the body) with ``half_width_m`` of
    clearance. The drawn heading is kept when it fits; otherwise the nearest of 36 headings
    that does (and the drawn one when none does)."""
    raster = rasterize_world(world)
    start = world.start_pose

    def fits(heading: float) -> bool:
        for d in np.arange(0.0, ahead_m + 1e-9, 0.1):
            x = start.x_m + d * math.cos(heading)
            y = start.y_m + d * math.sin(heading)
            if not raster.is_free_point(x, y, clearance_m=half_width_m):
                return False
        return True

    offsets = sorted((math.radians(10.0 * k) for k in range(-17, 19)), key=abs)
    for off in offsets:
        h = math.atan2(math.sin(start.heading_rad + off), math.cos(start.heading_rad + off))
        if fits(h):
            return Pose2D(start.x_m, start.y_m, h)
    return start


def generate_world(
    kind: str, seed: int, *, num_obstacles: int | None = None, place: bool = True
) -> World:
    """A procedural world of ``kind`` (``rooms``, ``corridor``, ``obstacles``, ``building``)
    from ``seed``.

    ``num_obstacles`` (``obstacles`` only) fixes the clutter count, e.g. 50 boxes for a
    world of > 200 segments. ``place=False`` skips reflector placement.
    """
    if kind not in ALL_WORLD_KINDS:
        raise ValueError(f"unknown world kind {kind!r}: choose one of {', '.join(ALL_WORLD_KINDS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    if kind == "building":
        world = generate_building(int(seed))
        if place:
            world = world.with_reflectors(place_reflectors(world, seed=int(seed)).reflectors)
        return world
    rng = np.random.default_rng([int(seed), WORLD_KINDS.index(kind)])
    if kind == "rooms":
        walls, obstacles, start = _rooms(rng)
    elif kind == "corridor":
        walls, obstacles, start = _corridor(rng)
    else:
        walls, obstacles, start = _obstacles(rng, num_obstacles)
    suffix = f"-n{num_obstacles}" if num_obstacles is not None else ""
    world = World(
        name=f"gen-{kind}-{seed}{suffix}",
        description=f"Procedural {kind} world, seed {seed}"
        + (f", {num_obstacles} obstacles" if suffix else ""),
        walls=tuple(walls),
        obstacles=tuple(obstacles),
        start_pose=start,
        source=f"generated:{kind}:{seed}{suffix}",
    )
    world = dataclasses.replace(world, start_pose=_look_around_heading(world))
    if place:
        plan = place_reflectors(world, seed=int(seed))
        world = world.with_reflectors(plan.reflectors)
    return world
