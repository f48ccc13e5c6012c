"""Reflector observations from the S300's reflector bits (thesis 3.4).

Neighbouring beams that carry the reflector bit form one observation (thesis). A group is
split where the range jumps (two reflectors behind each other in bearing), and refused when
its width cannot be a cylinder of the configured diameter at that range: shiny surfaces also
set the bit, and give groups far wider (a polished panel) or narrower (a glint) than a
reflector.

Centre estimation, ``method="corrected"`` (default). An ideal beam flags the reflector when it
passes through the cylinder's angular extent ``[beta - h, beta + h]``, ``h = asin(R / D)``. The
first flagged beam ``a_f`` and the last ``a_l`` therefore bound the centre bearing:
``beta`` lies in ``(a_f + h - s, a_f + h]`` and in ``[a_l - h, a_l - h + s)`` (``s`` the beam
step), and the estimate is the middle of the two intervals' intersection, narrower than a
beam step. Each beam's range ``r_k`` to the surface then gives the centre distance
``D_k = r_k cos(d_k) + sqrt(R^2 - r_k^2 sin^2(d_k))``, ``d_k = a_k - beta``; ``D`` is their mean.

``method="thesis"``: the plain reading of the thesis, the mean bearing and the mean range of
the group's beams (the range to the reflector's front surface, no diameter correction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from reflex_gym.localization.types import ObservationTable
from reflex_gym.scan import S300_ANGLE_STEP_RAD, S300_ANGLES_RAD, S300_MAX_RANGE_M, Scan
from reflex_gym.world.model import DEFAULT_REFLECTOR_DIAMETER_M

__all__ = ["ExtractionConfig", "ExtractionResult", "extract_reflectors"]


@dataclass(frozen=True)
class ExtractionConfig:
    """Parameters of :func:`extract_reflectors`.

    Attributes:
        diameter_m: reflector diameter (the thesis's 8 cm cylinders).
        method: ``"corrected"`` (default) or ``"thesis"`` centre estimation.
        range_noise_sigma_m: the scanner's range noise, for the observation's sigma.
        split_jump_m: a range step between neighbouring flagged beams larger than this splits
            the group.
        extra_beams: how many beams more, or fewer, than a cylinder of ``diameter_m`` at the
            group's range can cover the group may have before it is refused.
        max_range_m: groups beyond this are ignored.
    """

    diameter_m: float = DEFAULT_REFLECTOR_DIAMETER_M
    method: str = "corrected"
    range_noise_sigma_m: float = 0.01
    split_jump_m: float = 0.10
    extra_beams: int = 1
    max_range_m: float = S300_MAX_RANGE_M

    def __post_init__(self) -> None:
        if self.method not in ("corrected", "thesis"):
            raise ValueError(f"method must be 'corrected' or 'thesis', got {self.method!r}")
        if not (self.diameter_m > 0 and math.isfinite(self.diameter_m)):
            raise ValueError(f"diameter_m must be > 0, got {self.diameter_m}")


@dataclass(frozen=True)
class ExtractionResult:
    """Observations accepted, and flagged groups refused with the reason.

    Attributes:
        observations: the accepted reflector observations (a sequence, also as columns).
        rejected: ``(first beam, last beam, reason)`` of each refused group.
    """

    observations: ObservationTable
    rejected: tuple[tuple[int, int, str], ...]


_PROFILE_SAMPLES = 21
_ACCEPTED, _TOO_CLOSE, _TOO_WIDE, _TOO_NARROW = 0, 1, 2, 3


@numba.njit(cache=True, nogil=True)
def _profile_cost(angles, r, radius, bearing, var):
    """Centre distance implied by the beams for ``bearing``, and the range misfit cost."""
    n = r.shape[0]
    dist = 0.0
    for k in range(n):
        d = angles[k] - bearing
        inside = radius * radius - (r[k] * math.sin(d)) ** 2
        dist += r[k] * math.cos(d) + math.sqrt(max(inside, 0.0))
    dist /= n
    cost = 0.0
    for k in range(n):
        d = angles[k] - bearing
        inside = radius * radius - (dist * math.sin(d)) ** 2
        model = dist * math.cos(d) - math.sqrt(max(inside, 0.0))
        cost += (r[k] - model) ** 2
    return dist, cost / (2.0 * var)


@numba.njit(cache=True, nogil=True)
def _extract_kernel(
    reflector,
    ranges,
    angles,
    max_range,
    radius,
    step,
    split_jump,
    extra_beams,
    thesis,
    sigma,
    out,
    rej,
    codes,
):
    """Accepted groups go to ``out`` rows [range, bearing, first, last, range_sigma,
    bearing_sigma], refused ones to ``rej`` rows [range, first, last] with ``codes``;
    returns (accepted, refused)."""
    n_beams = reflector.shape[0]
    flags = np.empty(n_beams, dtype=np.bool_)
    for k in range(n_beams):
        flags[k] = reflector[k] and ranges[k] <= max_range
    var = sigma * sigma + 0.01 * 0.01 / 12.0
    count = 0
    n_rej = 0
    k = 0
    costs = np.empty(_PROFILE_SAMPLES)
    cands = np.empty(_PROFILE_SAMPLES)
    while k < n_beams:
        if not flags[k]:
            k += 1
            continue
        a = k
        while k + 1 < n_beams and flags[k + 1] and abs(ranges[k + 1] - ranges[k]) <= split_jump:
            k += 1
        b = k
        k += 1
        n = b - a + 1
        r = ranges[a : b + 1]
        ang = angles[a : b + 1]
        d_guess = np.median(r) + radius
        code = _ACCEPTED
        half = 0.0
        if d_guess <= radius * 1.5:
            code = _TOO_CLOSE
        else:
            half = math.asin(min(radius / d_guess, 1.0))
            expected = 2.0 * half / step
            if n > math.floor(expected) + 1 + extra_beams:
                code = _TOO_WIDE
            elif n < math.floor(expected) - extra_beams:
                code = _TOO_NARROW
        if code != _ACCEPTED:
            rej[n_rej, 0] = d_guess
            rej[n_rej, 1] = a
            rej[n_rej, 2] = b
            codes[n_rej] = code
            n_rej += 1
            continue
        out[count, 2] = a
        out[count, 3] = b
        if thesis:
            bearing = np.mean(ang)
            dist = np.mean(r)
            b_sigma = step / math.sqrt(12.0)
        else:
            lo = max(ang[0] + half - step, ang[-1] - half)
            hi = min(ang[0] + half, ang[-1] - half + step)
            if hi < lo:  # inconsistent with an ideal cylinder (occluded edge): fall back
                lo = ang[0] - 0.5 * step
                hi = ang[-1] + 0.5 * step
            best = 1e300
            for i in range(_PROFILE_SAMPLES):
                cands[i] = lo + (hi - lo) * i / (_PROFILE_SAMPLES - 1)
                _, c = _profile_cost(ang, r, radius, cands[i], var)
                costs[i] = c
                best = min(best, c)
            wsum = 0.0
            bearing = 0.0
            for i in range(_PROFILE_SAMPLES):
                costs[i] = math.exp(-(costs[i] - best))
                wsum += costs[i]
                bearing += costs[i] * cands[i]
            bearing /= wsum
            spread = 0.0
            for i in range(_PROFILE_SAMPLES):
                spread += costs[i] * (cands[i] - bearing) ** 2
            b_sigma = max(math.sqrt(spread / wsum), (hi - lo) / _PROFILE_SAMPLES)
            dist, _ = _profile_cost(ang, r, radius, bearing, var)
        out[count, 0] = dist
        out[count, 1] = bearing
        out[count, 4] = math.sqrt(var) / math.sqrt(n)
        out[count, 5] = b_sigma
        count += 1
    return count, n_rej


def extract_reflectors(scan: Scan, config: ExtractionConfig | None = None) -> ExtractionResult:
    """Find reflector observations in ``scan`` (sensor frame).

    The centre estimation: for the default method, the bearing is the likelihood-weighted
    mean over the feasible interval (21 samples) of the misfit between the beams' ranges and
    those a cylinder centred there would give; the sigma is the likelihood's spread.
    """
    cfg = config or ExtractionConfig()
    out = np.empty((271, 6))  # at most one group per two beams
    rej = np.empty((271, 3))
    codes = np.empty(271, dtype=np.int8)
    count, n_rej = _extract_kernel(
        scan.reflector,
        scan.ranges_m,
        S300_ANGLES_RAD,
        cfg.max_range_m,
        cfg.diameter_m / 2.0,
        S300_ANGLE_STEP_RAD,
        cfg.split_jump_m,
        cfg.extra_beams,
        cfg.method == "thesis",
        cfg.range_noise_sigma_m,
        out,
        rej,
        codes,
    )
    rejected = []
    if n_rej:
        size = f"{cfg.diameter_m * 100:.0f} cm"
        for (dist, a, b), code in zip(rej[:n_rej].tolist(), codes[:n_rej].tolist(), strict=True):
            a, b = int(a), int(b)
            if code == _TOO_CLOSE:
                rejected.append((a, b, "too close to be a reflector"))
            else:
                what = "wide" if code == _TOO_WIDE else "narrow"
                rejected.append(
                    (a, b, f"{b - a + 1} beams: too {what} for a {size} reflector at {dist:.2f} m")
                )
    return ExtractionResult(ObservationTable(out[:count]), tuple(rejected))
