"""Clearance: how far each cell of a map is from anything the robot may not touch.

Passable cells are the FREE ones, plus the UNKNOWN specks inside free space that diverging
beams leave far from the scanner: an UNKNOWN cell between two FREE cells on opposite sides of
it (left and right, or above and below), a gap one cell wide (:func:`speck_cells`); OCCUPIED
cells never are. (A 3 x 3 closing of the free cells, the rule before, also fills gaps two
cells wide, and with them the unseen tip of a wall band two cells thick seen from its sides:
the end of a door's jamb, which the robot then backed into.) The clearance of a cell is the
distance from its centre to the nearest cell that is not passable, metres (centre-to-centre
distance minus half a cell). The robot's centre may stand where the clearance is at least
the robot's radius plus a margin: the known free space inflated by the robot.
"""

from __future__ import annotations

import math
import sys

import numba
import numpy as np

from reflex_gym.mapping.distance import exact_distance_cells
from reflex_gym.mapping.occupancy import FREE, UNKNOWN, OccupancyGrid, known_window

__all__ = [
    "CLEARANCE_CAP_M",
    "ClearanceCache",
    "ObservedMap",
    "clearance_from_cells",
    "clearance_map",
    "fill_specks",
    "passable_distance_cells",
    "speck_cells",
    "with_free_disk",
]


def clearance_map(grid: OccupancyGrid) -> np.ndarray:
    """(H, W) float32: distance (m) from each cell centre to the nearest non-passable cell.

    Passable: FREE cells, and UNKNOWN specks inside free space (:func:`speck_cells`: the
    unseen gaps one cell wide that diverging beams leave far from the scanner); OCCUPIED
    cells never. Computed on the known part of the map; elsewhere 0.
    """
    return clearance_from_cells(grid.cells, grid.resolution_m, grid.known_window(margin_cells=3))


def passable_distance_cells(cells: np.ndarray, specks_filled: bool = False) -> np.ndarray | None:
    """(H, W) float32: distance in cells, centre to centre, from each cell to the nearest
    non-passable one (:func:`clearance_map`'s rule); ``None`` when no cell is free. The
    clearance in metres is ``(d - 0.5) * resolution``. ``specks_filled``: the map's specks
    are filled already (:func:`fill_specks`), so its FREE cells are the passable ones."""
    free = (cells == FREE).view(np.uint8)
    if not free.any():
        return None
    passable = free if specks_filled else _passable_kernel(cells)
    return exact_distance_cells(passable)


def speck_cells(cells: np.ndarray) -> np.ndarray:
    """(H, W) bool: the UNKNOWN cells of a map in the three values that lie between two FREE
    cells on opposite sides (left and right, or above and below): the unseen specks and
    one-cell streaks that diverging beams leave between their lines far from the scanner
    (a streak along a diagonal has free cells above and below each of its cells). Not
    across a diagonal: the corner cell at the end of an unseen wall band two cells thick
    has free cells at the two ends of a diagonal. Cells outside the array count as not
    free. One pass over the map as given (a cell filled does not count as free for its
    neighbours)."""
    return _passable_kernel(np.ascontiguousarray(cells, dtype=np.uint8)) > (cells == FREE)


@numba.njit(cache=True, nogil=True)
def _passable_kernel(cells: np.ndarray) -> np.ndarray:
    """(H, W) uint8: 1 on the FREE cells and the specks (:func:`speck_cells`), 0 elsewhere,
    in one pass."""
    h, w = cells.shape
    out = np.zeros((h, w), np.uint8)
    for y in range(h):
        for x in range(w):
            v = cells[y, x]
            if v == 255:
                out[y, x] = 1
            elif v == 128 and 0 < y < h - 1 and 0 < x < w - 1:
                if (cells[y, x - 1] == 255 and cells[y, x + 1] == 255) or (
                    cells[y - 1, x] == 255 and cells[y + 1, x] == 255
                ):
                    out[y, x] = 1
    return out


def clearance_from_cells(
    cells: np.ndarray,
    resolution_m: float,
    window: tuple[slice, slice] | None = None,
    specks_filled: bool = False,
) -> np.ndarray:
    """:func:`clearance_map` of a bare (H, W) uint8 map in the three values (0 / 128 / 255).
    ``window`` limits the work to the known part (:func:`known_window`, computed when not
    given); ``specks_filled``: the map's specks are filled already (:func:`fill_specks`,
    the same clearances)."""
    rows, cols = known_window(cells, 3) if window is None else window
    sub = cells[rows, cols]
    dist = passable_distance_cells(sub, specks_filled=specks_filled)
    if dist is None:
        return np.zeros(cells.shape, dtype=np.float32)
    # centre-to-centre distance minus half a cell, in metres (in place: these are big arrays)
    dist -= 0.5
    np.maximum(dist, 0.0, out=dist)
    dist *= resolution_m
    if sub.shape == cells.shape:
        return dist
    out = np.zeros(cells.shape, dtype=np.float32)
    out[rows, cols] = dist
    return out


def with_free_disk(
    ok: np.ndarray, cells: np.ndarray, centre: tuple[int, int], radius_cells: int
) -> np.ndarray:
    """A copy of the mask ``ok`` with the FREE cells of ``cells`` within ``radius_cells`` of
    ``centre`` (``(iy, ix)``) allowed: where the robot stands it may start, even closer to a
    wall than the margins (after a collision, say)."""
    out = ok.copy()
    cy, cx = centre
    y0, y1 = max(cy - radius_cells, 0), min(cy + radius_cells + 1, out.shape[0])
    x0, x1 = max(cx - radius_cells, 0), min(cx + radius_cells + 1, out.shape[1])
    if y0 >= y1 or x0 >= x1:
        return out
    yy, xx = np.mgrid[y0:y1, x0:x1]
    disk = (yy - cy) ** 2 + (xx - cx) ** 2 <= radius_cells * radius_cells
    out[y0:y1, x0:x1] |= disk & (cells[y0:y1, x0:x1] == FREE)
    return out


def fill_specks(cells: np.ndarray) -> np.ndarray:
    """A copy of ``cells`` with the unseen specks inside free space made free
    (:func:`speck_cells`: the rule :func:`clearance_map` applies)."""
    out = np.array(cells, dtype=np.uint8)
    out[_passable_kernel(out).view(np.bool_)] = FREE
    return out


#: the largest clearance a :class:`ClearanceCache` reports, metres: what the robot system
#: compares clearances with stays below it (0.45 m to turn, at most 0.73 m for the strip of
#: the longest leg, 8 m, with its drift allowance), and capping it bounds how far a changed
#: cell can change the map (the cache recomputes only that far round the change)
CLEARANCE_CAP_M = 1.0

#: ``sys.getrefcount`` of a cache's array that only the cache holds (its attribute and the
#: call's argument): a partial update may then write into it
_SOLE_REFERENCES = 2


class ClearanceCache:
    """:func:`clearance_map` of a grid, capped at ``cap_m``, kept up to date as the grid
    changes: after an update it recomputes only the cells within ``cap_m`` of the cells
    that changed (:meth:`OccupancyGrid.changed_since`), from the map within ``2 cap_m`` of
    them, which gives exactly the capped values of a full recomputation (every obstacle
    nearer than ``cap_m`` to a recomputed cell lies in that window). A full recomputation
    when the change is not known or the window would cover most of the known map. A partial
    update writes into the array it returned last time when nothing else holds that array
    (or a view of it) any more, and into a copy otherwise: a map a caller kept stays as it
    was (copying a 40 m map's clearance for every scan mapped cost a third of a fast step).

    Args:
        grid: the map (its cells and version are read at each call).
        cap_m: the largest clearance reported, metres.
    """

    def __init__(self, grid: OccupancyGrid, cap_m: float = CLEARANCE_CAP_M) -> None:
        if not (math.isfinite(cap_m) and cap_m > 0):
            raise ValueError(f"cap_m must be > 0, got {cap_m!r}")
        self.grid = grid
        self.cap_m = float(cap_m)
        self._version: int | None = None
        self._clearance: np.ndarray | None = None
        #: the known window of the last full recomputation
        self._window: tuple[slice, slice] | None = None
        #: full and partial recomputations so far, and the partial ones written into the
        #: array in place (no one else held it)
        self.full_updates = 0
        self.partial_updates = 0
        self.in_place_updates = 0

    def __call__(self) -> np.ndarray:
        """The capped clearance map (H, W) float32, metres; do not modify it."""
        grid = self.grid
        if self._clearance is not None and self._version == grid.version:
            return self._clearance
        box = None
        if self._clearance is not None and self._version is not None:
            box = grid.changed_since(self._version)
        if box is None or not self._partial(box):
            self._full()
        self._version = grid.version
        return self._clearance

    def _full(self) -> None:
        """Recompute the known window. Outside it every cell is unknown, so 0: the array
        returned last time is written into, the window only, when nothing else holds it
        and the window has not moved off what it covered (known cells stay known, so it
        only grows); a new array otherwise (filling and capping a 40 m map's 1568 x 1568
        cells cost more than the distance transform of a small world's window)."""
        grid = self.grid
        rows, cols = grid.known_window(margin_cells=3)
        sub = self._capped(rows, cols)
        old, was = self._clearance, self._window
        reuse = (
            old is not None
            and was is not None
            and old.shape == grid.cells.shape
            and rows.start <= was[0].start
            and rows.stop >= was[0].stop
            and cols.start <= was[1].start
            and cols.stop >= was[1].stop
            and sys.getrefcount(old) <= _SOLE_REFERENCES + 1  # (+1: the local name)
        )
        out = old if reuse else np.zeros(grid.cells.shape, dtype=np.float32)
        out[rows, cols] = sub
        self._clearance = out
        self._window = (rows, cols)
        self.full_updates += 1

    def _capped(self, rows: slice, cols: slice) -> np.ndarray:
        """:func:`clearance_from_cells` of the grid's cells in ``rows`` x ``cols`` alone,
        capped at :attr:`cap_m` (a new array)."""
        grid = self.grid
        sub = clearance_from_cells(grid.cells[rows, cols], grid.resolution_m, (slice(None),) * 2)
        np.minimum(sub, self.cap_m, out=sub)
        return sub

    def narrowed_box(self) -> tuple[int, int, int, int] | None:
        """Where the grid's passable space may have shrunk since the clearance map was last
        computed: ``(row min, row max, col min, col max)`` of the cells that became OCCUPIED
        since (:meth:`OccupancyGrid.occupied_since`), widened by 2 cells (a speck depends on
        the cells next to it), or the whole grid when that is not known; ``None`` when nothing
        can have shrunk. The other changes turn cells FREE, which can only widen the
        passable space (more free cells never unmake a speck): away from the box every
        clearance of the map last returned is still at most the grid's, so whatever kept
        its distance there on that map still does."""
        grid = self.grid
        h, w = grid.cells.shape
        if self._clearance is None or self._version is None:
            return (0, h - 1, 0, w - 1)
        if grid.version == self._version:
            return None
        box = grid.occupied_since(self._version)
        if box is None:
            return (0, h - 1, 0, w - 1)
        if box[0] > box[1]:
            return None
        return (
            max(box[0] - 2, 0),
            min(box[1] + 2, h - 1),
            max(box[2] - 2, 0),
            min(box[3] + 2, w - 1),
        )

    def _partial(self, box: tuple[int, int, int, int]) -> bool:
        """Recompute round the changed cells in ``box``; False when a full one is cheaper."""
        grid = self.grid
        h, w = grid.cells.shape
        cap_cells = int(math.ceil(self.cap_m / grid.resolution_m)) + 1
        # the passable mask of a cell depends on the cells next to it (the specks); 2 kept
        r0, r1, c0, c1 = box[0] - 2, box[1] + 2, box[2] - 2, box[3] + 2
        # cells whose capped clearance may change, and the map that decides them (+2 more
        # for the specks at the window's edge)
        out_r = slice(max(r0 - cap_cells, 0), min(r1 + cap_cells + 1, h))
        out_c = slice(max(c0 - cap_cells, 0), min(c1 + cap_cells + 1, w))
        pad = 2 * cap_cells + 2
        win_r = slice(max(r0 - pad, 0), min(r1 + pad + 1, h))
        win_c = slice(max(c0 - pad, 0), min(c1 + pad + 1, w))
        known_rows, known_cols = self._window  # set by the full recomputation before
        known_cells = (known_rows.stop - known_rows.start) * (known_cols.stop - known_cols.start)
        if (win_r.stop - win_r.start) * (win_c.stop - win_c.start) > 0.8 * known_cells:
            return False  # about as much work as the whole known window
        sub = self._capped(win_r, win_c)
        # in place when nothing else holds the array (or a view of it); else a new array,
        # so a caller that kept the previous map still has it as it was
        if sys.getrefcount(self._clearance) > _SOLE_REFERENCES:
            self._clearance = self._clearance.copy()
        else:
            self.in_place_updates += 1
        self._clearance[out_r, out_c] = sub[
            out_r.start - win_r.start : out_r.stop - win_r.start,
            out_c.start - win_c.start : out_c.stop - win_c.start,
        ]
        self.partial_updates += 1
        return True


class ObservedMap:
    """What a planner derives from maps that come whole, one after another, as an agent's
    observations do, kept from one map to the next: each call's map is compared with the
    last (:meth:`OccupancyGrid.assign`, 8 cells at a time), and only what the cells that
    differ can change is computed again. A full computation for the first map, or one of
    another shape or cell size.

    * :meth:`clearance`: the capped clearance (:class:`ClearanceCache`, within ``cap_m``
      of the changes): the capped :func:`clearance_map` of each map whatever changed (to
      the last bit of a float32: a window's distance transform may round it otherwise);
      what the planners compare clearances with stays below the cap
      (:data:`CLEARANCE_CAP_M`), so they answer as with the uncapped map.
    * :meth:`filled`: :func:`fill_specks` of the map (within 2 cells of the changes).
    * :meth:`known_window`: :func:`~reflex_gym.mapping.occupancy.known_window` (the box of
      the known cells grows by the changes; found afresh when a cell became unknown).

    It holds the last map, its filled copy and its clearance: 6 bytes a cell (15 MB for the
    1568 x 1568 cells of a 40 m floor's map at 5 cm).

    Args:
        cap_m: the largest clearance reported, metres.
    """

    def __init__(self, cap_m: float = CLEARANCE_CAP_M) -> None:
        if not (math.isfinite(cap_m) and cap_m > 0):
            raise ValueError(f"cap_m must be > 0, got {cap_m!r}")
        self.cap_m = float(cap_m)
        self._grid: OccupancyGrid | None = None
        self._cache: ClearanceCache | None = None
        self._filled: np.ndarray | None = None
        #: the box of the known cells (row min, row max, col min, col max), or None
        self._known: tuple[int, int, int, int] | None = None
        #: how many cells the last :meth:`update` saw FREE that were UNKNOWN on the map
        #: before (on the first map, or one of another shape: its FREE cells)
        self.newly_free = 0

    def update(self, cells: np.ndarray, resolution_m: float) -> None:
        """Follow the map to ``cells`` ((H, W) uint8, the three values), cells of
        ``resolution_m`` metres."""
        cells = np.asarray(cells)
        grid = self._grid
        if grid is None or grid.cells.shape != cells.shape or grid.resolution_m != resolution_m:
            h, w = cells.shape
            grid = self._grid = OccupancyGrid(w, h, resolution_m)
            self._cache = ClearanceCache(grid, self.cap_m)
            grid.assign(cells)
            self._filled = fill_specks(grid.cells)
            self._known = _known_box(grid.cells)
            self.newly_free = int(np.count_nonzero(grid.cells == FREE))
            return
        changes = grid.assign(cells)
        if changes is None:
            self.newly_free = 0
            return
        self.newly_free = changes.newly_free
        h, w = cells.shape
        r0, r1, c0, c1 = changes.changed
        # the specks: a cell's depends on the cells next to it, so computed on the changed
        # box and 4 cells more, kept within 2
        win = (slice(max(r0 - 4, 0), min(r1 + 5, h)), slice(max(c0 - 4, 0), min(c1 + 5, w)))
        out = (slice(max(r0 - 2, 0), min(r1 + 3, h)), slice(max(c0 - 2, 0), min(c1 + 3, w)))
        sub = fill_specks(grid.cells[win])
        assert self._filled is not None
        self._filled[out] = sub[
            out[0].start - win[0].start : out[0].stop - win[0].start,
            out[1].start - win[1].start : out[1].stop - win[1].start,
        ]
        u = changes.unknown
        if u[0] <= u[1]:  # a known cell became unknown: the box may shrink
            self._known = _known_box(grid.cells)
        elif self._known is None:
            self._known = (r0, r1, c0, c1)  # every changed cell is known now
        else:
            k = self._known
            self._known = (min(k[0], r0), max(k[1], r1), min(k[2], c0), max(k[3], c1))

    def clearance(self) -> np.ndarray:
        """(H, W) float32: the capped clearance of the last map, metres; do not modify it
        (the next update may write into it when nothing else holds it)."""
        if self._cache is None:
            raise RuntimeError("call update() first")
        return self._cache()

    def filled(self) -> np.ndarray:
        """(H, W) uint8: the last map with its specks filled (:func:`fill_specks`); do not
        modify it (the next update writes into it)."""
        if self._filled is None:
            raise RuntimeError("call update() first")
        return self._filled

    def known_window(self, margin_cells: int) -> tuple[slice, slice]:
        """:func:`~reflex_gym.mapping.occupancy.known_window` of the last map."""
        if self._grid is None:
            raise RuntimeError("call update() first")
        h, w = self._grid.cells.shape
        if self._known is None:
            return slice(0, h), slice(0, w)
        r0, r1, c0, c1 = self._known
        m = margin_cells
        return (
            slice(max(0, r0 - m), min(h, r1 + m + 1)),
            slice(max(0, c0 - m), min(w, c1 + m + 1)),
        )

    @property
    def updates(self) -> dict[str, int]:
        """How many full and partial clearance computations the maps so far took."""
        c = self._cache
        return {
            "full": c.full_updates if c else 0,
            "partial": c.partial_updates if c else 0,
        }


def _known_box(cells: np.ndarray) -> tuple[int, int, int, int] | None:
    """The box of the known cells of a map, or ``None`` when none is known."""
    rows, cols = known_window(cells, 0)
    if not (cells[rows, cols] != UNKNOWN).any():
        return None
    return rows.start, rows.stop - 1, cols.start, cols.stop - 1
