"""Seeded buildings as a SLAM map would show them: corridors, rooms, doors, furniture, and
the artefacts of scan-matched maps.

:func:`generate_building` draws a floor on a 5 cm raster, the way a map_server map comes:

* **Floor**: 15-40 m across with 190-810 m^2 of free space: one to three corridors 1.4-2.4 m
  wide (along the floor, joined by cross corridors), with rows of rooms of 3-7 m off them;
  exterior walls 20 cm, interior walls 10 cm.
* **Doors** 0.7-1.0 m wide (14-20 pixels: walls and doors lie on the pixel lattice), every
  room one onto its corridor, some a second one, some a door to the next room, and a room
  still cut off a door to a neighbour that is not; a door is never within 0.3 m of a corner,
  and nothing (clutter, an unseen island) stands in front of one.
* **Furniture** in most rooms, kept 1 m clear of the doors: desks and tables (solid, or only
  their four 5 cm legs, as a scanner at 20 cm height sees a table), chairs (boxes or legs),
  shelves along walls and in rows with aisles of 0.5-0.8 m, and bins and plants along the
  corridors; pieces stand 0.5-0.8 m apart or against a wall.
* **SLAM artefacts**: ragged wall edges (boundary pixels flipped), free specks inside walls,
  1-pixel ray leaks through walls, and unknown islands in the free space.

Unknown pixels are solid, as for every ROS map (:mod:`reflex_gym.world.rosmap`): the walls of
the world are the exact boundaries between free and solid pixels. The start is a free pixel
in a corridor facing at least 1.6 m of free space. A pure function of its arguments.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from reflex_gym.geometry import GridFrame, Pose2D
from reflex_gym.mapping.distance import exact_distance_cells
from reflex_gym.mapping.map_files import save_map_server
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.world.format import heading_entry
from reflex_gym.world.model import World
from reflex_gym.world.rosmap import world_from_solid

__all__ = ["BuildingRaster", "Doorway", "building_raster", "generate_building", "save_building"]

RESOLUTION_M = 0.05
#: the farthest a generated floor's wall reaches from its start (max-norm, m): 40 m outline
MAX_REACH_M = 40.5
_FREE, _WALL, _UNKNOWN = 0, 1, 2


@dataclass(frozen=True)
class Doorway:
    """A door of a generated floor: its opening, world frame, metres. ``x0 .. x1`` by
    ``y0 .. y1`` is the gap cut through the wall; ``along`` says which way its width runs
    (``"x"``: a door in a wall along x, so ``width_m = x1 - x0``)."""

    x0: float
    y0: float
    x1: float
    y1: float
    along: str

    @property
    def width_m(self) -> float:
        """The door's width (0.7-1.0 m), metres."""
        return self.x1 - self.x0 if self.along == "x" else self.y1 - self.y0


@dataclass(frozen=True, eq=False)
class BuildingRaster:
    """A generated floor as pixels: ``cells`` (H, W) uint8, 0 free, 1 occupied, 2 unknown,
    rows growing with y, at ``frame``; ``start`` the robot's start pose (world frame);
    ``doors`` every door cut (what a map of the floor should show open)."""

    cells: np.ndarray
    frame: GridFrame
    start: Pose2D
    name: str
    description: str
    doors: tuple[Doorway, ...] = ()

    @property
    def free(self) -> np.ndarray:
        """(H, W) bool: the free pixels."""
        return self.cells == _FREE


class _Canvas:
    """Metres to pixels on the raster (x right, y up; ``img[iy, ix]``)."""

    def __init__(self, width_m: float, height_m: float, margin_m: float = 1.0) -> None:
        self.margin = margin_m
        self.w = int(math.ceil((width_m + 2 * margin_m) / RESOLUTION_M))
        self.h = int(math.ceil((height_m + 2 * margin_m) / RESOLUTION_M))
        self.img = np.full((self.h, self.w), _UNKNOWN, np.uint8)
        #: the doors cut so far
        self.doors: list[Doorway] = []

    def px(self, v_m: float) -> int:
        return int(round((v_m + self.margin) / RESOLUTION_M))

    def rect(self, x0: float, y0: float, x1: float, y1: float, value: int) -> None:
        a, b = sorted((self.px(x0), self.px(x1)))
        c, d = sorted((self.px(y0), self.px(y1)))
        self.img[max(c, 0) : max(d, 0), max(a, 0) : max(b, 0)] = value

    def free_rect(self, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
        a, b = sorted((self.px(x0), self.px(x1)))
        c, d = sorted((self.px(y0), self.px(y1)))
        return self.img[max(c, 0) : max(d, 0), max(a, 0) : max(b, 0)]

    def rotated_box(self, cx: float, cy: float, length: float, width: float, angle: float) -> None:
        pts = cv2.boxPoints(
            (
                (self.px(cx), self.px(cy)),
                (length / RESOLUTION_M, width / RESOLUTION_M),
                math.degrees(angle),
            )
        )
        cv2.fillPoly(self.img, [np.round(pts).astype(np.int32)], _WALL)


@dataclass
class _Room:
    x0: float
    y0: float
    x1: float
    y1: float
    doors: list[tuple[float, float, float, float]]  # door zones to keep clear (x0, y0, x1, y1)


def _snap(v: float) -> float:
    """``v`` on the pixel lattice: walls and doors fall on pixel edges, so their widths in
    pixels are the widths drawn (a 0.7 m door is 14 pixels, an interior wall 2)."""
    return round(v / RESOLUTION_M) * RESOLUTION_M


def _splits(rng: np.random.Generator, length: float, lo: float, hi: float) -> list[float]:
    """Cut ``length`` into pieces of ``lo``-``hi`` (the last one absorbs the rest), on the
    pixel lattice."""
    cuts = [0.0]
    while length - cuts[-1] > hi:
        cuts.append(_snap(cuts[-1] + float(rng.uniform(lo, hi))))
    if length - cuts[-1] < lo and len(cuts) > 1:
        cuts.pop()
    cuts.append(length)
    return cuts


def _door_span(rng: np.random.Generator, a: float, b: float) -> tuple[float, float] | None:
    """A door of 0.7-1.0 m between ``a`` and ``b``, 0.3 m from both ends, its edges on the
    pixel lattice (``a`` and ``b`` are on it)."""
    width = math.ceil(float(rng.uniform(0.7, 1.0)) / RESOLUTION_M - 1e-6) * RESOLUTION_M
    if b - a < width + 0.6 - 1e-9:
        return None
    lo = _snap(a + 0.3 + RESOLUTION_M / 2 - 1e-9)  # the first lattice point >= a + 0.3
    room = b - 0.3 - width - lo
    if room < -1e-9:
        return None
    start = (
        lo
        + math.floor(float(rng.uniform(0.0, max(room, 0.0))) / RESOLUTION_M + 1e-9) * RESOLUTION_M
    )
    return start, start + width


def _layout(rng: np.random.Generator, cv: _Canvas, width: float, height: float):
    """Corridors and rooms; returns (rooms, corridor rectangles)."""
    t_ext, t_int = 0.2, 0.1
    cv.rect(0, 0, width, height, _WALL)
    n_corr = 1 if height < 14 else (2 if height < 24 else 3)
    corr_w = [_snap(float(rng.uniform(1.4, 2.4))) for _ in range(n_corr)]
    rows_h = height - 2 * t_ext - sum(corr_w)
    n_rows = n_corr + 1
    extra = rng.dirichlet(np.ones(n_rows)) * max(rows_h - 3.0 * n_rows, 0.0)
    row_depths = 3.0 + extra if rows_h >= 3.0 * n_rows else np.full(n_rows, rows_h / n_rows)
    row_depths = [_snap(float(d)) for d in row_depths[:-1]]
    row_depths.append(height - 2 * t_ext - sum(corr_w) - sum(row_depths))  # on the lattice
    y = t_ext
    rows: list[tuple[float, float]] = []
    corridors: list[tuple[float, float, float, float]] = []
    for k in range(n_rows):
        d = float(row_depths[k])
        rows.append((y, y + d))
        y += d
        if k < n_corr:
            # half an interior wall off each side: the rooms beside keep the other half
            corridors.append((t_ext, y + t_int / 2, width - t_ext, y + corr_w[k] - t_int / 2))
            y += corr_w[k]
    for x0, y0, x1, y1 in corridors:
        cv.rect(x0, y0, x1, y1, _FREE)
    # cross corridors through the rows between two corridors, near both ends, sometimes
    # in the middle
    cross_x = [float(rng.uniform(t_ext + 0.3, 3.5)), float(rng.uniform(width - 4.0, width - 2.4))]
    if width > 25 and rng.random() < 0.6:
        cross_x.append(float(rng.uniform(width * 0.4, width * 0.6)))
    cross_x = [_snap(x) for x in cross_x]
    cross_w = [_snap(float(rng.uniform(1.4, 2.0))) for _ in cross_x]
    rooms: list[_Room] = []
    for k, (ry0, ry1) in enumerate(rows):
        middle = 0 < k < n_rows - 1
        # the row's stretches between cross corridors
        stretches = [(t_ext, width - t_ext)]
        if middle:
            stretches = []
            a = t_ext
            for cx, cw in sorted(zip(cross_x, cross_w, strict=True)):
                if cx - a >= 3.0:
                    stretches.append((a, cx))
                a = cx + cw
                cross = (cx + t_int / 2, ry0 - t_int / 2, cx + cw - t_int / 2, ry1 + t_int / 2)
                cv.rect(cross[0], cross[1] - 0.01, cross[2], cross[3] + 0.01, _FREE)
                corridors.append(cross)
            if width - t_ext - a >= 3.0:
                stretches.append((a, width - t_ext))
        for a, b in stretches:
            cuts = _splits(rng, b - a, 3.0, 7.0)
            for c0, c1 in itertools.pairwise(cuts):
                rooms.append(
                    _Room(
                        a + c0 + t_int / 2, ry0 + t_int / 2, a + c1 - t_int / 2, ry1 - t_int / 2, []
                    )
                )
    for r in rooms:
        cv.rect(r.x0, r.y0, r.x1, r.y1, _FREE)
    _doors(rng, cv, rooms, corridors, t_int)
    return rooms, corridors


def _shared_sides(a: _Room, b: tuple[float, float, float, float], t_int: float) -> list:
    """The wall stretches room ``a`` shares with rectangle ``b`` (a corridor or a room), as
    (axis, wall_lo, wall_hi, span_lo, span_hi) with 1.5 m of overlap at least."""
    x0, y0, x1, y1 = b
    over_x = min(x1, a.x1) - max(x0, a.x0)
    over_y = min(y1, a.y1) - max(y0, a.y0)
    sides = []
    if abs(y1 - a.y0) < t_int + 0.1 and over_x > 1.5:
        sides.append(("h", a.y0 - t_int, a.y0, max(x0, a.x0), min(x1, a.x1)))
    if abs(y0 - a.y1) < t_int + 0.1 and over_x > 1.5:
        sides.append(("h", a.y1, a.y1 + t_int, max(x0, a.x0), min(x1, a.x1)))
    if abs(x1 - a.x0) < t_int + 0.1 and over_y > 1.5:
        sides.append(("v", a.x0 - t_int, a.x0, max(y0, a.y0), min(y1, a.y1)))
    if abs(x0 - a.x1) < t_int + 0.1 and over_y > 1.5:
        sides.append(("v", a.x1, a.x1 + t_int, max(y0, a.y0), min(y1, a.y1)))
    return sides


def _cut_door(
    rng: np.random.Generator, cv: _Canvas, room: _Room, side, other: _Room | None
) -> bool:
    """Open a door of 0.7-1.0 m in ``side`` of ``room`` (and note the zone to keep clear in
    both rooms); False where the side is too short."""
    axis, w0, w1, a, b = side
    span = _door_span(rng, a, b)
    if span is None:
        return False
    if axis == "h":
        cv.rect(span[0], w0 - 0.01, span[1], w1 + 0.01, _FREE)
        zone = (span[0] - 0.3, w0 - 1.0, span[1] + 0.3, w1 + 1.0)
        cv.doors.append(Doorway(span[0], w0, span[1], w1, "x"))
    else:
        cv.rect(w0 - 0.01, span[0], w1 + 0.01, span[1], _FREE)
        zone = (w0 - 1.0, span[0] - 0.3, w1 + 1.0, span[1] + 0.3)
        cv.doors.append(Doorway(w0, span[0], w1, span[1], "y"))
    room.doors.append(zone)
    if other is not None:
        other.doors.append(zone)
    return True


def _doors(
    rng: np.random.Generator, cv: _Canvas, rooms: list[_Room], corridors, t_int: float
) -> None:
    """Every room gets a door onto a corridor where it has one beside it (a fifth a second
    one), some a door to a neighbouring room; then every room still cut off from the corridors
    gets a door to a neighbour that is not, until all are joined."""
    corridor_sides = [[s for c in corridors for s in _shared_sides(r, c, t_int)] for r in rooms]
    neighbours = [
        [
            (j, s)
            for j, o in enumerate(rooms)
            if j != i
            for s in _shared_sides(r, (o.x0, o.y0, o.x1, o.y1), t_int)
        ]
        for i, r in enumerate(rooms)
    ]
    joined = [False] * len(rooms)
    links: list[tuple[int, int]] = []
    for i, r in enumerate(rooms):
        sides = corridor_sides[i]
        n_doors = 2 if rng.random() < 0.2 else 1
        for _ in range(n_doors if sides else 0):
            if _cut_door(rng, cv, r, sides[int(rng.integers(len(sides)))], None):
                joined[i] = True
        if neighbours[i] and rng.random() < 0.3:
            j, side = neighbours[i][int(rng.integers(len(neighbours[i])))]
            if _cut_door(rng, cv, r, side, rooms[j]):
                links.append((i, j))
    for _ in range(len(rooms)):
        changed = True
        while changed:  # spread "joined" along the room-to-room doors
            changed = False
            for i, j in links:
                if joined[i] != joined[j]:
                    joined[i] = joined[j] = True
                    changed = True
        lonely = [i for i, ok in enumerate(joined) if not ok]
        if not lonely:
            return
        for i in lonely:
            options = [(j, s) for j, s in neighbours[i] if joined[j]]
            for k in rng.permutation(len(options)):
                j, side = options[int(k)]
                if _cut_door(rng, cv, rooms[i], side, rooms[j]):
                    links.append((i, j))
                    break
            else:
                # no joined neighbour yet: any side onto a corridor (a longer try) or a room
                for side in corridor_sides[i]:
                    if _cut_door(rng, cv, rooms[i], side, None):
                        joined[i] = True
                        break


def _clear_for(cv: _Canvas, box: tuple[float, float, float, float], gap: float, keep) -> bool:
    """Is the axis-aligned ``box`` free, with ``gap`` around it free or wall-side, and out of
    every zone in ``keep``?"""
    x0, y0, x1, y1 = box
    for k0, k1, k2, k3 in keep:
        if x0 < k2 and k0 < x1 and y0 < k3 and k1 < y1:
            return False
    inner = cv.free_rect(x0, y0, x1, y1)
    if inner.size == 0 or (inner != _FREE).any():
        return False
    ring = cv.free_rect(x0 - gap, y0 - gap, x1 + gap, y1 + gap)
    return not (ring == _WALL).any() or gap <= 0.0


def _legs(cv: _Canvas, x0: float, y0: float, x1: float, y1: float, leg: float) -> None:
    for x, y in ((x0, y0), (x1 - leg, y0), (x0, y1 - leg), (x1 - leg, y1 - leg)):
        cv.rect(x, y, x + leg, y + leg, _WALL)


def _furnish(rng: np.random.Generator, cv: _Canvas, room: _Room) -> None:
    """Desks, tables, chairs and shelves, 0.5-0.8 m apart or against a wall."""
    kind = rng.choice(["office", "meeting", "storage", "empty"], p=[0.45, 0.2, 0.2, 0.15])
    if kind == "empty":
        return
    keep = list(room.doors)
    w, h = room.x1 - room.x0, room.y1 - room.y0
    if kind == "meeting" and max(w, h) < 3.2:
        kind = "office"  # too small for a meeting table
    if kind == "storage":
        # rows of shelves across the room with aisles of 0.5-0.8 m
        along_x = w >= h
        depth = float(rng.uniform(0.35, 0.5))
        pos = (room.y0 if along_x else room.x0) + float(rng.uniform(0.5, 0.8))
        end = room.y1 if along_x else room.x1
        while pos + depth < end - 0.5:
            lo = (room.x0 if along_x else room.y0) + float(rng.uniform(0.6, 1.0))
            hi = (room.x1 if along_x else room.y1) - float(rng.uniform(0.0, 0.3))
            box = (lo, pos, hi, pos + depth) if along_x else (pos, lo, pos + depth, hi)
            if _clear_for(cv, box, 0.0, keep):
                cv.rect(*box, _WALL)
            pos += depth + float(rng.uniform(0.5, 0.8))
        return
    # shelves against walls
    for _ in range(int(rng.integers(0, 3))):
        length, depth = float(rng.uniform(0.8, 2.5)), float(rng.uniform(0.3, 0.45))
        side = int(rng.integers(4))
        if side in (0, 1) and w > length + 0.2:
            x = float(rng.uniform(room.x0, room.x1 - length))
            box = (
                (x, room.y0, x + length, room.y0 + depth)
                if side == 0
                else (x, room.y1 - depth, x + length, room.y1)
            )
        elif side in (2, 3) and h > length + 0.2:
            y = float(rng.uniform(room.y0, room.y1 - length))
            box = (
                (room.x0, y, room.x0 + depth, y + length)
                if side == 2
                else (room.x1 - depth, y, room.x1, y + length)
            )
        else:
            continue
        if _clear_for(cv, box, 0.0, keep):
            cv.rect(*box, _WALL)
            keep.append((box[0] - 0.5, box[1] - 0.5, box[2] + 0.5, box[3] + 0.5))
    # desks / a meeting table, and chairs; as boxes or only their legs
    n = 1 if kind == "meeting" else int(rng.integers(1, 5))
    for _ in range(n * 6):
        if n <= 0:
            break
        if kind == "meeting":
            length, width = (
                float(rng.uniform(1.6, min(3.5, max(w, h) - 1.5))),
                float(rng.uniform(0.9, 1.3)),
            )
        else:
            length, width = float(rng.uniform(1.2, 1.8)), float(rng.uniform(0.6, 0.8))
        if rng.random() < 0.5:
            length, width = width, length
        if w < length + 1.2 or h < width + 1.2:
            continue
        x = float(rng.uniform(room.x0 + 0.5, room.x1 - length - 0.5))
        y = float(rng.uniform(room.y0 + 0.5, room.y1 - width - 0.5))
        gap = float(rng.uniform(0.5, 0.8))
        box = (x, y, x + length, y + width)
        if not _clear_for(cv, box, gap, keep):
            continue
        if rng.random() < 0.5:
            cv.rect(*box, _WALL)
        else:
            _legs(cv, *box, leg=0.05)
        keep.append((x - gap, y - gap, x + length + gap, y + width + gap))
        # chairs beside it (boxes or legs), 0.5-0.8 m from other pieces
        for _ in range(int(rng.integers(0, 3))):
            cs = 0.45
            cx = float(rng.uniform(x, x + length - cs))
            cy = y - 0.15 - cs if rng.random() < 0.5 else y + width + 0.15
            chair = (cx, cy, cx + cs, cy + cs)
            inner = cv.free_rect(*chair)
            if inner.size and (inner == _FREE).all():
                if rng.random() < 0.5:
                    cv.rect(*chair, _WALL)
                else:
                    _legs(cv, *chair, leg=0.04)
        n -= 1


def _corridor_clutter(rng: np.random.Generator, cv: _Canvas, corridors, doors) -> None:
    """Bins and plants against the corridor walls, leaving the corridor passable and the
    zones in front of ``doors`` clear."""
    for x0, y0, x1, y1 in corridors:
        length = max(x1 - x0, y1 - y0)
        for _ in range(int(length // 6)):
            s = float(rng.uniform(0.3, 0.45))
            if x1 - x0 >= y1 - y0:
                x = float(rng.uniform(x0 + 1.0, x1 - 1.0 - s))
                y = y0 if rng.random() < 0.5 else y1 - s
            else:
                y = float(rng.uniform(y0 + 1.0, y1 - 1.0 - s))
                x = x0 if rng.random() < 0.5 else x1 - s
            box = (x, y, x + s, y + s)
            if _clear_for(cv, box, 0.0, doors):
                cv.rect(*box, _WALL)


def _artefacts(rng: np.random.Generator, cv: _Canvas, doors) -> None:
    """Ragged wall edges, free specks in walls, 1-pixel ray leaks, unknown islands (none in
    the zones ``doors`` (x0, y0, x1, y1): a doorway a map never saw would be a wall)."""
    img = cv.img
    door_mask = np.zeros(img.shape, bool)
    for x0, y0, x1, y1 in doors:
        door_mask[
            max(cv.px(y0 - 0.3), 0) : max(cv.px(y1 + 0.3), 0),
            max(cv.px(x0 - 0.3), 0) : max(cv.px(x1 + 0.3), 0),
        ] = True
    free = img == _FREE
    wall = img == _WALL
    k3 = np.ones((3, 3), np.uint8)
    edge = wall & (cv2.dilate(free.astype(np.uint8), k3) > 0)  # wall pixels touching free
    ys, xs = np.nonzero(edge)
    flip = rng.random(len(ys)) < 0.04
    img[ys[flip], xs[flip]] = _FREE  # bites out of wall faces
    fe = free & (cv2.dilate(wall.astype(np.uint8), k3) > 0)  # free pixels touching a wall
    ys, xs = np.nonzero(fe)
    bump = rng.random(len(ys)) < 0.02
    img[ys[bump], xs[bump]] = _WALL  # bumps on wall faces
    # free specks inside thick walls (not touching free space)
    inner = wall & (cv2.erode(wall.astype(np.uint8), k3) > 0)
    ys, xs = np.nonzero(inner)
    speck = rng.random(len(ys)) < 0.003
    img[ys[speck], xs[speck]] = _FREE
    # ray leaks: 1-pixel free lines from the free space through a wall
    fy, fx = np.nonzero(edge)
    for _ in range(int(len(fy) * 0.004)):
        k = int(rng.integers(len(fy)))
        ang = float(rng.uniform(-math.pi, math.pi))
        n = int(rng.uniform(6, 40))
        y, x = float(fy[k]), float(fx[k])
        for _ in range(n):
            iy, ix = int(round(y)), int(round(x))
            if not (0 <= iy < img.shape[0] and 0 <= ix < img.shape[1]):
                break
            if img[iy, ix] == _UNKNOWN and rng.random() < 0.3:
                break
            img[iy, ix] = _FREE
            y += math.sin(ang)
            x += math.cos(ang)
    # unknown islands in the free space (what a SLAM run never saw)
    free = img == _FREE
    fy, fx = np.nonzero(free)
    wanted = int(free.sum() * 2e-5) + 1
    for _ in range(20 * wanted):
        if wanted == 0:
            break
        k = int(rng.integers(len(fy)))
        if door_mask[fy[k], fx[k]]:
            continue
        wanted -= 1
        r = float(rng.uniform(2.0, 6.0))
        cv2.ellipse(
            img,
            (int(fx[k]), int(fy[k])),
            (int(r), int(r * rng.uniform(0.5, 1.0))),
            float(rng.uniform(0, 180)),
            0,
            360,
            _UNKNOWN,
            -1,
        )


def _start(rng: np.random.Generator, cv: _Canvas, corridors) -> Pose2D:
    """A free pixel in a corridor with 1.6 m of free space ahead along it."""
    free = (cv.img == _FREE).astype(np.uint8)
    dist = exact_distance_cells(free) * RESOLUTION_M
    order = rng.permutation(len(corridors))
    for k in order:
        x0, y0, x1, y1 = corridors[int(k)]
        horizontal = x1 - x0 >= y1 - y0
        if max(x1 - x0, y1 - y0) < 3.5:
            continue
        for _ in range(60):
            if horizontal:
                x, y = float(rng.uniform(x0 + 0.5, x1 - 2.5)), (y0 + y1) / 2
                heading = 0.0
            else:
                x, y = (x0 + x1) / 2, float(rng.uniform(y0 + 0.5, y1 - 2.5))
                heading = math.pi / 2
            ok = True
            for d in np.arange(0.0, 1.61, 0.1):
                px = cv.px(x + d * math.cos(heading))
                py = cv.px(y + d * math.sin(heading))
                if not (0 <= py < dist.shape[0] and 0 <= px < dist.shape[1]) or dist[py, px] < 0.45:
                    ok = False
                    break
            if ok:
                return Pose2D(x, y, heading)
    raise RuntimeError("no start pose found")  # pragma: no cover - every layout has corridors


def building_raster(
    seed: int, *, width_m: float | None = None, height_m: float | None = None
) -> BuildingRaster:
    """The floor of seed ``seed`` as pixels (module docstring); ``width_m``/``height_m`` fix
    its outline (otherwise drawn: 15-40 m by 10-28 m, 220-1000 m^2 of outline)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    rng = np.random.default_rng([int(seed), 7])
    for _ in range(100):
        w = _snap(float(width_m if width_m is not None else rng.uniform(15.0, 40.0)))
        h = _snap(float(height_m if height_m is not None else rng.uniform(10.0, min(28.0, w))))
        if width_m is not None or height_m is not None or 220.0 <= w * h <= 1000.0:
            break
    cv = _Canvas(w, h)
    rooms, corridors = _layout(rng, cv, w, h)
    for r in rooms:
        _furnish(rng, cv, r)
    doors = [z for r in rooms for z in r.doors]
    _corridor_clutter(rng, cv, corridors, doors)
    start = _start(rng, cv, corridors)
    # the start and the 1.6 m the look-around drives stay clear of unknown islands
    ahead = (
        start.x_m + 1.6 * math.cos(start.heading_rad),
        start.y_m + 1.6 * math.sin(start.heading_rad),
    )
    start_zone = (
        min(start.x_m, ahead[0]) - 0.6,
        min(start.y_m, ahead[1]) - 0.6,
        max(start.x_m, ahead[0]) + 0.6,
        max(start.y_m, ahead[1]) + 0.6,
    )
    _artefacts(rng, cv, [*doors, start_zone])
    cells = cv.img
    frame = GridFrame(cells.shape[0], cells.shape[1], RESOLUTION_M, -cv.margin, -cv.margin)
    free_m2 = float((cells == _FREE).sum()) * RESOLUTION_M**2
    name = f"gen-building-{seed}"
    desc = f"Procedural building, seed {seed}: {w:.1f} m x {h:.1f} m, {len(rooms)} rooms, {free_m2:.0f} m^2 free"
    return BuildingRaster(cells, frame, start, name, desc, tuple(cv.doors))


def generate_building(
    seed: int, *, width_m: float | None = None, height_m: float | None = None
) -> World:
    """The building of seed ``seed`` as a world (module docstring), without reflectors."""
    b = building_raster(seed, width_m=width_m, height_m=height_m)
    world = world_from_solid(b.cells != _FREE, b.frame, b.start, b.name, b.description)
    return dataclasses.replace(world, source=f"generated:building:{seed}")


def save_building(
    building: BuildingRaster,
    path_stem: str | Path,
    reflectors_xy: list[tuple[float, float]] | None = None,
) -> tuple[Path, Path]:
    """Write ``building`` as a ROS map_server map, ``STEM.pgm`` + ``STEM.yaml``, with its name
    and start pose (and ``reflectors_xy``, world frame, metres, if given) in the ``reflex:``
    block, so :func:`~reflex_gym.world.load.load_world` reads it back as the same world."""
    grid = OccupancyGrid(
        building.frame.width_cells,
        building.frame.height_cells,
        building.frame.resolution_m,
        building.frame.origin_x_m,
        building.frame.origin_y_m,
    )
    grid.cells[:] = np.choose(building.cells, [FREE, OCCUPIED, UNKNOWN]).astype(np.uint8)
    extra: dict = {
        "name": building.name,
        # exact: the world read back starts where the generated one does
        "start": {
            "x_m": float(building.start.x_m),
            "y_m": float(building.start.y_m),
            **heading_entry(building.start.heading_rad),
        },
    }
    if reflectors_xy is not None:
        extra["reflectors"] = [[float(x), float(y)] for x, y in reflectors_xy]
    return save_map_server(grid, path_stem, extra)
