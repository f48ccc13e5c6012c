"""Exact-geometry ray casting of a fan of beams against segments and circles.

Method: a polar z-buffer. All beams of a scan share one origin, so instead of testing every
beam against every segment, each segment is projected once onto the beam fan: its two
end-point bearings give the (at most 180 degree) arc it covers, and only the beams inside that
arc (plus one beam of margin each side) are intersected with it, exactly, in floating point.
Reflectors are circles, handled the same way with the arc ``bearing +- asin(r / d)``.
The cost per scan is O(segments + beam-segment overlaps), i.e. it grows with the depth
complexity of the scene, not with segments x beams. The kernels are compiled with numba
(``cache=True``, so the compile cost of a few seconds is paid once per machine).

Hit kinds written to ``kind_out``: ``-1`` no hit within ``max_range_m``, ``0`` plain surface,
``1`` shiny surface (sets the S300 reflector bit, as polished metal does), ``2`` reflector.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from reflex_gym.world.fan_kernels import BEARING_ERROR_RAD as _BEARING_ERROR_RAD
from reflex_gym.world.fan_kernels import beams_in_arc as _beams_in_arc
from reflex_gym.world.fan_kernels import bearing as _bearing
from reflex_gym.world.fan_kernels import hit_circle as _hit_circle
from reflex_gym.world.fan_kernels import hit_segment as _hit_segment
from reflex_gym.world.fan_kernels import init_fan as _init_fan
from reflex_gym.world.pixel_raycast import PixelScene, PixelWalls
from reflex_gym.world.segment_index import bin_boxes

__all__ = [
    "HIT_NONE",
    "HIT_REFLECTOR",
    "HIT_SHINY",
    "HIT_SURFACE",
    "FanCaster",
    "cast_fan",
    "cast_fans",
    "segments_block",
]

HIT_NONE = -1
HIT_SURFACE = 0
HIT_SHINY = 1
HIT_REFLECTOR = 2

_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, fastmath=False, nogil=True)
def _cast_fan_kernel(
    ox: float,
    oy: float,
    heading: float,
    angle_min: float,
    angle_step: float,
    max_range: float,
    segments: np.ndarray,
    segment_kinds: np.ndarray,
    one_sided: np.ndarray,
    circles: np.ndarray,
    cos_buf: np.ndarray,
    sin_buf: np.ndarray,
    range_out: np.ndarray,
    kind_out: np.ndarray,
    index_out: np.ndarray,
) -> None:
    n = range_out.shape[0]
    base = heading + angle_min
    _init_fan(base, angle_step, max_range, cos_buf, sin_buf, range_out, kind_out, index_out)
    fan_end = angle_step * (n - 1)  # fan covers [0, fan_end] relative to base
    inv_step = 1.0 / angle_step
    for s in range(segments.shape[0]):
        _hit_segment(
            s, ox, oy, base, inv_step, fan_end, n, max_range, segments, segment_kinds,
            one_sided, cos_buf, sin_buf, range_out, kind_out, index_out,
        )  # fmt: skip
    for c in range(circles.shape[0]):
        _hit_circle(
            c, ox, oy, base, inv_step, fan_end, n, max_range, circles, cos_buf, sin_buf,
            range_out, kind_out, index_out,
        )  # fmt: skip


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_is_seen(
    i, j, ox, oy, gx0, gy0, cell, base, inv_step, fan_end, n, max_range, range_out
):  # fmt: skip
    """Could a beam of the fan still meet something in grid cell (i, j) before its current
    hit? False when no beam of the fan passes through the cell, or every one that does has
    a hit nearer than the cell's nearest point (the cell is hidden): then nothing in it can
    be a first hit."""
    bx0 = gx0 + i * cell
    by0 = gy0 + j * cell
    bx1 = bx0 + cell
    by1 = by0 + cell
    qx = min(max(ox, bx0), bx1) - ox
    qy = min(max(oy, by0), by1) - oy
    dmin = math.sqrt(qx * qx + qy * qy)
    if dmin > max_range:
        return False
    ac = _bearing(by0 + 0.5 * cell - oy, bx0 + 0.5 * cell - ox)
    lo = 0.0
    hi = 0.0
    for corner in range(4):
        x = (bx0 if corner & 1 == 0 else bx1) - ox
        y = (by0 if corner < 2 else by1) - oy
        d = _bearing(y, x) - ac
        d = d - _TWO_PI * math.floor((d + math.pi) / _TWO_PI)  # [-pi, pi)
        lo = min(lo, d)
        hi = max(hi, d)
    start = ac + lo - base - _BEARING_ERROR_RAD
    span = hi - lo + 2.0 * _BEARING_ERROR_RAD
    start = start - _TWO_PI * math.floor(start / _TWO_PI)
    for shift in (-_TWO_PI, 0.0):
        k0, k1 = _beams_in_arc(start + shift, span, inv_step, fan_end, n)
        for k in range(k0, k1 + 1):
            if range_out[k] > dmin:
                return True
    return False


@numba.njit(cache=True, fastmath=False, nogil=True)
def _cast_fan_grid_kernel(
    ox, oy, heading, angle_min, angle_step, max_range, segments, segment_kinds, one_sided,
    circles, gx0, gy0, cell, nx, ny, seg_start, seg_ids, circ_start, circ_ids, seg_stamp,
    circ_stamp, cell_stamp, stamp, queue, cos_buf, sin_buf, range_out, kind_out, index_out,
):  # fmt: skip
    """:func:`_cast_fan_kernel` visiting only what the fan can see: grid cells in breadth-
    first order from the origin's cell (about nearest first), skipping a cell (and what lies
    beyond it) when :func:`_cell_is_seen` says it is hidden. Every cell a beam crosses before
    its first hit is seen, and the cells a beam crosses are 4-connected, so the first hits
    are the same as over all the geometry."""
    oi = int(math.floor((ox - gx0) / cell))
    oj = int(math.floor((oy - gy0) / cell))
    if oi < 0 or oi >= nx or oj < 0 or oj >= ny:
        # outside the grid: everything
        _cast_fan_kernel(
            ox, oy, heading, angle_min, angle_step, max_range, segments, segment_kinds,
            one_sided, circles, cos_buf, sin_buf, range_out, kind_out, index_out,
        )  # fmt: skip
        return
    n = range_out.shape[0]
    base = heading + angle_min
    _init_fan(base, angle_step, max_range, cos_buf, sin_buf, range_out, kind_out, index_out)
    fan_end = angle_step * (n - 1)
    inv_step = 1.0 / angle_step
    head = 0
    tail = 0
    queue[tail] = oj * nx + oi
    tail += 1
    cell_stamp[oj * nx + oi] = stamp
    while head < tail:
        cid = queue[head]
        head += 1
        i = cid % nx
        j = cid // nx
        near = abs(i - oi) <= 1 and abs(j - oj) <= 1
        if not near and not _cell_is_seen(
            i, j, ox, oy, gx0, gy0, cell, base, inv_step, fan_end, n, max_range, range_out
        ):
            continue
        for q in range(seg_start[cid], seg_start[cid + 1]):
            s = seg_ids[q]
            if seg_stamp[s] == stamp:
                continue
            seg_stamp[s] = stamp
            _hit_segment(
                s, ox, oy, base, inv_step, fan_end, n, max_range, segments, segment_kinds,
                one_sided, cos_buf, sin_buf, range_out, kind_out, index_out,
            )  # fmt: skip
        for q in range(circ_start[cid], circ_start[cid + 1]):
            c = circ_ids[q]
            if circ_stamp[c] == stamp:
                continue
            circ_stamp[c] = stamp
            _hit_circle(
                c, ox, oy, base, inv_step, fan_end, n, max_range, circles, cos_buf, sin_buf,
                range_out, kind_out, index_out,
            )  # fmt: skip
        for step in range(4):
            ni = i + (1 if step == 0 else (-1 if step == 1 else 0))
            nj = j + (1 if step == 2 else (-1 if step == 3 else 0))
            if 0 <= ni < nx and 0 <= nj < ny:
                nid = nj * nx + ni
                if cell_stamp[nid] != stamp:
                    cell_stamp[nid] = stamp
                    queue[tail] = nid
                    tail += 1


@numba.njit(cache=True, nogil=True)
def _cast_fans_kernel(
    poses: np.ndarray,
    angle_min: float,
    angle_step: float,
    max_range: float,
    segments: np.ndarray,
    segment_kinds: np.ndarray,
    one_sided: np.ndarray,
    circles: np.ndarray,
    range_out: np.ndarray,
    kind_out: np.ndarray,
    index_out: np.ndarray,
) -> None:
    n = range_out.shape[1]
    cos_buf = np.empty(n)
    sin_buf = np.empty(n)
    for i in range(poses.shape[0]):
        _cast_fan_kernel(
            poses[i, 0],
            poses[i, 1],
            poses[i, 2],
            angle_min,
            angle_step,
            max_range,
            segments,
            segment_kinds,
            one_sided,
            circles,
            cos_buf,
            sin_buf,
            range_out[i],
            kind_out[i],
            index_out[i],
        )


def _check_fan(angle_step_rad: float, num_beams: int) -> None:
    if not angle_step_rad > 0 or num_beams < 1:
        raise ValueError("angle_step_rad must be > 0 and num_beams >= 1")
    if angle_step_rad * (num_beams - 1) >= _TWO_PI:
        raise ValueError("a fan must span less than 360 degrees (step * (num_beams - 1) < 2 pi)")


def _as_geometry(
    segments: np.ndarray,
    segment_kinds: np.ndarray | None,
    circles: np.ndarray | None,
    one_sided: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    seg = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 4)
    if segment_kinds is None:
        kinds = np.zeros(seg.shape[0], dtype=np.int8)
    else:
        kinds = np.ascontiguousarray(segment_kinds, dtype=np.int8)
        if kinds.shape != (seg.shape[0],):
            raise ValueError("segment_kinds must have one entry per segment")
    circ = (
        np.zeros((0, 3))
        if circles is None
        else np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
    )
    if one_sided is None:
        sided = np.zeros(seg.shape[0], dtype=np.bool_)
    else:
        sided = np.ascontiguousarray(one_sided, dtype=np.bool_)
        if sided.shape != (seg.shape[0],):
            raise ValueError("one_sided must have one entry per segment")
    return seg, kinds, circ, sided


def cast_fan(
    origin_x_m: float,
    origin_y_m: float,
    heading_rad: float,
    angle_min_rad: float,
    angle_step_rad: float,
    num_beams: int,
    max_range_m: float,
    segments: np.ndarray,
    segment_kinds: np.ndarray | None = None,
    circles: np.ndarray | None = None,
    one_sided: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cast ``num_beams`` rays from one origin, exactly.

    Beam ``k`` points at ``heading_rad + angle_min_rad + k * angle_step_rad`` (world frame).
    ``segments`` is (N, 4) ``[x1, y1, x2, y2]`` in metres, ``segment_kinds`` (N,) int8 with
    ``HIT_SURFACE`` or ``HIT_SHINY``, ``circles`` (M, 3) ``[x, y, radius]`` reflectors.
    ``one_sided`` (N,) bool marks edges of counter-clockwise obstacle polygons: they are seen
    only from outside (back-face culling; ``World.segment_one_sided`` provides it).

    Returns ``(range_m, kind, index)``: the range to the nearest hit (``max_range_m`` where
    nothing is hit), the hit kind (``HIT_*``) and the index of the segment or circle hit.
    The fan may span up to 360 degrees.
    """
    _check_fan(angle_step_rad, num_beams)
    seg, kinds, circ, sided = _as_geometry(segments, segment_kinds, circles, one_sided)
    rng = np.empty(num_beams)
    kind = np.empty(num_beams, dtype=np.int8)
    idx = np.empty(num_beams, dtype=np.int32)
    _cast_fan_kernel(
        float(origin_x_m),
        float(origin_y_m),
        float(heading_rad),
        float(angle_min_rad),
        float(angle_step_rad),
        float(max_range_m),
        seg,
        kinds,
        sided,
        circ,
        np.empty(num_beams),
        np.empty(num_beams),
        rng,
        kind,
        idx,
    )
    return rng, kind, idx


def cast_fans(
    poses_xyt: np.ndarray,
    angle_min_rad: float,
    angle_step_rad: float,
    num_beams: int,
    max_range_m: float,
    segments: np.ndarray,
    segment_kinds: np.ndarray | None = None,
    circles: np.ndarray | None = None,
    one_sided: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Batch form of :func:`cast_fan` for (P, 3) origins ``[x_m, y_m, heading_rad]``.

    Returns (P, num_beams) arrays. Runs on one core (the benchmark's per-core figure).
    """
    _check_fan(angle_step_rad, num_beams)
    poses = np.ascontiguousarray(poses_xyt, dtype=np.float64).reshape(-1, 3)
    seg, kinds, circ, sided = _as_geometry(segments, segment_kinds, circles, one_sided)
    p = poses.shape[0]
    rng = np.empty((p, num_beams))
    kind = np.empty((p, num_beams), dtype=np.int8)
    idx = np.empty((p, num_beams), dtype=np.int32)
    _cast_fans_kernel(
        poses,
        float(angle_min_rad),
        float(angle_step_rad),
        float(max_range_m),
        seg,
        kinds,
        sided,
        circ,
        rng,
        kind,
        idx,
    )
    return rng, kind, idx


@numba.njit(cache=True, nogil=True)
def _segments_block_kernel(
    a: np.ndarray, b: np.ndarray, segments: np.ndarray, out: np.ndarray
) -> None:
    for i in range(a.shape[0]):
        ax = a[i, 0]
        ay = a[i, 1]
        dx = b[i, 0] - ax
        dy = b[i, 1] - ay
        blocked = False
        for s in range(segments.shape[0]):
            px = segments[s, 0] - ax
            py = segments[s, 1] - ay
            ex = segments[s, 2] - segments[s, 0]
            ey = segments[s, 3] - segments[s, 1]
            den = dx * ey - dy * ex
            if den == 0.0:
                continue
            t = (px * ey - py * ex) / den
            u = (px * dy - py * dx) / den
            if 0.0 < t < 1.0 and 0.0 <= u <= 1.0:
                blocked = True
                break
        out[i] = blocked


def segments_block(points_a: np.ndarray, points_b: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """(K,) bool: does any segment cross the open line of sight ``a[i] -> b[i]``?"""
    a = np.ascontiguousarray(points_a, dtype=np.float64).reshape(-1, 2)
    b = np.ascontiguousarray(points_b, dtype=np.float64).reshape(-1, 2)
    if a.shape != b.shape:
        raise ValueError("points_a and points_b must have the same shape")
    out = np.empty(a.shape[0], dtype=np.bool_)
    seg = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 4)
    _segments_block_kernel(a, b, seg, out)
    return out


class FanCaster:
    """Casts fans against one scene, exactly as :func:`cast_fan`, with the geometry binned
    once in square cells of ``cell_m`` when there is much of it (at least
    ``grid_from_items`` segments and circles): a fan then visits only the cells it can see
    (:func:`_cast_fan_grid_kernel`), so a floor of thousands of pixel edges costs about what
    its visible part does. The ranges are the same as over all the geometry; where two
    surfaces are hit at exactly the same range (a corner), the reported index may name the
    other one.

    With ``pixels`` (a map-derived world: its walls are the boundary of these solid pixels,
    :attr:`World.pixel_walls <reflex_gym.world.model.World.pixel_walls>`) the walls are cast
    on the raster instead (:mod:`reflex_gym.world.pixel_raycast`: the same ranges to about
    1e-12 m, at a cost that follows the beams' lengths, not the number of pixel edges); a
    fan from outside the free pixels falls back to the segments.

    Args: as :func:`cast_fan` (``segments``, ``segment_kinds``, ``circles``, ``one_sided``),
    and ``pixels``. Raises ValueError when ``pixels`` is given and the segments are not
    exactly its one-sided, plain boundary.
    """

    def __init__(
        self,
        segments: np.ndarray,
        segment_kinds: np.ndarray | None = None,
        circles: np.ndarray | None = None,
        one_sided: np.ndarray | None = None,
        *,
        cell_m: float = 1.0,
        grid_from_items: int = 256,
        pixels: PixelWalls | None = None,
    ) -> None:
        if not cell_m > 0:
            raise ValueError(f"cell_m must be > 0, got {cell_m!r}")
        self.segments, self.kinds, self.circles, self.one_sided = _as_geometry(
            segments, segment_kinds, circles, one_sided
        )
        self.pixel_scene: PixelScene | None = None
        if pixels is not None:
            if (self.kinds != HIT_SURFACE).any() or not self.one_sided.all():
                raise ValueError("pixel walls are plain one-sided segments only")
            self.pixel_scene = PixelScene(pixels, self.segments, self.circles)
        self.uses_grid = len(self.segments) + len(self.circles) >= grid_from_items
        self._buffers: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if not self.uses_grid:
            return
        c = self.circles
        boxes = np.vstack(
            [self.segments, np.column_stack([c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]])]
        )
        lo = np.minimum(boxes[:, :2], boxes[:, 2:]).min(axis=0) - 1e-6
        hi = np.maximum(boxes[:, :2], boxes[:, 2:]).max(axis=0) + 1e-6
        self.cell_m = float(cell_m)
        self.origin = (float(lo[0]), float(lo[1]))
        self.nx = max(1, int(math.ceil((hi[0] - lo[0]) / cell_m)))
        self.ny = max(1, int(math.ceil((hi[1] - lo[1]) / cell_m)))
        self._seg_start, self._seg_ids = bin_boxes(
            self.segments, *self.origin, cell_m, self.nx, self.ny
        )
        circ_boxes = np.column_stack([c[:, :2] - c[:, 2:3], c[:, :2] + c[:, 2:3]])
        self._circ_start, self._circ_ids = bin_boxes(
            circ_boxes, *self.origin, cell_m, self.nx, self.ny
        )
        self._seg_stamp = np.zeros(len(self.segments), np.int64)
        self._circ_stamp = np.zeros(len(self.circles), np.int64)
        self._cell_stamp = np.zeros(self.nx * self.ny, np.int64)
        self._queue = np.empty(self.nx * self.ny, np.int64)
        self._stamp = 0

    def _fan_buffers(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        if n not in self._buffers:
            self._buffers[n] = (np.empty(n), np.empty(n))
        return self._buffers[n]

    def _cast_into(self, x, y, heading, angle_min, angle_step, max_range, rng, kind, idx) -> None:
        if self.pixel_scene is not None and self.pixel_scene.cast_into(
            x, y, heading + angle_min, angle_step, max_range, rng, kind, idx
        ):
            return
        cos_buf, sin_buf = self._fan_buffers(rng.shape[0])
        if not self.uses_grid:
            _cast_fan_kernel(
                x, y, heading, angle_min, angle_step, max_range, self.segments, self.kinds,
                self.one_sided, self.circles, cos_buf, sin_buf, rng, kind, idx,
            )  # fmt: skip
            return
        self._stamp += 1
        _cast_fan_grid_kernel(
            x, y, heading, angle_min, angle_step, max_range, self.segments, self.kinds,
            self.one_sided, self.circles, self.origin[0], self.origin[1], self.cell_m,
            self.nx, self.ny, self._seg_start, self._seg_ids, self._circ_start,
            self._circ_ids, self._seg_stamp, self._circ_stamp, self._cell_stamp, self._stamp,
            self._queue, cos_buf, sin_buf, rng, kind, idx,
        )  # fmt: skip

    def cast(
        self,
        origin_x_m: float,
        origin_y_m: float,
        heading_rad: float,
        angle_min_rad: float,
        angle_step_rad: float,
        num_beams: int,
        max_range_m: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """One fan (the arguments and results of :func:`cast_fan`)."""
        _check_fan(angle_step_rad, num_beams)
        rng = np.empty(num_beams)
        kind = np.empty(num_beams, dtype=np.int8)
        idx = np.empty(num_beams, dtype=np.int32)
        self._cast_into(
            float(origin_x_m), float(origin_y_m), float(heading_rad), float(angle_min_rad),
            float(angle_step_rad), float(max_range_m), rng, kind, idx,
        )  # fmt: skip
        return rng, kind, idx

    def cast_many(
        self,
        poses_xyt: np.ndarray,
        angle_min_rad: float,
        angle_step_rad: float,
        num_beams: int,
        max_range_m: float,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(P, 3) origins ``[x_m, y_m, heading_rad]``: (P, num_beams) arrays, one core."""
        _check_fan(angle_step_rad, num_beams)
        poses = np.ascontiguousarray(poses_xyt, dtype=np.float64).reshape(-1, 3)
        p = poses.shape[0]
        rng = np.empty((p, num_beams))
        kind = np.empty((p, num_beams), dtype=np.int8)
        idx = np.empty((p, num_beams), dtype=np.int32)
        done = np.zeros(p, dtype=bool)
        if self.pixel_scene is not None:
            done = self.pixel_scene.cast_many_into(
                poses, float(angle_min_rad), float(angle_step_rad), float(max_range_m), rng,
                kind, idx,
            )  # fmt: skip
        for i in np.flatnonzero(~done):
            self._cast_into(
                poses[i, 0], poses[i, 1], poses[i, 2], float(angle_min_rad),
                float(angle_step_rad), float(max_range_m), rng[i], kind[i], idx[i],
            )  # fmt: skip
        return rng, kind, idx
