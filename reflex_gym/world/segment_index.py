"""A uniform grid over a world's segments, for exact line-of-sight and distance queries on
floors with thousands of pixel edges.

Each segment is listed in every cell its bounding box (grown by ``1e-9`` m) overlaps, so a
line that crosses a segment always visits a cell that lists it. A line-of-sight query walks
the cells the line passes through (Amanatides and Woo's traversal, stopping at the line's
end) and tests only the segments listed there, once each, with the same predicate as the
brute force (:func:`reflex_gym.world.raycast.segments_block`): the answers are the same,
bit for bit; the cost grows with the cells crossed, not with the number of segments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

__all__ = ["SegmentGrid", "bin_boxes"]

_PAD_M = 1e-9


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_range(seg, s, x0, y0, cell, nx, ny):
    lo_x = min(seg[s, 0], seg[s, 2]) - _PAD_M
    hi_x = max(seg[s, 0], seg[s, 2]) + _PAD_M
    lo_y = min(seg[s, 1], seg[s, 3]) - _PAD_M
    hi_y = max(seg[s, 1], seg[s, 3]) + _PAD_M
    i0 = max(int(math.floor((lo_x - x0) / cell)), 0)
    i1 = min(int(math.floor((hi_x - x0) / cell)), nx - 1)
    j0 = max(int(math.floor((lo_y - y0) / cell)), 0)
    j1 = min(int(math.floor((hi_y - y0) / cell)), ny - 1)
    return i0, i1, j0, j1


@numba.njit(cache=True, nogil=True)
def _bin_kernel(seg, x0, y0, cell, nx, ny):
    start = np.zeros(nx * ny + 1, np.int64)
    for s in range(seg.shape[0]):
        i0, i1, j0, j1 = _cell_range(seg, s, x0, y0, cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                start[j * nx + i + 1] += 1
    for k in range(nx * ny):
        start[k + 1] += start[k]
    ids = np.empty(start[nx * ny], np.int64)
    fill = start[:-1].copy()
    for s in range(seg.shape[0]):
        i0, i1, j0, j1 = _cell_range(seg, s, x0, y0, cell, nx, ny)
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                ids[fill[c]] = s
                fill[c] += 1
    return start, ids


def bin_boxes(
    boxes: np.ndarray, origin_x_m: float, origin_y_m: float, cell_m: float, nx: int, ny: int
) -> tuple[np.ndarray, np.ndarray]:
    """List every box ``[x1, y1, x2, y2]`` (a segment's end points, or any two opposite
    corners) in the cells of an ``nx`` x ``ny`` grid its bounding box (grown by 1e-9 m)
    overlaps: ``(start, ids)`` with cell ``c = j * nx + i`` listing ``ids[start[c]:start[c+1]]``."""
    b = np.ascontiguousarray(boxes, dtype=np.float64).reshape(-1, 4)
    return _bin_kernel(b, float(origin_x_m), float(origin_y_m), float(cell_m), int(nx), int(ny))


@numba.njit(cache=True, nogil=True, inline="always")
def _crosses(ax, ay, dx, dy, seg, s):
    """Does segment ``s`` cross the open line a -> a + d (the brute force's predicate)?"""
    px = seg[s, 0] - ax
    py = seg[s, 1] - ay
    ex = seg[s, 2] - seg[s, 0]
    ey = seg[s, 3] - seg[s, 1]
    den = dx * ey - dy * ex
    if den == 0.0:
        return False
    t = (px * ey - py * ex) / den
    u = (px * dy - py * dx) / den
    return 0.0 < t < 1.0 and 0.0 <= u <= 1.0


@numba.njit(cache=True, nogil=True)
def _block_kernel(a, b, seg, x0, y0, cell, nx, ny, start, ids, out):
    stamp = np.zeros(seg.shape[0], np.int64)
    x1 = x0 + nx * cell
    y1 = y0 + ny * cell
    for q in range(a.shape[0]):
        ax = a[q, 0]
        ay = a[q, 1]
        dx = b[q, 0] - ax
        dy = b[q, 1] - ay
        # the part of the line inside the grid's box (segments lie inside it)
        t0 = 0.0
        t1 = 1.0
        if dx != 0.0:
            ta = (x0 - ax) / dx
            tb = (x1 - ax) / dx
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif not (x0 <= ax <= x1):
            t1 = -1.0
        if dy != 0.0:
            ta = (y0 - ay) / dy
            tb = (y1 - ay) / dy
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif not (y0 <= ay <= y1):
            t1 = -1.0
        blocked = False
        if t0 <= t1:
            fx = (ax + t0 * dx - x0) / cell
            fy = (ay + t0 * dy - y0) / cell
            i = min(max(int(math.floor(fx)), 0), nx - 1)
            j = min(max(int(math.floor(fy)), 0), ny - 1)
            step_i = 1 if dx > 0.0 else -1
            step_j = 1 if dy > 0.0 else -1
            if dx != 0.0:
                next_x = x0 + (i + (1 if dx > 0.0 else 0)) * cell
                tmax_x = (next_x - ax) / dx
                tdelta_x = cell / abs(dx)
            else:
                tmax_x = np.inf
                tdelta_x = np.inf
            if dy != 0.0:
                next_y = y0 + (j + (1 if dy > 0.0 else 0)) * cell
                tmax_y = (next_y - ay) / dy
                tdelta_y = cell / abs(dy)
            else:
                tmax_y = np.inf
                tdelta_y = np.inf
            while True:
                c = j * nx + i
                for k in range(start[c], start[c + 1]):
                    s = ids[k]
                    if stamp[s] == q + 1:
                        continue
                    stamp[s] = q + 1
                    if _crosses(ax, ay, dx, dy, seg, s):
                        blocked = True
                        break
                if blocked:
                    break
                if tmax_x < tmax_y:
                    if tmax_x > t1:
                        break
                    i += step_i
                    tmax_x += tdelta_x
                else:
                    if tmax_y > t1:
                        break
                    j += step_j
                    tmax_y += tdelta_y
                if i < 0 or i >= nx or j < 0 or j >= ny:
                    break
        out[q] = blocked


@numba.njit(cache=True, nogil=True)
def _near_kernel(p, radius, seg, x0, y0, cell, nx, ny, start, ids, out):
    r2 = radius * radius
    for q in range(p.shape[0]):
        px = p[q, 0]
        py = p[q, 1]
        i0 = max(int(math.floor((px - radius - x0) / cell)), 0)
        i1 = min(int(math.floor((px + radius - x0) / cell)), nx - 1)
        j0 = max(int(math.floor((py - radius - y0) / cell)), 0)
        j1 = min(int(math.floor((py + radius - y0) / cell)), ny - 1)
        near = False
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                c = j * nx + i
                for k in range(start[c], start[c + 1]):
                    s = ids[k]
                    ax = seg[s, 0]
                    ay = seg[s, 1]
                    ex = seg[s, 2] - ax
                    ey = seg[s, 3] - ay
                    ll = ex * ex + ey * ey
                    t = ((px - ax) * ex + (py - ay) * ey) / max(ll, 1e-12)
                    t = min(max(t, 0.0), 1.0)
                    qx = ax + t * ex - px
                    qy = ay + t * ey - py
                    if qx * qx + qy * qy < r2:
                        near = True
                        break
                if near:
                    break
            if near:
                break
        out[q] = near


@dataclass(frozen=True, eq=False)
class SegmentGrid:
    """Segments ``(N, 4)`` ``[x1, y1, x2, y2]`` (metres, world frame) binned in square cells
    of ``cell_m`` over their bounding box; build with :meth:`build`."""

    segments: np.ndarray
    origin_x_m: float
    origin_y_m: float
    cell_m: float
    nx: int
    ny: int
    cell_start: np.ndarray
    cell_ids: np.ndarray

    @classmethod
    def build(cls, segments: np.ndarray, cell_m: float = 0.5) -> SegmentGrid:
        """Bin ``segments`` in cells of ``cell_m`` metres."""
        if not cell_m > 0.0:
            raise ValueError(f"cell_m must be positive, got {cell_m}")
        seg = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 4)
        if len(seg):
            x0 = float(min(seg[:, 0].min(), seg[:, 2].min())) - 2 * _PAD_M - cell_m * 0.01
            y0 = float(min(seg[:, 1].min(), seg[:, 3].min())) - 2 * _PAD_M - cell_m * 0.01
            x1 = float(max(seg[:, 0].max(), seg[:, 2].max())) + 2 * _PAD_M + cell_m * 0.01
            y1 = float(max(seg[:, 1].max(), seg[:, 3].max())) + 2 * _PAD_M + cell_m * 0.01
        else:
            x0 = y0 = 0.0
            x1 = y1 = cell_m
        nx = max(1, int(math.ceil((x1 - x0) / cell_m)))
        ny = max(1, int(math.ceil((y1 - y0) / cell_m)))
        start, ids = _bin_kernel(seg, x0, y0, float(cell_m), nx, ny)
        return cls(seg, x0, y0, float(cell_m), nx, ny, start, ids)

    def _args(self) -> tuple:
        return (
            self.segments,
            self.origin_x_m,
            self.origin_y_m,
            self.cell_m,
            self.nx,
            self.ny,
            self.cell_start,
            self.cell_ids,
        )

    def blocks(self, points_a: np.ndarray, points_b: np.ndarray) -> np.ndarray:
        """(K,) bool: does any segment cross the open line of sight ``a[i] -> b[i]``? The same
        answers as :func:`reflex_gym.world.raycast.segments_block`."""
        a = np.ascontiguousarray(points_a, dtype=np.float64).reshape(-1, 2)
        b = np.ascontiguousarray(points_b, dtype=np.float64).reshape(-1, 2)
        if a.shape != b.shape:
            raise ValueError("points_a and points_b must have the same shape")
        out = np.empty(a.shape[0], dtype=np.bool_)
        if len(self.segments):
            _block_kernel(a, b, *self._args(), out)
        else:
            out[:] = False
        return out

    def near(self, points: np.ndarray, radius_m: float) -> np.ndarray:
        """(K,) bool: is a segment closer than ``radius_m`` to ``points[i]``?"""
        p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.empty(p.shape[0], dtype=np.bool_)
        if len(self.segments):
            _near_kernel(p, float(radius_m), *self._args(), out)
        else:
            out[:] = False
        return out
