"""Searches and line checks over a boolean mask of cells (``True`` = the robot may pass).

8-connected moves of cost 1 and sqrt 2, no corner cutting (a diagonal step needs both cells
beside it passable). :func:`ground_distance_cells` (Dijkstra from one cell to every cell) is
the agents' ground distance; the A* of :mod:`reflex_gym.motion.paths` uses the same search
with a goal. Cells are ``(iy, ix)``.
"""

from __future__ import annotations

import math
import threading

import numba
import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.robot import SpaceNeeds

__all__ = [
    "GroundDistanceSearch",
    "SearchWorkspace",
    "astar_path",
    "exact_strip_clear",
    "exact_strip_is_clear",
    "grid_search",
    "ground_distance_cells",
    "line_avoids",
    "segment_is_clear",
    "strip_is_clear",
    "strip_occupied",
    "weighted_search",
]


@numba.njit(cache=True, nogil=True)
def line_avoids(cells: np.ndarray, value, y0: int, x0: int, y1: int, x1: int) -> bool:
    """No cell of the Bresenham line from ``(y0, x0)`` to ``(y1, x1)`` (both included) holds
    ``value``, and none lies outside ``cells``. With a bool mask and ``value`` False: every
    cell of the line is in the mask."""
    h, w = cells.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    err = dx - dy
    x, y = x0, y0
    while True:
        if not (0 <= x < w and 0 <= y < h) or cells[y, x] == value:
            return False
        if x == x1 and y == y1:
            return True
        e2 = 2 * err
        if e2 > -dy:
            err -= dy
            x += sx
        if e2 < dx:
            err += dx
            y += sy


def segment_is_clear(ok: np.ndarray, a_cell: tuple[int, int], b_cell: tuple[int, int]) -> bool:
    """True when every cell on the line ``a -> b`` (``(iy, ix)``) is traversable in ``ok``."""
    return bool(line_avoids(ok, False, a_cell[0], a_cell[1], b_cell[0], b_cell[1]))


@numba.njit(cache=True, nogil=True)
def strip_clear(
    clearance: np.ndarray,
    x0: int,
    y0: int,
    x1: int,
    y1: int,
    front_cells: float,
    front_half_cells: float,
    need0: float,
    k1: float,
    k2: float,
    res: float,
    start_free_cells: float = 0.0,
) -> bool:
    """Every cell on the line from (x0, y0) to (x1, y1) has ``clearance`` (metres) of at
    least ``need0 + k1 * s + k2 * s**2``, ``s`` the distance from the start in metres; cells
    within ``start_free_cells`` of the start need only be passable (clearance > 0). With
    ``front_cells`` > 0, so must every cell whose centre lies in the rectangle reaching that
    far beyond the end, ``front_half_cells`` either side of the line (the body's front)."""
    h, w = clearance.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    err = dx - dy
    x, y = x0, y0
    while True:
        if not (0 <= x < w and 0 <= y < h):
            return False
        r = math.hypot(x - x0, y - y0)
        if not _cell_keeps(clearance, x, y, r, r * res, need0, k1, k2, start_free_cells):
            return False
        if x == x1 and y == y1:
            break
        e2 = 2 * err
        if e2 > -dy:
            err -= dy
            x += sx
        if e2 < dx:
            err += dx
            y += sy
    length = math.hypot(x1 - x0, y1 - y0)
    if front_cells <= 0.0 or length <= 0.0:
        return True
    ux, uy = (x1 - x0) / length, (y1 - y0) / length
    return _front_clear(clearance, float(x1), float(y1), ux, uy, front_cells, front_half_cells)


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_keeps(clearance, x, y, dist_cells, s, need0, k1, k2, start_free_cells) -> bool:
    """:func:`strip_clear`'s test of cell ``(x, y)`` at ``dist_cells`` from the start and
    ``s`` metres along the way: passable within ``start_free_cells`` of the start, else the
    clearance ``need0 + k1 * s + k2 * s**2``."""
    if dist_cells <= start_free_cells:
        return clearance[y, x] > 0.0
    return not clearance[y, x] < need0 + k1 * s + k2 * s * s


@numba.njit(cache=True, nogil=True, inline="always")
def _front_clear(clearance, ex, ey, ux, uy, front_cells, front_half_cells) -> bool:
    """Is every cell passable whose centre lies in the rectangle from ``(ex, ey)`` to
    ``front_cells`` beyond it along ``(ux, uy)``, ``front_half_cells`` either side (the
    body's front)? Coordinates in cells, cell ``(cx, cy)``'s centre at ``(cx, cy)``."""
    h, w = clearance.shape
    pad = front_cells + front_half_cells
    for cy in range(max(int(math.floor(ey - pad)), 0), min(int(math.ceil(ey + pad)), h - 1) + 1):
        for cx in range(
            max(int(math.floor(ex - pad)), 0), min(int(math.ceil(ex + pad)), w - 1) + 1
        ):
            px, py = cx - ex, cy - ey
            along = px * ux + py * uy
            if 0.0 < along <= front_cells and abs(py * ux - px * uy) <= front_half_cells:
                if not clearance[cy, cx] > 0.0:
                    return False
    return True


@numba.njit(cache=True, nogil=True)
def exact_strip_clear(
    clearance: np.ndarray,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    front_cells: float,
    front_half_cells: float,
    need0: float,
    k1: float,
    k2: float,
    res: float,
    start_free_cells: float = 0.0,
) -> bool:
    """:func:`strip_clear` along the segment itself: ``(ax, ay) -> (bx, by)`` in cells (the
    grid's column and row coordinates, cell ``(0, 0)`` spanning [0, 1) x [0, 1)). Like
    Bresenham's line one cell per column (or row, along the longer axis) from the start's
    cell to the end's, but the cell the segment passes through at that column's centre, not
    the one nearest the line between the centres of the end cells, which lies up to half a
    cell to one side of the segment: through a door that the map shows a cell narrower than
    it is, that is the jamb's cell. ``s`` is the distance along the segment from its start
    to the cell centre's foot on it; the front, as there, beyond the end along the segment's
    direction."""
    h, w = clearance.shape
    dx = bx - ax
    dy = by - ay
    length = math.hypot(dx, dy)
    ux = dx / length if length > 0.0 else 0.0
    uy = dy / length if length > 0.0 else 0.0
    x0 = int(math.floor(ax))
    y0 = int(math.floor(ay))
    x1 = int(math.floor(bx))
    y1 = int(math.floor(by))
    along_x = abs(x1 - x0) >= abs(y1 - y0)
    n = max(abs(x1 - x0), abs(y1 - y0))
    for k in range(n + 1):
        if along_x:
            x = x0 + (k if x1 >= x0 else -k)
            # the segment's row at this column's centre, kept within the end cells' rows
            yf = ay + (x + 0.5 - ax) * (dy / dx) if dx != 0.0 else ay
            y = int(math.floor(yf))
            y = min(max(y, min(y0, y1)), max(y0, y1))
        else:
            y = y0 + (k if y1 >= y0 else -k)
            xf = ax + (y + 0.5 - ay) * (dx / dy) if dy != 0.0 else ax
            x = int(math.floor(xf))
            x = min(max(x, min(x0, x1)), max(x0, x1))
        if k == 0:
            x, y = x0, y0
        elif k == n:
            x, y = x1, y1
        if not (0 <= x < w and 0 <= y < h):
            return False
        along = max((x + 0.5 - ax) * ux + (y + 0.5 - ay) * uy, 0.0)
        dist = math.hypot(x + 0.5 - ax, y + 0.5 - ay)
        if not _cell_keeps(clearance, x, y, dist, along * res, need0, k1, k2, start_free_cells):
            return False
    if front_cells <= 0.0 or length <= 0.0:
        return True
    # in the helper's coordinates (a cell's centre at its index) the end lies half a cell lower
    return _front_clear(clearance, bx - 0.5, by - 0.5, ux, uy, front_cells, front_half_cells)


def exact_strip_is_clear(
    clearance: np.ndarray,
    frame: GridFrame,
    a_xy: tuple[float, float],
    b_xy: tuple[float, float],
    needs: SpaceNeeds,
    *,
    front: bool = True,
    start_free_m: float = 0.0,
) -> bool:
    """:func:`strip_is_clear` for the segment ``a_xy -> b_xy`` itself (map frame, metres;
    ``clearance`` on ``frame``'s cells): :func:`exact_strip_clear`. What the way back
    checks a stretch the robot drove by: it returns along that line."""
    res = frame.resolution_m
    ext = needs.front_clear_m / res if front else 0.0
    return bool(
        exact_strip_clear(
            clearance,
            (a_xy[0] - frame.origin_x_m) / res,
            (a_xy[1] - frame.origin_y_m) / res,
            (b_xy[0] - frame.origin_x_m) / res,
            (b_xy[1] - frame.origin_y_m) / res,
            ext,
            needs.drive_m / res,
            needs.drive_m,
            needs.drift_per_m,
            needs.drift_per_m2,
            res,
            start_free_m / res,
        )
    )


def strip_is_clear(
    clearance: np.ndarray,
    a_cell: tuple[int, int],
    b_cell: tuple[int, int],
    needs: SpaceNeeds,
    resolution_m: float,
    *,
    front: bool = True,
    start_free_m: float = 0.0,
) -> bool:
    """Can the robot drive straight from cell ``a`` to cell ``b`` (``(iy, ix)``)? Every cell
    on the way keeps the strip the body sweeps (:class:`~reflex_gym.robot.SpaceNeeds`:
    half the width, the margin and the drift so far) clear in ``clearance`` (metres);
    ``front``: also the cells the body's front reaches beyond ``b``; ``start_free_m``: cells
    that close to ``a`` need only be passable (the robot stands there already)."""
    ext = needs.front_clear_m / resolution_m if front else 0.0
    return bool(
        strip_clear(
            clearance,
            a_cell[1],
            a_cell[0],
            b_cell[1],
            b_cell[0],
            ext,
            needs.drive_m / resolution_m,
            needs.drive_m,
            needs.drift_per_m,
            needs.drift_per_m2,
            resolution_m,
            start_free_m / resolution_m,
        )
    )


@numba.njit(cache=True)
def grid_search(ok: np.ndarray, sy: int, sx: int, gy: int, gx: int):
    """8-connected search over ``ok`` from (sy, sx), no corner cutting, steps 1 and sqrt 2:
    A* towards (gy, gx), or with ``gy < 0`` Dijkstra to every cell. Returns the flat arrays
    ``(g, parent)`` (cost in cells, ``inf`` where not reached) and whether the goal was."""
    return weighted_search(ok, _UNIFORM, sy, sx, gy, gx)


_UNIFORM = np.ones((1, 1), dtype=np.float32)


@numba.njit(cache=True, inline="always")
def _heap_pop(heap, size):
    """Remove the binary min-heap's root: ``(its item, the new size)``. ``heap``: (N, 2)
    float64, each row a key and an item (a flat cell index, exact in a float64): one array,
    so a step reads one cache line per entry, and a push returns one array, not two (two
    arrays made the slowest searches of a 40 m map 1.3-1.4 times slower)."""
    cur = heap[0, 1]
    size -= 1
    if size > 0:  # sift the last element down from the root
        lf = heap[size, 0]
        li = heap[size, 1]
        k = 0
        while True:
            c = 2 * k + 1
            if c >= size:
                break
            if c + 1 < size and heap[c + 1, 0] < heap[c, 0]:
                c += 1
            if heap[c, 0] >= lf:
                break
            heap[k, 0] = heap[c, 0]
            heap[k, 1] = heap[c, 1]
            k = c
        heap[k, 0] = lf
        heap[k, 1] = li
    return int(cur), size


@numba.njit(cache=True, inline="always")
def _heap_push(heap, size, f, item):
    """Add ``item`` with key ``f``; the heap doubles when full. Returns ``(heap, size)``
    (a new array when it grew)."""
    if size == heap.shape[0]:
        grown = np.empty((2 * size, 2))
        grown[:size] = heap[:size]
        heap = grown
    k = size
    size += 1
    while k > 0:  # sift up
        pk = (k - 1) // 2
        if heap[pk, 0] <= f:
            break
        heap[k, 0] = heap[pk, 0]
        heap[k, 1] = heap[pk, 1]
        k = pk
    heap[k, 0] = f
    heap[k, 1] = item
    return heap, size


@numba.njit(cache=True)
def weighted_search(ok: np.ndarray, cost: np.ndarray, sy: int, sx: int, gy: int, gx: int):
    """:func:`grid_search` where a step into a cell costs its length times ``cost[cell]``
    (>= 1, so the Euclidean heuristic stays admissible); a (1, 1) ``cost`` is uniform."""
    h, w = ok.shape
    g = np.full(h * w, np.inf)
    parent = np.full(h * w, -1, dtype=np.int64)
    closed = np.zeros(h * w, dtype=np.bool_)
    # the heap holds stale entries too (no decrease-key); it starts at one entry per cell
    # and doubles when full (a heap sized for the worst case, 8 per cell, costs more to touch
    # than most searches take)
    heap = np.empty((h * w + 16, 2))
    touched = np.empty(0, dtype=np.int64)
    found, _, _, _ = _search(ok, cost, sy, sx, gy, gx, g, parent, closed, heap, touched, False)
    return g, parent, found


class SearchWorkspace:
    """The arrays of :func:`weighted_search`, kept for many searches
    (:func:`astar_path`): a search costs what it visits, not a fresh (H, W) set of arrays
    (about 3 ms on 800 x 800 cells). A workspace serves any grid of at most
    :attr:`capacity` cells (the searches index it by flat cell index).

    Args:
        shape: the grid it is made for.
        capacity: cells it holds (at least the grid's; more leaves room for the known
            window growing).
    """

    def __init__(self, shape: tuple[int, int], capacity: int | None = None) -> None:
        n = max(int(shape[0]) * int(shape[1]), int(capacity or 0))
        self.capacity = n
        self.g = np.full(n, np.inf)
        self.parent = np.full(n, -1, dtype=np.int64)
        self.closed = np.zeros(n, dtype=np.bool_)
        self.heap = np.empty((1024, 2))
        self.touched = np.empty(1024, dtype=np.int64)

    @classmethod
    def shared(cls, shape: tuple[int, int]) -> SearchWorkspace:
        """A workspace for grids of ``shape`` kept for this thread: every search leaves its
        workspace as it found it, so planners deciding on map after map reuse one instead
        of filling fresh arrays (about 1.5 ms on 800 x 800 cells). The known window grows
        as a floor is explored, a new shape at almost every decision: one workspace serves
        every grid up to its capacity, and a bigger one is made with a quarter more room."""
        n = int(shape[0]) * int(shape[1])
        ws = getattr(_SHARED, "workspace", None)
        if ws is None or ws.capacity < n:
            ws = cls(shape, capacity=n + n // 4)
            _SHARED.workspace = ws
        return ws


#: the per-thread workspace of :meth:`SearchWorkspace.shared` (one for an 800 x 800 window
#: holds about 11 MB, and a quarter more)
_SHARED = threading.local()


def astar_path(
    ok: np.ndarray,
    cost: np.ndarray,
    start: tuple[int, int],
    goal: tuple[int, int],
    workspace: SearchWorkspace | None = None,
) -> np.ndarray:
    """:func:`weighted_search`'s A* from ``start`` to ``goal`` (``(iy, ix)``): the path's
    flat cell indices, goal first, or an empty array when there is none. ``workspace``
    (holding at least ``ok``'s cells) is reused and left as it was found."""
    if workspace is None:
        workspace = SearchWorkspace(ok.shape)
    n = ok.shape[0] * ok.shape[1]
    if workspace.capacity < n:
        raise ValueError(
            f"workspace of {workspace.capacity} cells for a grid of {ok.shape} ({n} cells)"
        )
    ws = workspace
    path, ws.heap, ws.touched = _astar_in(
        ok,
        cost,
        start[0],
        start[1],
        goal[0],
        goal[1],
        ws.g,
        ws.parent,
        ws.closed,
        ws.heap,
        ws.touched,
    )
    return path


@numba.njit(cache=True)
def _astar_in(ok, cost, sy, sx, gy, gx, g, parent, closed, heap, touched):
    """:func:`astar_path` in a workspace: search, read the path, restore the arrays."""
    found, heap, touched, n_touched = _search(
        ok, cost, sy, sx, gy, gx, g, parent, closed, heap, touched, True
    )
    w = ok.shape[1]
    goal = gy * w + gx
    if found:
        n = 0
        i = goal
        while i >= 0:
            n += 1
            i = parent[i]
        out = np.empty(n, dtype=np.int64)
        i = goal
        k = 0
        while i >= 0:
            out[k] = i
            k += 1
            i = parent[i]
    else:
        out = np.empty(0, dtype=np.int64)
    for k in range(n_touched):
        c = touched[k]
        g[c] = np.inf
        parent[c] = -1
        closed[c] = False
    return out, heap, touched


@numba.njit(cache=True)
def _search(ok, cost, sy, sx, gy, gx, g, parent, closed, heap, touched, track):
    """The search of :func:`weighted_search` in given arrays (``g`` inf, ``parent`` -1,
    ``closed`` False on entry); with ``track``, the cells it wrote are listed in
    ``touched``. Returns (found, heap, touched, number touched): arrays that had to grow
    are new."""
    h, w = ok.shape
    uniform = cost.shape[0] == 1 and cost.shape[1] == 1
    has_goal = gy >= 0
    n_touched = 0
    start = sy * w + sx
    goal = gy * w + gx if has_goal else -1
    g[start] = 0.0
    if track:
        touched[0] = start
        n_touched = 1
    heap[0, 0] = math.hypot(sy - gy, sx - gx) if has_goal else 0.0
    heap[0, 1] = start
    size = 1
    dys = np.array([1, -1, 0, 0, 1, 1, -1, -1])
    dxs = np.array([0, 0, 1, -1, 1, -1, 1, -1])
    r2 = math.sqrt(2.0)
    steps = np.array([1.0, 1.0, 1.0, 1.0, r2, r2, r2, r2])
    found = False
    while size > 0:
        cur, size = _heap_pop(heap, size)
        if closed[cur]:
            continue
        closed[cur] = True
        if cur == goal:
            found = True
            break
        y = cur // w
        x = cur % w
        g_cur = g[cur]
        for m in range(8):
            ny = y + dys[m]
            nx = x + dxs[m]
            if ny < 0 or ny >= h or nx < 0 or nx >= w or not ok[ny, nx]:
                continue
            if dys[m] != 0 and dxs[m] != 0 and not (ok[y, nx] and ok[ny, x]):
                continue
            ni = ny * w + nx
            nc = g_cur + (steps[m] if uniform else steps[m] * cost[ny, nx])
            if nc < g[ni]:
                if track and g[ni] == np.inf:
                    if n_touched == touched.shape[0]:
                        grown_t = np.empty(2 * n_touched, dtype=np.int64)
                        grown_t[:n_touched] = touched[:n_touched]
                        touched = grown_t
                    touched[n_touched] = ni
                    n_touched += 1
                g[ni] = nc
                parent[ni] = cur
                f = nc + math.hypot(ny - gy, nx - gx) if has_goal else nc
                heap, size = _heap_push(heap, size, f, ni)
    return found, heap, touched, n_touched


def ground_distance_cells(ok: np.ndarray, start: tuple[int, int]) -> np.ndarray:
    """(H, W) cost in cells of the shortest 8-connected path (no corner cutting) from
    ``start`` (``(iy, ix)``) over the ``True`` cells of ``ok``; ``inf`` where unreachable."""
    g, _, _ = grid_search(np.ascontiguousarray(ok), start[0], start[1], -1, -1)
    return g.reshape(ok.shape)


class GroundDistanceSearch:
    """:func:`ground_distance_cells` grown outward on demand: :meth:`expand` settles every
    cell up to a given cost, so a caller that needs only the nearest few targets stops early.
    The settled costs are exactly those of the full search.

    A Dijkstra search over a bucket queue (Dial's): a step costs 1 or sqrt(2), so with
    buckets one cell-cost wide a cell settled from bucket ``b`` puts its neighbours into
    bucket ``b + 1`` or ``b + 2`` only, never its own: the cells of a bucket have their final
    costs when it is reached, in whatever order they are taken, and three buckets in a ring
    hold the whole wavefront. No heap, so about twice as fast as the binary-heap search.

    Args:
        ok: (H, W) bool: the cells the search may cross.
        start: ``(iy, ix)`` where it starts (crossable or not); ``None``: nowhere (nothing
            is reached).

    Attributes:
        cost_cells: (H, W) float64: the cost in cells of the cells reached so far (exact
            where :attr:`settled`; ``inf`` where not reached yet).
        settled: (H, W) bool: the cells whose cost is final.
    """

    def __init__(self, ok: np.ndarray, start: tuple[int, int] | None) -> None:
        self._ok = np.ascontiguousarray(ok, dtype=np.bool_)
        h, w = self._ok.shape
        self._g = np.full(h * w, np.inf)
        self._closed = np.zeros(h * w, dtype=np.bool_)
        self._buckets = np.empty((3, 1024), dtype=np.int64)  # bucket b is row b % 3
        self._counts = np.zeros(3, dtype=np.int64)
        self._bucket = np.zeros(1, dtype=np.int64)  # the lowest bucket that may hold cells
        if start is not None:
            if not (0 <= start[0] < h and 0 <= start[1] < w):
                raise ValueError(f"start {start} lies outside the {h} x {w} grid")
            self._g[start[0] * w + start[1]] = 0.0
            self._buckets[0, 0] = start[0] * w + start[1]
            self._counts[0] = 1
        self.cost_cells = self._g.reshape(h, w)
        self.settled = self._closed.reshape(h, w)

    @property
    def frontier_cells(self) -> float:
        """Every cell not settled yet costs at least this much (``inf`` when the search is
        done)."""
        return float(
            _lowest_waiting(self._g, self._closed, self._buckets, self._counts, self._bucket)
        )

    def expand(self, limit_cells: float = math.inf) -> None:
        """Settle every reachable cell whose cost is at most ``limit_cells``."""
        self._buckets = _expand_kernel(
            self._ok, self._g, self._closed, self._buckets, self._counts, self._bucket,
            float(limit_cells),
        )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def _lowest_waiting(g, closed, buckets, counts, bucket):
    """The lowest cost of a cell waiting in the buckets (``inf`` when none waits)."""
    for r in range(3):
        slot = (bucket[0] + r) % 3
        best = np.inf
        for i in range(counts[slot]):
            c = buckets[slot, i]
            if not closed[c] and g[c] < best:
                best = g[c]
        if best < np.inf:
            return best
    return np.inf


@numba.njit(cache=True, nogil=True)
def _expand_kernel(ok, g, closed, buckets, counts, bucket, limit):
    """:class:`GroundDistanceSearch`'s uniform Dijkstra over its ring of buckets, settling
    cells while their cost is at most ``limit``; returns the buckets (grown if they had
    to)."""
    h, w = ok.shape
    dys = np.array([1, -1, 0, 0, 1, 1, -1, -1])
    dxs = np.array([0, 0, 1, -1, 1, -1, 1, -1])
    r2 = math.sqrt(2.0)
    steps = np.array([1.0, 1.0, 1.0, 1.0, r2, r2, r2, r2])
    while counts[0] + counts[1] + counts[2] > 0:
        b = bucket[0]
        if b > limit:
            break
        slot = b % 3
        kept = 0
        i = 0
        while i < counts[slot]:  # pushes go to the two next buckets, never this one
            cur = buckets[slot, i]
            i += 1
            if closed[cur]:
                continue  # settled from an earlier bucket: a stale entry
            if g[cur] > limit:
                buckets[slot, kept] = cur  # waits for a higher limit
                kept += 1
                continue
            closed[cur] = True
            y = cur // w
            x = cur % w
            for m in range(8):
                ny = y + dys[m]
                nx = x + dxs[m]
                if ny < 0 or ny >= h or nx < 0 or nx >= w or not ok[ny, nx]:
                    continue
                if dys[m] != 0 and dxs[m] != 0 and not (ok[y, nx] and ok[ny, x]):
                    continue
                ni = ny * w + nx
                nc = g[cur] + steps[m]
                if nc < g[ni]:
                    g[ni] = nc
                    into = int(nc) % 3
                    if counts[into] == buckets.shape[1]:
                        grown = np.empty((3, 2 * buckets.shape[1]), dtype=np.int64)
                        grown[:, : buckets.shape[1]] = buckets
                        buckets = grown
                    buckets[into, counts[into]] = ni
                    counts[into] += 1
        counts[slot] = kept
        if kept:
            break  # the limit falls inside this bucket
        bucket[0] = b + 1
    return buckets


@numba.njit(cache=True, nogil=True)
def _strip_occupied_kernel(cells, ox, oy, res, ax, ay, bx, by, ahead_m, half_width_m):
    h, w = cells.shape
    length = math.hypot(bx - ax, by - ay)
    if length < 1e-9:
        return False
    ux, uy = (bx - ax) / length, (by - ay) / length
    end = length + ahead_m
    ex, ey = ax + ux * end, ay + uy * end
    pad = half_width_m
    c0 = max(int(math.floor((min(ax, ex) - pad - ox) / res)), 0)
    c1 = min(int(math.floor((max(ax, ex) + pad - ox) / res)), w - 1)
    r0 = max(int(math.floor((min(ay, ey) - pad - oy) / res)), 0)
    r1 = min(int(math.floor((max(ay, ey) + pad - oy) / res)), h - 1)
    for iy in range(r0, r1 + 1):
        py = oy + (iy + 0.5) * res - ay
        for ix in range(c0, c1 + 1):
            if cells[iy, ix] != 0:
                continue
            px = ox + (ix + 0.5) * res - ax
            along = px * ux + py * uy
            if 0.0 <= along <= end and abs(-px * uy + py * ux) <= half_width_m:
                return True
    return False


def strip_occupied(
    cells: np.ndarray,
    frame: GridFrame,
    a_xy: tuple[float, float],
    b_xy: tuple[float, float],
    half_width_m: float,
    ahead_m: float = 0.0,
) -> bool:
    """Does an OCCUPIED cell's centre lie in the rectangle from ``a_xy`` to ``ahead_m``
    beyond ``b_xy`` (map frame, metres), ``half_width_m`` either side of the line? What a
    drive in progress checks against obstacles the map has just shown."""
    return bool(
        _strip_occupied_kernel(
            cells,
            frame.origin_x_m,
            frame.origin_y_m,
            frame.resolution_m,
            float(a_xy[0]),
            float(a_xy[1]),
            float(b_xy[0]),
            float(b_xy[1]),
            float(ahead_m),
            float(half_width_m),
        )
    )


def view_cell(
    free: np.ndarray, allowed: np.ndarray, ty: int, tx: int, radius_cells: float
) -> tuple[int, int]:
    """The ``allowed`` cell nearest ``(ty, tx)`` (within ``radius_cells``, Euclidean) that
    sees it: every cell of the Bresenham line between them is ``free``; among cells equally
    near, the first in row-major order. ``(-1, -1)`` when there is none. The cells are
    tried nearest first from a table of offsets sorted once per radius, so a call costs
    the cells it tries, not a sort of every allowed cell round the target."""
    dys, dxs = _offsets_by_distance(float(radius_cells))
    return _view_cell_kernel(
        np.ascontiguousarray(free), np.ascontiguousarray(allowed), int(ty), int(tx), dys, dxs
    )


#: :func:`_offsets_by_distance`'s tables by radius (a few radii are used: view and approach
#: distances over the cell size)
_OFFSETS: dict[float, tuple[np.ndarray, np.ndarray]] = {}


def _offsets_by_distance(radius_cells: float) -> tuple[np.ndarray, np.ndarray]:
    """``(dy, dx)`` int64 arrays of the cell offsets within ``radius_cells`` (squared
    distance at most its square), sorted by squared distance, then ``dy``, then ``dx``
    (row-major among equals). Kept per radius."""
    table = _OFFSETS.get(radius_cells)
    if table is None:
        if not (math.isfinite(radius_cells) and radius_cells >= 0):
            raise ValueError(f"radius_cells must be finite and >= 0, got {radius_cells!r}")
        r = int(math.ceil(radius_cells))
        dy, dx = np.mgrid[-r : r + 1, -r : r + 1]
        dy, dx = dy.ravel().astype(np.int64), dx.ravel().astype(np.int64)
        d2 = dy * dy + dx * dx
        keep = d2.astype(np.float64) <= radius_cells * radius_cells
        dy, dx, d2 = dy[keep], dx[keep], d2[keep]
        order = np.lexsort((dx, dy, d2))
        table = (np.ascontiguousarray(dy[order]), np.ascontiguousarray(dx[order]))
        if len(_OFFSETS) < 64:
            _OFFSETS[radius_cells] = table
    return table


@numba.njit(cache=True, nogil=True)
def _view_cell_kernel(free, allowed, ty, tx, dys, dxs):
    """:func:`view_cell` with its offset table."""
    h, w = free.shape
    for k in range(len(dys)):
        y = ty + dys[k]
        x = tx + dxs[k]
        if 0 <= y < h and 0 <= x < w and allowed[y, x] and line_avoids(free, False, y, x, ty, tx):
            return y, x
    return -1, -1
