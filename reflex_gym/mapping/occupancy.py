"""The thesis's three-state occupancy grid map (thesis 3.5.1).

Cells hold one of three ``uint8`` values, the thesis's colours in grey levels: ``OCCUPIED = 0``
(black, obstacle), ``UNKNOWN = 128`` (grey, unsearched), ``FREE = 255`` (white, searched).
The default map is 800 x 800 cells of 5 cm (40 m x 40 m) with the map frame's origin, the
sensor pose of the first scan (docs/architecture.md, "Frames and units"), at its centre.

Indexing: ``cells[iy, ix]``, rows growing with y (map frame x right, y up on screen); the
grid's :class:`~reflex_gym.geometry.GridFrame` converts between metres and cells. Files (PNG,
map_server PGM/YAML) are read and written by :mod:`reflex_gym.mapping.map_files`.

Every beam's hit point is transformed to the map frame with the sensor pose (eqs.
3.11-3.13). Two update rules (``OccupancyGrid(rule=...)``):

* ``"thesis"`` (default): the cells of the Bresenham line from the sensor cell to the hit
  cell, hit cell excluded, become FREE; then every hit cell becomes OCCUPIED (so within one
  scan a neighbouring beam's free line never erases a hit). With ``sticky_occupied=True``
  (default) a FREE write never clears an OCCUPIED cell from an earlier scan: the world is
  static, and grazing beams (lines drawn from cell centre to cell centre cut the wall's
  face cells) would otherwise punch holes in walls that the occupied map check (85 % black
  along the boundary) needs closed. The price: a wall face on a cell edge puts about half
  of the 1 cm range noise's echoes into the free cell in front of it, and the marks stay,
  so walls grow a cell into the room and doors are mapped a cell narrower at each jamb.
* ``"evidence"``: each cell counts the beams that ended in it (hits) and the beams that
  crossed it (passes). A beam passes every cell its segment crosses (an exact grid
  traversal from the sensor's position) up to ``free_gap_m`` (half a cell) before its
  measured end, and hits the cell ``hit_depth_m`` (1 cm, the scanner's range noise) behind
  it. A cell is OCCUPIED while ``clear_ratio`` (2) times its hits are at least its passes
  (at least a third of the beams that reached it ended in it); UNKNOWN becomes FREE on the
  first pass. So the echoes that the range noise puts into the free cell in front of a wall
  (a sixth of them for a face on a cell edge) are outvoted by the beams that cross that
  cell, a stray echo in free space is cleared by the beams that cross its cell later, and
  a wall seen at grazing angles is not opened: its face cells are crossed only by the beams
  that overshoot by more than half a cell. Walls keep their thickness and doors their
  width; a surface's cell is mapped free only when at most 1 cm of it is solid (the thesis's
  rule is conservative by up to a cell there, which the planners' 5 cm margin has relied
  on: docs/architecture.md, "Mapping").

With either rule a beam with no return (``inf`` or beyond ``max_range_m``) clears its whole
segment up to ``max_range_m`` and marks nothing.
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numba
import numpy as np

from reflex_gym.geometry import GridFrame, Pose2D
from reflex_gym.scan import S300_ANGLES_RAD, S300_MAX_RANGE_M, Scan

__all__ = [
    "CLEAR_RATIO",
    "FREE",
    "HIT_DEPTH_M",
    "MAP_RULES",
    "MAX_GRID_CELLS",
    "OCCUPIED",
    "UNKNOWN",
    "CellChanges",
    "OccupancyGrid",
    "bresenham_cells",
    "grid_traversal_start",
    "known_window",
]

OCCUPIED = np.uint8(0)
UNKNOWN = np.uint8(128)
FREE = np.uint8(255)

#: the largest grid, cells per side (410 m at 5 cm: 67 MB of cells, plus the planners' arrays)
MAX_GRID_CELLS = 8192

#: the update rules (:class:`OccupancyGrid`'s ``rule``)
MAP_RULES = ("thesis", "evidence")
#: with the evidence rule, an OCCUPIED cell becomes FREE once the beams that crossed it
#: outnumber this many times those that ended in it (and a cell is marked OCCUPIED while its
#: hits times this are at least its passes): a cell is black while at least a third of the
#: beams that reached it ended in it
CLEAR_RATIO = 2.0
#: with the evidence rule, how far behind a beam's measured end its hit is taken, metres:
#: the S300's range noise (1 cm). A face on a cell edge then puts a sixth of its echoes into
#: the cell in front (against half without it), which the beams that cross that cell
#: outvote; and a surface's cell is mapped free only when at most this much of it is solid
HIT_DEPTH_M = 0.01

#: how many updates' changed-cell boxes a grid remembers (:meth:`OccupancyGrid.changed_since`)
_CHANGE_LOG_LENGTH = 256
_BIG = 1 << 62
#: an empty box of cells (row min, row max, col min, col max)
_NONE = (_BIG, -1, _BIG, -1)


@dataclasses.dataclass(frozen=True)
class CellChanges:
    """The boxes of the cells an :meth:`OccupancyGrid.assign` changed: ``(row min, row max,
    col min, col max)``, inclusive; an empty box (min > max) when none.

    Attributes:
        changed: every cell that differs.
        occupied: those that became OCCUPIED.
        unknown: those that became UNKNOWN.
        newly_free: how many cells were UNKNOWN and are FREE now (what the map has seen
            of free space since the last map, without the free cells that turned black).
    """

    changed: tuple[int, int, int, int]
    occupied: tuple[int, int, int, int]
    unknown: tuple[int, int, int, int]
    newly_free: int = 0


# what a FREE write turns each cell value into
_LUT_STICKY = np.full(256, 255, dtype=np.uint8)
_LUT_STICKY[0] = 0
_LUT_OVERWRITE = np.full(256, 255, dtype=np.uint8)
_S300_COS = np.cos(S300_ANGLES_RAD)
_S300_SIN = np.sin(S300_ANGLES_RAD)


def _beam_directions(angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if angles_rad is S300_ANGLES_RAD:
        return _S300_COS, _S300_SIN
    a = np.ascontiguousarray(angles_rad, dtype=np.float64)
    return np.cos(a), np.sin(a)


@numba.njit(cache=True, nogil=True)
def _assign_kernel(cells: np.ndarray, new: np.ndarray, box: np.ndarray) -> int:
    """Copy ``new`` into ``cells`` ((H, W) uint8, both C-contiguous), widening ``box``
    (changed rows min/max, columns min/max, then the same for the cells that became
    OCCUPIED and for those that became UNKNOWN) to hold the cells that differ, and counting
    in ``box[12]`` those that went from UNKNOWN to FREE; returns how many differed. Compared 8 cells at a
    time (a 40 m map is 2.5 M cells, and most do not change between observations)."""
    h, w = cells.shape
    flat = cells.reshape(-1)
    other = new.reshape(-1)
    n = h * w
    n_words = n // 8
    words = flat[: n_words * 8].view(np.uint64)
    other_words = other[: n_words * 8].view(np.uint64)
    changed = 0
    for i in range(n_words):
        if words[i] != other_words[i]:
            for j in range(8 * i, 8 * i + 8):
                changed += _assign_cell(flat, other, j, w, box)
    for j in range(n_words * 8, n):
        changed += _assign_cell(flat, other, j, w, box)
    return changed


@numba.njit(cache=True, nogil=True, inline="always")
def _assign_cell(flat: np.ndarray, other: np.ndarray, j: int, w: int, box: np.ndarray) -> int:
    """:func:`_assign_kernel` for the flat cell ``j``: 1 when it changed."""
    v = other[j]
    if v == flat[j]:
        return 0
    if v == 255 and flat[j] == 128:  # seen free for the first time
        box[12] += 1
    flat[j] = v
    y = j // w
    x = j - y * w
    _widen(box, y, x)
    if v == 0:  # OCCUPIED
        _widen(box[4:], y, x)
    elif v == 128:  # UNKNOWN again
        _widen(box[8:], y, x)
    return 1


@numba.njit(cache=True, nogil=True, inline="always")
def _line_free(
    cells: np.ndarray,
    lut: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
    include_end: bool,
    box: np.ndarray,
) -> int:
    """Bresenham from (x0, y0) to (x1, y1), major axis stepping; cells become lut[cell].
    Returns how many cells changed and widens ``box`` (row min, row max, col min, col max)
    to hold them."""
    h, w = cells.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    n = max(dx, dy) + (1 if include_end else 0)
    inside = 0 <= x0 < w and 0 <= y0 < h and 0 <= x1 < w and 0 <= y1 < h
    x = x0
    y = y0
    changed = 0
    if dx >= dy:
        err = 2 * dy - dx
        for _ in range(n):
            if inside or (0 <= x < w and 0 <= y < h):
                v = cells[y, x]
                nv = lut[v]
                if nv != v:
                    cells[y, x] = nv
                    changed += 1
                    _widen(box, y, x)
            if err > 0:
                y += sy
                err -= 2 * dx
            err += 2 * dy
            x += sx
    else:
        err = 2 * dx - dy
        for _ in range(n):
            if inside or (0 <= x < w and 0 <= y < h):
                v = cells[y, x]
                nv = lut[v]
                if nv != v:
                    cells[y, x] = nv
                    changed += 1
                    _widen(box, y, x)
            if err > 0:
                x += sx
                err -= 2 * dy
            err += 2 * dx
            y += sy
    return changed


@numba.njit(cache=True, nogil=True, inline="always")
def _widen(box: np.ndarray, y: int, x: int) -> None:
    if y < box[0]:
        box[0] = y
    if y > box[1]:
        box[1] = y
    if x < box[2]:
        box[2] = x
    if x > box[3]:
        box[3] = x


@numba.njit(cache=True, nogil=True)
def _update_kernel(
    cells: np.ndarray,
    ranges: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    sx: float,
    sy: float,
    heading: float,
    max_range: float,
    origin_x: float,
    origin_y: float,
    res: float,
    lut: np.ndarray,
    hit_ix: np.ndarray,
    hit_iy: np.ndarray,
    box: np.ndarray,
) -> int:
    """Integrate one scan (:meth:`OccupancyGrid.update_ranges`); returns how many cells
    changed, ``box[:4]`` widened to hold them, ``box[4:]`` to hold those that became
    OCCUPIED."""
    h, w = cells.shape
    inv = 1.0 / res
    c0 = int(math.floor((sx - origin_x) * inv))
    r0 = int(math.floor((sy - origin_y) * inv))
    ch = math.cos(heading)
    sh = math.sin(heading)
    n_hits = 0
    changed = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        hit = r <= max_range  # False for inf and NaN
        if not hit:
            r = max_range
        dx = ch * cos_a[k] - sh * sin_a[k]
        dy = sh * cos_a[k] + ch * sin_a[k]
        c1 = int(math.floor((sx + r * dx - origin_x) * inv))
        r1 = int(math.floor((sy + r * dy - origin_y) * inv))
        changed += _line_free(cells, lut, c0, r0, c1, r1, not hit, box)
        if hit:
            hit_ix[n_hits] = c1
            hit_iy[n_hits] = r1
            n_hits += 1
    for i in range(n_hits):
        if 0 <= hit_ix[i] < w and 0 <= hit_iy[i] < h and cells[hit_iy[i], hit_ix[i]] != 0:
            cells[hit_iy[i], hit_ix[i]] = 0
            changed += 1
            _widen(box, hit_iy[i], hit_ix[i])
            _widen(box[4:], hit_iy[i], hit_ix[i])
    return changed


@numba.njit(cache=True, nogil=True, inline="always")
def grid_traversal_start(ax: float, ay: float, bx: float, by: float) -> tuple:
    """Where a grid traversal of the segment (ax, ay) -> (bx, by) starts (coordinates in
    cells, cell (0, 0) spanning [0, 1) x [0, 1)): ``(x, y, x1, y1, sx, sy, t_x, t_y, t_dx,
    t_dy)``, the first and the last cell, the steps, the segment's parameter at the next
    column and row boundary, and between two of them (``inf`` along an axis it does not
    move on). Each step enters the next cell the segment crosses: along x while ``t_x <
    t_y`` (then ``t_x += t_dx``), else along y."""
    x = int(math.floor(ax))
    y = int(math.floor(ay))
    dx = bx - ax
    dy = by - ay
    if dx != 0.0:
        t_dx = abs(1.0 / dx)
        t_x = ((x + 1 - ax) if dx > 0 else (ax - x)) * t_dx
    else:
        t_dx = math.inf
        t_x = math.inf
    if dy != 0.0:
        t_dy = abs(1.0 / dy)
        t_y = ((y + 1 - ay) if dy > 0 else (ay - y)) * t_dy
    else:
        t_dy = math.inf
        t_y = math.inf
    sx = 1 if dx > 0 else -1
    sy = 1 if dy > 0 else -1
    return x, y, int(math.floor(bx)), int(math.floor(by)), sx, sy, t_x, t_y, t_dx, t_dy


@numba.njit(cache=True, nogil=True)
def _ray_pass(cells, passes, fx0, fy0, fx1, fy1, skip_x, skip_y, crossed, box) -> int:
    """Every cell the segment (fx0, fy0) -> (fx1, fy1) (in cells: the grid's column and row
    coordinates, cell (0, 0) spanning [0, 1) x [0, 1)) crosses, in order
    (:func:`grid_traversal_start`; a step never passes the last cell's column or row), its
    end's cell included, gets a pass, except cell ``(skip_y, skip_x)``. Returns how many
    cells changed."""
    h, w = cells.shape
    x, y, x1, y1, sx, sy, t_x, t_y, t_dx, t_dy = grid_traversal_start(fx0, fy0, fx1, fy1)
    changed = 0
    while True:
        last = x == x1 and y == y1
        if 0 <= x < w and 0 <= y < h and not (x == skip_x and y == skip_y):
            # one more pass; UNKNOWN becomes FREE; an OCCUPIED cell goes into ``crossed``
            # (its count in crossed[0, 0]) for the end of the scan, when its hits and passes
            # decide it (written out here: a call per cell cost 7 times the traversal)
            p = passes[y, x]
            if p < 65535:
                passes[y, x] = p + 1
            v = cells[y, x]
            if v == 0:
                n = crossed[0, 0]
                if n + 1 < crossed.shape[0]:
                    crossed[n + 1, 0] = y
                    crossed[n + 1, 1] = x
                    crossed[0, 0] = n + 1
            elif v != 255:
                cells[y, x] = 255
                changed += 1
                _widen(box, y, x)
        if last:
            break
        if y == y1 or (x != x1 and t_x < t_y):
            x += sx
            t_x += t_dx
        else:
            y += sy
            t_y += t_dy
    return changed


@numba.njit(cache=True, nogil=True)
def _update_evidence_kernel(
    cells: np.ndarray,
    hits: np.ndarray,
    passes: np.ndarray,
    ranges: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    sx: float,
    sy: float,
    heading: float,
    max_range: float,
    origin_x: float,
    origin_y: float,
    res: float,
    hit_depth: float,
    free_gap: float,
    clear_ratio: float,
    hit_ix: np.ndarray,
    hit_iy: np.ndarray,
    crossed: np.ndarray,
    box: np.ndarray,
) -> int:
    """Integrate one scan with the evidence rule (:class:`OccupancyGrid`, ``rule="evidence"``):
    the cells each beam crosses up to ``free_gap`` before its measured end get a pass (a
    no-return beam: all the way to ``max_range``), then the cell ``hit_depth`` behind its
    end a hit, and becomes OCCUPIED while ``clear_ratio`` times its hits are at least its
    passes. The OCCUPIED cells crossed are decided at the end, once the scan's hits are
    counted too, so a cell on the edge never flips and back within a scan (``crossed``: a
    (N + 1, 2) int64 buffer of them; past N cells, the rest are decided by the next scan
    that crosses them). Returns how many cells changed, ``box[:4]`` widened to hold them,
    ``box[4:]`` to hold those that became OCCUPIED."""
    h, w = cells.shape
    crossed[0, 0] = 0
    inv = 1.0 / res
    fx0 = (sx - origin_x) * inv
    fy0 = (sy - origin_y) * inv
    ch = math.cos(heading)
    sh = math.sin(heading)
    n_hits = 0
    changed = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        hit = r <= max_range  # False for inf and NaN
        dx = (ch * cos_a[k] - sh * sin_a[k]) * inv
        dy = (sh * cos_a[k] + ch * sin_a[k]) * inv
        if hit:
            # the hit a little behind the measured end, the free evidence up to half a cell
            # before it: an echo's noise rarely moves either into the cell beside a surface
            hx = int(math.floor(fx0 + (r + hit_depth) * dx))
            hy = int(math.floor(fy0 + (r + hit_depth) * dy))
            end = r - free_gap
        else:  # no return: passes all the way to max_range, no hit
            hx = -1
            hy = -1
            end = max_range
        if not hit or end > 0.0:
            changed += _ray_pass(
                cells, passes, fx0, fy0, fx0 + end * dx, fy0 + end * dy, hx, hy, crossed, box
            )
        if hit:
            hit_ix[n_hits] = hx
            hit_iy[n_hits] = hy
            n_hits += 1
    for i in range(n_hits):
        x = hit_ix[i]
        y = hit_iy[i]
        if not (0 <= x < w and 0 <= y < h):
            continue
        c = hits[y, x]
        if c < 65535:
            c += 1
            hits[y, x] = c
        if cells[y, x] != 0 and clear_ratio * c >= passes[y, x]:
            cells[y, x] = 0
            changed += 1
            _widen(box, y, x)
            _widen(box[4:], y, x)
    for i in range(1, crossed[0, 0] + 1):
        y = crossed[i, 0]
        x = crossed[i, 1]
        # a cell written OCCUPIED from outside counts as hit once
        if cells[y, x] == 0 and passes[y, x] > clear_ratio * max(int(hits[y, x]), 1):
            cells[y, x] = 255
            changed += 1
            _widen(box, y, x)
    return changed


def bresenham_cells(x0: int, y0: int, x1: int, y1: int) -> list[tuple[int, int]]:
    """Reference (pure Python) Bresenham line from ``(x0, y0)`` to ``(x1, y1)`` inclusive.

    Steps along the major axis; the minor coordinate steps when the error term is positive
    (the map update uses the same rule, so both yield the same cells).
    """
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx, sy = (1 if x1 >= x0 else -1), (1 if y1 >= y0 else -1)
    out = []
    x, y = x0, y0
    if dx >= dy:
        err = 2 * dy - dx
        for _ in range(dx + 1):
            out.append((x, y))
            if err > 0:
                y += sy
                err -= 2 * dx
            err += 2 * dy
            x += sx
    else:
        err = 2 * dx - dy
        for _ in range(dy + 1):
            out.append((x, y))
            if err > 0:
                x += sx
                err -= 2 * dy
            err += 2 * dx
            y += sy
    return out


def known_window(cells: np.ndarray, margin_cells: int = 20) -> tuple[slice, slice]:
    """``(rows, cols)`` slices around every known (non-UNKNOWN) cell of a (H, W) map in the
    three values, plus a margin; the whole array when nothing is known."""
    known = cells != UNKNOWN
    rows_any = np.flatnonzero(known.any(axis=1))
    if len(rows_any) == 0:
        return slice(0, cells.shape[0]), slice(0, cells.shape[1])
    cols_any = np.flatnonzero(known[rows_any[0] : rows_any[-1] + 1].any(axis=0))
    r0, r1, c0, c1 = rows_any[0], rows_any[-1], cols_any[0], cols_any[-1]
    return (
        slice(max(0, r0 - margin_cells), min(cells.shape[0], r1 + margin_cells + 1)),
        slice(max(0, c0 - margin_cells), min(cells.shape[1], c1 + margin_cells + 1)),
    )


@numba.njit(cache=True, nogil=True)
def _mark_rect_kernel(cells, ox, oy, res, cx, cy, c, s, hl, hw, clear_occupied=False):
    """UNKNOWN (and with ``clear_occupied`` OCCUPIED) -> FREE for cell centres in the
    rotated rectangle; the number changed."""
    h, w = cells.shape
    ex = abs(c) * hl + abs(s) * hw  # half extents of the bounding box
    ey = abs(s) * hl + abs(c) * hw
    c0 = max(int(math.floor((cx - ex - ox) / res)), 0)
    c1 = min(int(math.ceil((cx + ex - ox) / res)), w - 1)
    r0 = max(int(math.floor((cy - ey - oy) / res)), 0)
    r1 = min(int(math.ceil((cy + ey - oy) / res)), h - 1)
    n = 0
    for iy in range(r0, r1 + 1):
        py = oy + (iy + 0.5) * res - cy
        for ix in range(c0, c1 + 1):
            v = cells[iy, ix]
            if v == FREE or (v == OCCUPIED and not clear_occupied):
                continue
            px = ox + (ix + 0.5) * res - cx
            if abs(c * px + s * py) <= hl and abs(-s * px + c * py) <= hw:
                cells[iy, ix] = FREE
                n += 1
    return n


class OccupancyGrid:
    """A three-state occupancy grid in the map frame.

    Args:
        width_cells, height_cells: size in cells (default 800 x 800).
        resolution_m: cell size in metres (default 0.05).
        origin_x_m, origin_y_m: map-frame coordinates of the lower-left corner of cell (0, 0);
            default: the map frame's origin at the centre of the grid.
        rule: ``"thesis"`` (default) or ``"evidence"`` (module docstring).
        sticky_occupied: the thesis rule's: a FREE write never clears an OCCUPIED cell.
        hit_depth_m: the evidence rule's: how far behind a beam's measured end its hit is
            taken (default :data:`HIT_DEPTH_M`, 1 cm; the thesis's rule has 0).
        free_gap_m: the evidence rule's: how far before a beam's measured end the cells it
            crosses stop getting passes (default half a cell).
        clear_ratio: the evidence rule's: a cell is OCCUPIED while this many times its hits
            are at least its passes (``inf``: never cleared; 0: cleared by any pass).
    """

    def __init__(
        self,
        width_cells: int = 800,
        height_cells: int = 800,
        resolution_m: float = 0.05,
        origin_x_m: float | None = None,
        origin_y_m: float | None = None,
        sticky_occupied: bool = True,
        rule: str = "thesis",
        hit_depth_m: float | None = None,
        free_gap_m: float | None = None,
        clear_ratio: float = CLEAR_RATIO,
    ) -> None:
        if width_cells < 1 or height_cells < 1:
            raise ValueError("width_cells and height_cells must be >= 1")
        if not (resolution_m > 0 and math.isfinite(resolution_m)):
            raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
        self.resolution_m = float(resolution_m)
        self.origin_x_m = (
            -width_cells * resolution_m / 2 if origin_x_m is None else float(origin_x_m)
        )
        self.origin_y_m = (
            -height_cells * resolution_m / 2 if origin_y_m is None else float(origin_y_m)
        )
        if rule not in MAP_RULES:
            raise ValueError(f"rule must be one of {MAP_RULES}, got {rule!r}")
        self.rule = rule
        self.sticky_occupied = sticky_occupied
        if hit_depth_m is None:
            hit_depth_m = HIT_DEPTH_M if rule == "evidence" else 0.0
        if not (hit_depth_m >= 0 and math.isfinite(hit_depth_m)):
            raise ValueError(f"hit_depth_m must be >= 0, got {hit_depth_m}")
        if rule == "thesis" and hit_depth_m != 0.0:
            raise ValueError(
                f"hit_depth_m is the evidence rule's; the thesis's has 0, got {hit_depth_m}"
            )
        #: how much further along a beam than its range the hit cell is taken, metres
        self.hit_depth_m = float(hit_depth_m)
        if free_gap_m is None:
            free_gap_m = self.resolution_m / 2.0
        if not (free_gap_m >= 0 and math.isfinite(free_gap_m)):
            raise ValueError(f"free_gap_m must be >= 0, got {free_gap_m}")
        #: the evidence rule's: how far before a beam's measured end its passes end, metres
        self.free_gap_m = float(free_gap_m)
        if not (clear_ratio >= 0 and not math.isnan(clear_ratio)):
            raise ValueError(f"clear_ratio must be >= 0, got {clear_ratio}")
        self.clear_ratio = float(clear_ratio)
        #: where the cells lie in the map frame (the metres <-> cells conversion)
        self.frame = GridFrame(
            height_cells, width_cells, self.resolution_m, self.origin_x_m, self.origin_y_m
        )
        self.cells = np.full((height_cells, width_cells), UNKNOWN, dtype=np.uint8)
        #: (H, W) uint16: with the evidence rule, how many beams ended in each cell (hits)
        #: and crossed it (passes), saturating at 65535; None with the thesis rule
        self.hit_counts: np.ndarray | None = None
        self.pass_counts: np.ndarray | None = None
        if rule == "evidence":
            self.hit_counts = np.zeros((height_cells, width_cells), dtype=np.uint16)
            self.pass_counts = np.zeros((height_cells, width_cells), dtype=np.uint16)
        #: incremented by every update through this class that changes a cell (for caching
        #: what depends on the map)
        self.version = 0
        # (version, row min, row max, col min, col max) of the last updates' changed cells
        # and the box of those that became OCCUPIED
        self._changes: collections.deque[tuple] = collections.deque(maxlen=_CHANGE_LOG_LENGTH)
        self._hit_ix = np.empty(len(S300_ANGLES_RAD), dtype=np.int64)
        self._hit_iy = np.empty(len(S300_ANGLES_RAD), dtype=np.int64)
        # the evidence rule's OCCUPIED cells crossed by a scan, decided at its end (1 MB)
        self._crossed = np.zeros(((1 << 16) if rule == "evidence" else 1, 2), dtype=np.int64)

    # -- geometry --------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(height_cells, width_cells)``."""
        return self.cells.shape  # type: ignore[return-value]

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell holding map-frame point ``(x_m, y_m)``."""
        return self.frame.cell_of(x_m, y_m)

    def cell_centre(self, iy: int, ix: int) -> tuple[float, float]:
        """Map-frame ``(x_m, y_m)`` of the centre of cell ``(iy, ix)``."""
        return self.frame.centre_of(iy, ix)

    # -- update ----------------------------------------------------------------------------
    def update(
        self, scan: Scan, sensor_pose: Pose2D, max_range_m: float = S300_MAX_RANGE_M
    ) -> None:
        """Integrate one scan taken at ``sensor_pose`` (map frame)."""
        self.update_ranges(scan.ranges_m, scan.angles_rad, sensor_pose, max_range_m)

    def update_ranges(
        self,
        ranges_m: np.ndarray,
        angles_rad: np.ndarray,
        sensor_pose: Pose2D,
        max_range_m: float = S300_MAX_RANGE_M,
    ) -> None:
        """Integrate beams given as ranges (m, ``inf`` = no return) at sensor-frame angles."""
        ranges = np.ascontiguousarray(ranges_m, dtype=np.float64)
        if ranges.ndim != 1 or np.shape(angles_rad) != ranges.shape:
            raise ValueError("ranges_m and angles_rad must be 1-D arrays of one length")
        x, y, th = float(sensor_pose.x_m), float(sensor_pose.y_m), float(sensor_pose.heading_rad)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            raise ValueError(f"sensor pose must be finite, got {sensor_pose}")
        cos_a, sin_a = _beam_directions(angles_rad)
        if len(ranges) > len(self._hit_ix):
            self._hit_ix = np.empty(len(ranges), dtype=np.int64)
            self._hit_iy = np.empty(len(ranges), dtype=np.int64)
        box = np.array([_BIG, -1, _BIG, -1, _BIG, -1, _BIG, -1], dtype=np.int64)
        if self.rule == "evidence":
            changed = _update_evidence_kernel(
                self.cells,
                self.hit_counts,
                self.pass_counts,
                ranges,
                cos_a,
                sin_a,
                x,
                y,
                th,
                float(max_range_m),
                self.origin_x_m,
                self.origin_y_m,
                self.resolution_m,
                self.hit_depth_m,
                self.free_gap_m,
                self.clear_ratio,
                self._hit_ix,
                self._hit_iy,
                self._crossed,
                box,
            )
        else:
            changed = self._update_thesis(ranges, cos_a, sin_a, x, y, th, max_range_m, box)
        if changed:
            b = [int(v) for v in box]
            self._changed(b[0], b[1], b[2], b[3], occupied=(b[4], b[5], b[6], b[7]))

    def _update_thesis(self, ranges, cos_a, sin_a, x, y, th, max_range_m, box) -> int:
        """One scan with the thesis's rule (Bresenham lines, hits marked after them)."""
        return _update_kernel(
            self.cells,
            ranges,
            cos_a,
            sin_a,
            x,
            y,
            th,
            float(max_range_m),
            self.origin_x_m,
            self.origin_y_m,
            self.resolution_m,
            _LUT_STICKY if self.sticky_occupied else _LUT_OVERWRITE,
            self._hit_ix,
            self._hit_iy,
            box,
        )

    def _changed(
        self, r0: int, r1: int, c0: int, c1: int, occupied: tuple[int, int, int, int] = _NONE
    ) -> None:
        """A new version: the cells changed lie in rows ``r0..r1``, columns ``c0..c1``; those
        that became OCCUPIED in the box ``occupied`` (the same order; empty by default)."""
        self.version += 1
        self._changes.append((self.version, r0, r1, c0, c1, occupied))

    def changed_since(self, version: int) -> tuple[int, int, int, int] | None:
        """``(row min, row max, col min, col max)``, inclusive, holding every cell changed by
        the updates after ``version``; ``None`` when that is not known (too many updates
        since, or a change made outside this class's updates that bumped the version).
        Call only with ``version < self.version``."""
        return self._box_since(version, lambda entry: entry[1:5])

    def _box_since(self, version: int, box_of) -> tuple[int, int, int, int] | None:
        """The union of ``box_of(entry)`` over the change log's entries after ``version``
        (:meth:`changed_since`, :meth:`occupied_since`); ``None`` when a version after it
        has no entry."""
        if version >= self.version:
            raise ValueError(f"version {version} is not older than the grid's {self.version}")
        box = list(_NONE)
        wanted = version + 1
        for entry in self._changes:
            if entry[0] < wanted:
                continue
            if entry[0] != wanted:
                return None  # a version with no entry: changed some other way
            r0, r1, c0, c1 = box_of(entry)
            box = [min(box[0], r0), max(box[1], r1), min(box[2], c0), max(box[3], c1)]
            wanted += 1
        return tuple(box) if wanted == self.version + 1 else None  # type: ignore[return-value]

    def grow(self, pad_cells: int) -> None:
        """Add ``pad_cells`` UNKNOWN cells on every side. The map frame stays where it is: a
        known cell keeps its map-frame place (at the row and column ``pad_cells`` further
        on), and a frame at the grid's centre stays at its centre. The change log starts
        again (:meth:`changed_since` answers ``None`` for the versions before), so what
        follows the map (:class:`~reflex_gym.mapping.clearance.ClearanceCache`) computes
        it afresh."""
        if isinstance(pad_cells, bool) or not isinstance(pad_cells, (int, np.integer)):
            raise ValueError(f"pad_cells must be an integer, got {pad_cells!r}")
        h, w = self.cells.shape
        if pad_cells < 0 or max(h, w) + 2 * pad_cells > MAX_GRID_CELLS:
            raise ValueError(
                f"pad_cells must be >= 0 and keep the grid at most {MAX_GRID_CELLS} cells per "
                f"side; {pad_cells} on a {h} x {w} grid does not"
            )
        if pad_cells == 0:
            return
        p = int(pad_cells)
        cells = np.full((h + 2 * p, w + 2 * p), UNKNOWN, dtype=np.uint8)
        cells[p : p + h, p : p + w] = self.cells
        self.cells = cells
        for name in ("hit_counts", "pass_counts"):
            counts = getattr(self, name)
            if counts is not None:
                grown = np.zeros(cells.shape, dtype=np.uint16)
                grown[p : p + h, p : p + w] = counts
                setattr(self, name, grown)
        self.origin_x_m -= p * self.resolution_m
        self.origin_y_m -= p * self.resolution_m
        self.frame = GridFrame(
            h + 2 * p, w + 2 * p, self.resolution_m, self.origin_x_m, self.origin_y_m
        )
        self.version += 1
        self._changes.clear()

    def assign(self, cells: np.ndarray) -> CellChanges | None:
        """Make the grid's cells a copy of ``cells`` (the grid's shape, uint8 in the three
        values), recorded as one update: :meth:`changed_since` then holds the box of the
        cells that differ and :meth:`occupied_since` of those that became OCCUPIED, so what
        follows the map (:class:`~reflex_gym.mapping.clearance.ClearanceCache`) recomputes
        only there. For a map that comes whole each time, as an agent's observations do.
        Returns the boxes of the cells that changed, or ``None`` (and no new version) when
        none did."""
        cells = np.asarray(cells)
        if cells.shape != self.cells.shape or cells.dtype != np.uint8:
            raise ValueError(
                f"cells must be uint8 of the grid's shape {self.cells.shape}, got "
                f"{cells.dtype} {cells.shape}"
            )
        box = np.array([_BIG, -1, _BIG, -1] * 3 + [0], dtype=np.int64)
        if not _assign_kernel(self.cells, np.ascontiguousarray(cells), box):
            return None
        b = tuple(int(v) for v in box)
        self._changed(b[0], b[1], b[2], b[3], occupied=b[4:8])
        return CellChanges(b[0:4], b[4:8], b[8:12], b[12])  # type: ignore[arg-type]

    def occupied_since(self, version: int) -> tuple[int, int, int, int] | None:
        """``(row min, row max, col min, col max)``, inclusive, holding every cell that became
        OCCUPIED in the updates after ``version`` (an empty box, min > max, when none did);
        ``None`` when that is not known (as :meth:`changed_since`). Only such cells can
        narrow the free space: the other changes turn cells FREE."""
        return self._box_since(version, lambda entry: entry[5])

    def mark_free_rectangle(
        self,
        x_m: float,
        y_m: float,
        heading_rad: float,
        length_m: float,
        width_m: float,
        clear_occupied: bool = False,
    ) -> int:
        """Mark the UNKNOWN cells whose centres lie inside a rectangle (centre ``x_m, y_m`` and
        ``heading_rad`` in the map frame, ``length_m`` along the heading, ``width_m`` across)
        as FREE; OCCUPIED cells are kept unless ``clear_occupied``. Used for the robot's own
        footprint: where the robot stands is free, although its scanner cannot see behind
        itself, and nothing can stand where its body is. Returns cells changed."""
        vals = (x_m, y_m, heading_rad, length_m, width_m)
        if not all(math.isfinite(v) for v in vals) or length_m < 0 or width_m < 0:
            raise ValueError(f"rectangle must be finite with sizes >= 0, got {vals}")
        n = int(
            _mark_rect_kernel(
                self.cells,
                self.origin_x_m,
                self.origin_y_m,
                self.resolution_m,
                x_m,
                y_m,
                math.cos(heading_rad),
                math.sin(heading_rad),
                length_m / 2.0,
                width_m / 2.0,
                bool(clear_occupied),
            )
        )
        if n:
            # the rectangle's bounding box holds every changed cell
            self._changed(*self._rectangle_box(x_m, y_m, heading_rad, length_m, width_m))
        return n

    def _rectangle_box(
        self, x_m: float, y_m: float, heading_rad: float, length_m: float, width_m: float
    ) -> tuple[int, int, int, int]:
        """``(r0, r1, c0, c1)``: the grid's cells (inclusive, clipped to the grid; empty when
        ``r0 > r1`` or ``c0 > c1``) of the bounding box of a rectangle (centre, heading and
        sizes as :meth:`mark_free_rectangle` takes them)."""
        c, sn = math.cos(heading_rad), math.sin(heading_rad)
        hl, hw = length_m / 2.0, width_m / 2.0
        xs = [x_m + a * c - b * sn for a in (-hl, hl) for b in (-hw, hw)]
        ys = [y_m + a * sn + b * c for a in (-hl, hl) for b in (-hw, hw)]
        h, w = self.cells.shape
        r0, c0 = self.frame.cell_of(min(xs), min(ys))
        r1, c1 = self.frame.cell_of(max(xs), max(ys))
        return max(r0, 0), min(r1, h - 1), max(c0, 0), min(c1, w - 1)

    def mark_unknown_ring_occupied(
        self,
        x_m: float,
        y_m: float,
        heading_rad: float,
        length_m: float,
        width_m: float,
        ring_m: float,
    ) -> int:
        """Mark the UNKNOWN cells whose centres lie within ``ring_m`` outside a rectangle
        (centre ``x_m, y_m`` and ``heading_rad`` in the map frame, ``length_m`` along the
        heading, ``width_m`` across) as OCCUPIED. Used after a collision: something the
        scanner has not seen (behind it, in its blind quarter) touches the body, and the next
        plans must keep away from it. Returns cells changed."""
        vals = (x_m, y_m, heading_rad, length_m, width_m, ring_m)
        if not all(math.isfinite(v) for v in vals) or min(length_m, width_m, ring_m) < 0:
            raise ValueError(f"rectangle and ring must be finite with sizes >= 0, got {vals}")
        r0, r1, c0, c1 = self._rectangle_box(
            x_m, y_m, heading_rad, length_m + 2 * ring_m, width_m + 2 * ring_m
        )
        if r0 > r1 or c0 > c1:
            return 0
        iy, ix = np.mgrid[r0 : r1 + 1, c0 : c1 + 1]
        cx, cy = self.frame.centre_of(iy, ix)
        c, sn = math.cos(heading_rad), math.sin(heading_rad)
        along = np.abs((cx - x_m) * c + (cy - y_m) * sn)
        across = np.abs(-(cx - x_m) * sn + (cy - y_m) * c)
        near = (along <= length_m / 2 + ring_m) & (across <= width_m / 2 + ring_m)
        inside = (along < length_m / 2) & (across < width_m / 2)
        block = self.cells[r0 : r1 + 1, c0 : c1 + 1]
        hit = near & ~inside & (block == UNKNOWN)
        n = int(hit.sum())
        if n:
            block[hit] = OCCUPIED
            self._changed(r0, r1, c0, c1, occupied=(r0, r1, c0, c1))
        return n

    # -- statistics ------------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        """Number of cells per state."""
        return {
            "occupied": int((self.cells == OCCUPIED).sum()),
            "free": int((self.cells == FREE).sum()),
            "unknown": int((self.cells == UNKNOWN).sum()),
        }

    def copy(self) -> OccupancyGrid:
        """An independent copy."""
        other = OccupancyGrid.__new__(OccupancyGrid)
        other.__dict__.update(self.__dict__)
        other.cells = self.cells.copy()
        for name in ("hit_counts", "pass_counts"):
            counts = getattr(self, name)
            setattr(other, name, None if counts is None else counts.copy())
        other._hit_ix = self._hit_ix.copy()
        other._hit_iy = self._hit_iy.copy()
        other._crossed = np.zeros_like(self._crossed)
        other._changes = collections.deque(self._changes, maxlen=_CHANGE_LOG_LENGTH)
        return other

    def to_image(self) -> np.ndarray:
        """(H, W) uint8 grey image, top row = largest y (the thesis's colours)."""
        return np.ascontiguousarray(self.cells[::-1])

    def known_window(self, margin_cells: int = 20) -> tuple[slice, slice]:
        """``(rows, cols)`` slices around every known (non-UNKNOWN) cell, plus a margin."""
        return known_window(self.cells, margin_cells)
