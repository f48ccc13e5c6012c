"""The building blocks the fan casters share (numba, inlined into their kernels): the fast
bearing, the beams of an arc, the fan's beam directions and the exact intersection of one
segment or one reflector with the beams of its arc.

All of a fan's beams share one origin. Angles passed around are relative to the fan's first
beam (``base``, world frame, rad); ranges are metres. Internal to :mod:`reflex_gym.world`.
"""

from __future__ import annotations

import math

import numba

__all__ = ["BEARING_ERROR_RAD", "beams_in_arc", "bearing", "hit_circle", "hit_segment", "init_fan"]

_TWO_PI = 2.0 * math.pi

#: asin(0.5) / 0.5, slightly rounded up
_ASIN_HALF_OVER_HALF = 1.0472

#: the largest error of :func:`bearing`, rad (measured: 1.0e-5; the arcs are widened by it)
BEARING_ERROR_RAD = 2e-5


@numba.njit(cache=True, nogil=True, inline="always")
def bearing(y: float, x: float) -> float:
    """``atan2(y, x)`` to within :data:`BEARING_ERROR_RAD`, several times faster: a segment's
    arc of beams needs its end bearings only roughly, the hit test per beam is exact."""
    ax = abs(x)
    ay = abs(y)
    if ax == 0.0 and ay == 0.0:
        return 0.0
    swap = ay > ax
    a = ax / ay if swap else ay / ax
    s = a * a
    r = ((((0.0208351 * s - 0.085133) * s + 0.180141) * s - 0.3302995) * s + 0.999866) * a
    if swap:
        r = 0.5 * math.pi - r
    if x < 0.0:
        r = math.pi - r
    return -r if y < 0.0 else r


@numba.njit(cache=True, nogil=True, inline="always")
def beams_in_arc(
    lo: float, span: float, inv_step: float, fan_end: float, n: int
) -> tuple[int, int]:
    """Beam indices ``k0..k1`` (empty when k1 < k0) covering the arc ``[lo, lo + span]``.

    Angles are relative to the first beam; one beam of margin each side is included, and the
    caller's exact intersection test rejects the beams that miss.
    """
    hi = lo + span
    if hi < 0.0 or lo > fan_end:
        return 0, -1
    k0 = int(math.floor(lo * inv_step))
    k1 = int(math.ceil(hi * inv_step))
    return max(k0, 0), min(k1, n - 1)


@numba.njit(cache=True, nogil=True, inline="always")
def init_fan(base, angle_step, max_range, cos_buf, sin_buf, range_out, kind_out, index_out):
    n = range_out.shape[0]
    # beam directions by rotation recurrence, re-seeded with exact trig every 32 beams
    cs = math.cos(angle_step)
    ss = math.sin(angle_step)
    c = 1.0
    sn = 0.0
    for k in range(n):
        if k % 32 == 0:
            a = base + angle_step * k
            c = math.cos(a)
            sn = math.sin(a)
        else:
            c, sn = c * cs - sn * ss, sn * cs + c * ss
        cos_buf[k] = c
        sin_buf[k] = sn
        range_out[k] = max_range
        kind_out[k] = -1
        index_out[k] = -1


@numba.njit(cache=True, nogil=True, inline="always")
def hit_segment(
    s, ox, oy, base, inv_step, fan_end, n, max_range, segments, segment_kinds, one_sided,
    cos_buf, sin_buf, range_out, kind_out, index_out,
):  # fmt: skip
    """Intersect segment ``s`` with the beams of its arc (the z-buffer's inner loop)."""
    px = segments[s, 0] - ox
    py = segments[s, 1] - oy
    ex = segments[s, 2] - segments[s, 0]
    ey = segments[s, 3] - segments[s, 1]
    cross_pe = px * ey - py * ex
    if cross_pe == 0.0:
        return  # origin on the segment's line: beams graze it, measure zero
    if one_sided[s] and cross_pe > 0.0:
        return  # back face of a counter-clockwise obstacle: its front face is nearer
    # range cull: distance from origin to the segment
    ee = ex * ex + ey * ey
    if ee > 0.0:
        t = -(px * ex + py * ey) / ee
        if t < 0.0:
            t = 0.0
        elif t > 1.0:
            t = 1.0
        cx = px + t * ex
        cy = py + t * ey
        if cx * cx + cy * cy > max_range * max_range:
            return
    else:
        return
    a1 = bearing(py, px) - base
    a2 = bearing(py + ey, px + ex) - base
    d = a2 - a1
    d = d - _TWO_PI * math.floor((d + math.pi) / _TWO_PI)  # wrap to [-pi, pi)
    if d < 0.0:
        start = a2
        span = -d
    else:
        start = a1
        span = d
    # widen by the bearings' error (the exact test below rejects the beams that miss)
    start -= BEARING_ERROR_RAD
    span += 2.0 * BEARING_ERROR_RAD
    start = start - _TWO_PI * math.floor(start / _TWO_PI)  # [0, 2pi)
    kind = segment_kinds[s]
    for shift in (-_TWO_PI, 0.0):
        k0, k1 = beams_in_arc(start + shift, span, inv_step, fan_end, n)
        for k in range(k0, k1 + 1):
            dx = cos_buf[k]
            dy = sin_buf[k]
            den = dx * ey - dy * ex
            if den == 0.0:
                continue
            r = cross_pe / den
            if r <= 0.0 or r >= range_out[k]:
                continue
            u = (px * dy - py * dx) / den
            if u < 0.0 or u > 1.0:
                continue
            range_out[k] = r
            kind_out[k] = kind
            index_out[k] = s


@numba.njit(cache=True, nogil=True, inline="always")
def hit_circle(
    c, ox, oy, base, inv_step, fan_end, n, max_range, circles, cos_buf, sin_buf, range_out,
    kind_out, index_out,
):  # fmt: skip
    """Intersect reflector ``c`` with the beams of its arc."""
    cx = circles[c, 0] - ox
    cy = circles[c, 1] - oy
    rad = circles[c, 2]
    dist2 = cx * cx + cy * cy
    if dist2 <= rad * rad:
        return  # origin inside the reflector
    dist = math.sqrt(dist2)
    if dist - rad > max_range:
        return
    # the arc is bearing +- asin(rad / dist). asin(v) / v grows with v, so v times its value
    # at 0.5 (or at 1: pi / 2) bounds it without the arcsine; the test per beam is exact
    v = min(rad / dist, 1.0)
    half = v * (_ASIN_HALF_OVER_HALF if v <= 0.5 else 0.5 * math.pi) + BEARING_ERROR_RAD
    start = bearing(cy, cx) - base - half
    start = start - _TWO_PI * math.floor(start / _TWO_PI)  # [0, 2pi)
    cc = dist2 - rad * rad
    for shift in (-_TWO_PI, 0.0):
        k0, k1 = beams_in_arc(start + shift, 2.0 * half, inv_step, fan_end, n)
        for k in range(k0, k1 + 1):
            b = cos_buf[k] * cx + sin_buf[k] * cy
            disc = b * b - cc
            if disc < 0.0 or b <= 0.0:
                continue
            r = b - math.sqrt(disc)
            if r <= 0.0 or r >= range_out[k]:
                continue
            range_out[k] = r
            kind_out[k] = 2
            index_out[k] = c
