"""Exact ray casting on a raster of solid pixels (map-derived worlds).

A world made from a map (:func:`reflex_gym.world.rosmap.world_from_solid`) has as walls the
exact boundaries between its solid and free pixels: thousands of short segments on a SLAM
map's ragged edges. Casting against those segments costs what their number does; casting on
the pixels themselves costs what the beam's length does, and a beam can cross a whole
free square in one step:

- For every free pixel and each of the four quadrants of direction, :func:`quadrant_squares`
  stores the side ``Q`` of the largest square of free pixels that has the pixel as its corner
  and extends into that quadrant (the classic largest-square recurrence, one pass per
  quadrant; solid pixels have ``Q = 0``).
- A beam in pixel ``(ix, iy)`` heading into quadrant ``q`` is inside that free square, so it
  reaches the square's far side without meeting anything: one step to the nearer of the two
  far lattice lines, ``ix + Q`` (or ``ix - Q + 1``) and ``iy + Q`` (or ``iy - Q + 1``). The
  pixel beyond is read next; ``Q = 0`` there means the beam entered a solid pixel through a
  lattice line at exactly that range, which is the front face of the boundary segment the
  segment caster would hit. So the ranges equal the segment caster's to rounding (about
  1e-12 m), and the hit's segment index comes from a table of which segment each lattice
  edge belongs to.
- The raster is padded with one ring of solid pixels, as :func:`boundary_segments` pads it,
  so a beam never leaves the array. All the beams of a fan advance together one step at a
  time (a "wavefront"), which lets the processor overlap the beams' independent steps; the
  beams still in flight are kept packed at the front of small scratch arrays, and the side of
  the square of the pixel a step enters is read with that step (it is also the test for
  entering a solid pixel, whose squares are 0), so a step reads the raster once.

Reflectors (circles) are intersected after the walls, exactly, each with the beams of its
arc (:func:`reflex_gym.world.fan_kernels.hit_circle`); the ones out of sight are passed over
first by a cheap test (:func:`_hit_visible_circles`). A beam that passes exactly through
a pixel corner may miss that corner where the segment caster, whose segment ends are
inclusive, touches it: a set of measure zero.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numba
import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.world.fan_kernels import hit_circle, init_fan

__all__ = ["PixelScene", "PixelWalls", "quadrant_squares"]

#: the largest square side stored per pixel and quadrant (uint8); bigger squares are capped,
#: which only shortens a step
_MAX_SQUARE = 255

#: how far past a lattice crossing (pixels) the next pixel is read: far above the rounding of
#: a crossing's coordinates (about 1e-13 pixel), far below anything a scan resolves
_PAST_CROSSING = 1e-7

#: beams per group whose bounding box a reflector is tested against before its exact test
_BEAMS_PER_BOX = 64


@dataclass(frozen=True, eq=False)
class PixelWalls:
    """The solid pixels a world's walls are the boundary of.

    Attributes:
        solid: (H, W) bool, rows growing with y (``solid[iy, ix]``); outside the raster counts
            as solid (the convention of :func:`reflex_gym.world.rosmap.boundary_segments`).
        frame: where the pixels lie in the world frame (metres).
    """

    solid: np.ndarray
    frame: GridFrame

    def __post_init__(self) -> None:
        solid = np.ascontiguousarray(self.solid, dtype=bool)
        if solid.ndim != 2 or solid.shape != (self.frame.height_cells, self.frame.width_cells):
            raise ValueError(
                f"solid must be (H, W) = ({self.frame.height_cells}, {self.frame.width_cells}), "
                f"got {solid.shape}"
            )
        solid.setflags(write=False)
        object.__setattr__(self, "solid", solid)

    @cached_property
    def padded_solid(self) -> np.ndarray:
        """(H + 2, W + 2) bool: the raster with one ring of solid pixels around it."""
        padded = np.ones((self.solid.shape[0] + 2, self.solid.shape[1] + 2), dtype=bool)
        padded[1:-1, 1:-1] = self.solid
        padded.setflags(write=False)
        return padded

    @cached_property
    def squares(self) -> np.ndarray:
        """(H + 2, W + 2, 4) uint8: :func:`quadrant_squares` of :attr:`padded_solid`
        (computed once per raster)."""
        return quadrant_squares(self.padded_solid)

    @cached_property
    def boundary_edge_count(self) -> int:
        """How many pixel edges separate a solid pixel (or the outside) from a free one: the
        total length of the boundary segments in pixels."""
        padded = self.padded_solid
        return int(
            np.count_nonzero(padded[1:, :] != padded[:-1, :])
            + np.count_nonzero(padded[:, 1:] != padded[:, :-1])
        )


@numba.njit(cache=True, nogil=True)
def _quadrant_squares_kernel(solid: np.ndarray, out: np.ndarray) -> None:
    h, w = solid.shape
    for q in range(4):
        sx = -1 if q & 1 else 1
        sy = -1 if q & 2 else 1
        for jy in range(h):
            iy = h - 1 - jy if sy > 0 else jy
            ny = iy + sy
            for jx in range(w):
                ix = w - 1 - jx if sx > 0 else jx
                if solid[iy, ix]:
                    out[iy, ix, q] = 0
                    continue
                nx = ix + sx
                a = out[ny, ix, q] if 0 <= ny < h else 0
                b = out[iy, nx, q] if 0 <= nx < w else 0
                c = out[ny, nx, q] if 0 <= ny < h and 0 <= nx < w else 0
                m = min(a, min(b, c)) + 1
                out[iy, ix, q] = m if m < _MAX_SQUARE else _MAX_SQUARE


def quadrant_squares(solid: np.ndarray) -> np.ndarray:
    """(H, W, 4) uint8: for every pixel and quadrant ``q`` (bit 0: towards -x, bit 1: towards
    -y), the side in pixels of the largest square of free pixels with this pixel as its
    corner that extends into the quadrant; 0 on solid pixels, capped at 255. Pixels beyond
    the array count as solid."""
    s = np.ascontiguousarray(solid, dtype=bool)
    if s.ndim != 2:
        raise ValueError(f"solid must be 2-D, got shape {s.shape}")
    out = np.zeros((*s.shape, 4), dtype=np.uint8)
    _quadrant_squares_kernel(s, out)
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _own_run(table, line, a, b, s) -> bool:
    """Mark the edges ``min(a, b) .. max(a, b) - 1`` along lattice line ``line`` of
    ``table`` (lines by edges) as segment ``s``'s; False when they lie outside it."""
    lo = min(a, b)
    hi = max(a, b)
    if line < 0 or line >= table.shape[0] or lo < 0 or hi > table.shape[1]:
        return False
    for e in range(lo, hi):
        table[line, e] = s
    return True


@numba.njit(cache=True, nogil=True)
def _edge_tables_kernel(segments, x0, y0, res, h_lines, v_lines) -> int:
    """Fill the owner tables of the lattice edges (padded coordinates); returns how many
    segments were not axis-aligned runs on the lattice (0 for a pixel world)."""
    bad = 0
    for s in range(segments.shape[0]):
        ax = (segments[s, 0] - x0) / res + 1.0
        ay = (segments[s, 1] - y0) / res + 1.0
        bx = (segments[s, 2] - x0) / res + 1.0
        by = (segments[s, 3] - y0) / res + 1.0
        rax = round(ax)
        ray = round(ay)
        rbx = round(bx)
        rby = round(by)
        if max(abs(ax - rax), abs(ay - ray), abs(bx - rbx), abs(by - rby)) > 1e-6:
            bad += 1
            continue
        iax = int(rax)
        iay = int(ray)
        ibx = int(rbx)
        iby = int(rby)
        if iay == iby and iax != ibx:  # horizontal: line y = iay, columns between
            bad += not _own_run(h_lines, iay, iax, ibx, s)
        elif iax == ibx and iay != iby:  # vertical: line x = iax, rows between
            bad += not _own_run(v_lines.T, iax, iay, iby, s)
        else:
            bad += 1
    return bad


@numba.njit(cache=True, nogil=True, error_model="numpy")
def _cast_pixels_kernel(
    ox, oy, base, step, max_range, squares, h_lines, v_lines, x0, y0, res, circles,
    work_f, work_i, range_out, kind_out, index_out,
):  # fmt: skip
    """One fan on the padded raster; ``work_f`` (6, n) float64 and ``work_i`` (5, n) int64
    are scratch (small, so they stay in the first-level cache).
    Returns False (and casts nothing) when the origin is not in a free pixel."""
    n = range_out.shape[0]
    hp = squares.shape[0]
    wp = squares.shape[1]
    gx = (ox - x0) / res + 1.0  # padded pixel units, >= 0 inside the array
    gy = (oy - y0) / res + 1.0
    if not (1.0 <= gx < wp - 1.0 and 1.0 <= gy < hp - 1.0):
        return False
    ix0 = int(gx)
    iy0 = int(gy)
    if squares[iy0, ix0, 0] == 0:
        return False
    flat = squares.ravel()
    t_max = max_range / res
    dxs = work_f[0]  # by beam (the reflectors' pass reads them)
    dys = work_f[1]
    # the beams still in flight, packed at the front in the order they were cast: direction,
    # its inverse, pixel, quadrant, beam index and the free square's side in that pixel
    # (read with the step that entered it: a solid pixel has 0 in every quadrant)
    f_dx = work_f[2]
    f_dy = work_f[3]
    f_inv_x = work_f[4]
    f_inv_y = work_f[5]
    f_ix = work_i[0]
    f_iy = work_i[1]
    f_q = work_i[2]
    f_beam = work_i[3]
    f_side = work_i[4]
    init_fan(base, step, max_range, dxs, dys, range_out, kind_out, index_out)
    for k in range(n):
        dx = dxs[k]
        dy = dys[k]
        f_dx[k] = dx
        f_dy[k] = dy
        f_inv_x[k] = 1.0 / dx if dx != 0.0 else 1e300
        f_inv_y[k] = 1.0 / dy if dy != 0.0 else 1e300
        q = (1 if dx < 0.0 else 0) + (2 if dy < 0.0 else 0)
        f_q[k] = q
        f_ix[k] = ix0
        f_iy[k] = iy0
        f_beam[k] = k
        f_side[k] = squares[iy0, ix0, q]
    remaining = n
    while remaining > 0:  # one step of every beam still in flight (written without branches
        kept = 0  # on the beam's direction: they cost more than the arithmetic)
        for a in range(remaining):
            ix = f_ix[a]
            iy = f_iy[a]
            q = f_q[a]
            dx = f_dx[a]
            dy = f_dy[a]
            side = f_side[a]
            sx = 1 - 2 * (q & 1)
            sy = 1 - (q & 2)
            # the pixels beyond the free square along x and y, and the lattice lines
            # x = bx, y = by between them and the square
            beyond_x = ix + sx * side
            beyond_y = iy + sy * side
            bx = beyond_x + (sx < 0)
            by = beyond_y + (sy < 0)
            tx = (bx - gx) * f_inv_x[a]
            ty = (by - gy) * f_inv_y[a]
            x_first = tx < ty
            t = min(tx, ty)
            if t >= t_max:
                continue  # nothing within range
            # the pixel across the other axis, read a hair (1e-7 pixel) past the crossing:
            # where that is a lattice corner, the pixel the beam moves into, not one it
            # only touches (from which it would step back across the corner, for ever)
            t_past = t + _PAST_CROSSING
            cross_x = int(gx + t_past * dx)
            cross_y = int(gy + t_past * dy)
            ix = beyond_x if x_first else cross_x
            iy = cross_y if x_first else beyond_y
            side = np.int64(flat[np.uint64((iy * wp + ix) * 4 + q)])
            if side == 0:  # entered a solid pixel at t
                k = f_beam[a]
                range_out[k] = t * res
                kind_out[k] = 0
                index_out[k] = v_lines[iy, bx] if x_first else h_lines[by, ix]
                continue
            f_ix[kept] = ix
            f_iy[kept] = iy
            f_q[kept] = q
            f_dx[kept] = dx
            f_dy[kept] = dy
            f_inv_x[kept] = f_inv_x[a]
            f_inv_y[kept] = f_inv_y[a]
            f_beam[kept] = f_beam[a]
            f_side[kept] = side
            kept += 1
        remaining = kept
    _hit_visible_circles(
        ox, oy, base, step, max_range, circles, dxs, dys, range_out, kind_out, index_out
    )
    return True


@numba.njit(cache=True, nogil=True)
def _cast_pixels_many_kernel(
    poses, angle_min, step, max_range, squares, h_lines, v_lines, x0, y0, res, circles,
    work_f, work_i, range_out, kind_out, index_out, done,
):  # fmt: skip
    """:func:`_cast_pixels_kernel` for each row ``[x, y, heading]`` of ``poses``; ``done[i]``
    says whether fan ``i`` was cast (its origin in a free pixel)."""
    for i in range(poses.shape[0]):
        done[i] = _cast_pixels_kernel(
            poses[i, 0], poses[i, 1], poses[i, 2] + angle_min, step, max_range, squares,
            h_lines, v_lines, x0, y0, res, circles, work_f, work_i, range_out[i], kind_out[i],
            index_out[i],
        )  # fmt: skip


@numba.njit(cache=True, nogil=True, inline="always")
def _hit_visible_circles(
    ox, oy, base, step, max_range, circles, dxs, dys, range_out, kind_out, index_out
):  # fmt: skip
    """The reflectors, exactly, after the walls. A beam lies in the box of the origin and its
    end, so a reflector that overlaps no group's box of :data:`_BEAMS_PER_BOX` beams cannot
    be hit and is passed over without its exact test (most of a floor's are out of sight)."""
    n = range_out.shape[0]
    n_groups = (n + _BEAMS_PER_BOX - 1) // _BEAMS_PER_BOX
    boxes = np.empty((n_groups + 1, 4))  # row n_groups: the box of them all
    boxes[n_groups, 0] = boxes[n_groups, 1] = ox
    boxes[n_groups, 2] = boxes[n_groups, 3] = oy
    for g in range(n_groups):
        x_lo = x_hi = ox
        y_lo = y_hi = oy
        for k in range(g * _BEAMS_PER_BOX, min(n, (g + 1) * _BEAMS_PER_BOX)):
            ex = ox + range_out[k] * dxs[k]
            ey = oy + range_out[k] * dys[k]
            x_lo = min(x_lo, ex)
            x_hi = max(x_hi, ex)
            y_lo = min(y_lo, ey)
            y_hi = max(y_hi, ey)
        boxes[g, 0] = x_lo
        boxes[g, 1] = x_hi
        boxes[g, 2] = y_lo
        boxes[g, 3] = y_hi
        boxes[n_groups, 0] = min(boxes[n_groups, 0], x_lo)
        boxes[n_groups, 1] = max(boxes[n_groups, 1], x_hi)
        boxes[n_groups, 2] = min(boxes[n_groups, 2], y_lo)
        boxes[n_groups, 3] = max(boxes[n_groups, 3], y_hi)
    fan_end = step * (n - 1)
    inv_step = 1.0 / step
    for ci in range(circles.shape[0]):
        cx = circles[ci, 0]
        cy = circles[ci, 1]
        rad = circles[ci, 2]
        seen = False
        for g in range(n_groups, -1, -1):  # the box of them all first
            outside = (
                cx + rad < boxes[g, 0]
                or cx - rad > boxes[g, 1]
                or cy + rad < boxes[g, 2]
                or cy - rad > boxes[g, 3]
            )
            if g == n_groups:
                if outside:
                    break
            elif not outside:
                seen = True
                break
        if seen:
            hit_circle(
                ci, ox, oy, base, inv_step, fan_end, n, max_range, circles, dxs, dys,
                range_out, kind_out, index_out,
            )  # fmt: skip


class PixelScene:
    """A world's walls as :class:`PixelWalls` plus its reflectors, ready to cast on.

    ``segments`` must be exactly the boundary of ``pixels`` (the walls of a world made by
    :func:`reflex_gym.world.rosmap.world_from_solid`): every segment an axis-aligned run on
    the pixel lattice, together covering each boundary edge once. That is checked here, and a
    :class:`ValueError` says which part failed; the segment indices reported for hits are
    positions in ``segments``.
    """

    def __init__(self, pixels: PixelWalls, segments: np.ndarray, circles: np.ndarray) -> None:
        f = pixels.frame
        self.pixels = pixels
        self.circles = np.ascontiguousarray(circles, dtype=np.float64).reshape(-1, 3)
        self.squares = pixels.squares
        hp, wp = pixels.padded_solid.shape
        self.h_lines = np.full((hp + 1, wp), -1, dtype=np.int32)
        self.v_lines = np.full((hp, wp + 1), -1, dtype=np.int32)
        seg = np.ascontiguousarray(segments, dtype=np.float64).reshape(-1, 4)
        bad = _edge_tables_kernel(
            seg, f.origin_x_m, f.origin_y_m, f.resolution_m, self.h_lines, self.v_lines
        )
        if bad:
            raise ValueError(
                f"{bad} of {len(seg)} segments are not runs of pixel edges of the "
                f"{f.width_cells} x {f.height_cells} raster at {f.resolution_m} m"
            )
        covered = int(np.count_nonzero(self.h_lines >= 0) + np.count_nonzero(self.v_lines >= 0))
        if covered != pixels.boundary_edge_count:
            raise ValueError(
                f"the segments cover {covered} pixel edges, the raster's solid/free boundary "
                f"has {pixels.boundary_edge_count}: they are not its walls"
            )
        self.origin = (float(f.origin_x_m), float(f.origin_y_m))
        self.resolution_m = float(f.resolution_m)
        self._work: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def _work_for(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The kernel's scratch arrays for fans of ``n`` beams, made once."""
        if n not in self._work:
            self._work[n] = (np.empty((6, n)), np.empty((5, n), dtype=np.int64))
        return self._work[n]

    def cast_into(
        self,
        x: float,
        y: float,
        base: float,
        angle_step: float,
        max_range: float,
        range_out: np.ndarray,
        kind_out: np.ndarray,
        index_out: np.ndarray,
    ) -> bool:
        """Cast the fan whose first beam points at ``base`` (world frame, rad) from ``(x, y)``
        (metres) into the output arrays; False when the origin is not in a free pixel (then
        nothing is written)."""
        work_f, work_i = self._work_for(range_out.shape[0])
        ok = _cast_pixels_kernel(
            x, y, base, angle_step, max_range, self.squares, self.h_lines, self.v_lines,
            self.origin[0], self.origin[1], self.resolution_m, self.circles, work_f, work_i,
            range_out, kind_out, index_out,
        )  # fmt: skip
        return bool(ok)

    def cast_many_into(
        self,
        poses_xyt: np.ndarray,
        angle_min: float,
        angle_step: float,
        max_range: float,
        range_out: np.ndarray,
        kind_out: np.ndarray,
        index_out: np.ndarray,
    ) -> np.ndarray:
        """:meth:`cast_into` for (P, 3) sensor poses ``[x_m, y_m, heading_rad]`` (world frame)
        into (P, n) outputs, in one call; returns (P,) bool, False where the origin is not in
        a free pixel (that row is not written)."""
        work_f, work_i = self._work_for(range_out.shape[1])
        done = np.zeros(poses_xyt.shape[0], dtype=np.bool_)
        _cast_pixels_many_kernel(
            poses_xyt, angle_min, angle_step, max_range, self.squares, self.h_lines,
            self.v_lines, self.origin[0], self.origin[1], self.resolution_m, self.circles,
            work_f, work_i, range_out, kind_out, index_out, done,
        )  # fmt: skip
        return done
