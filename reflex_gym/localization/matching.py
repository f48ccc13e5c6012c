"""Matching observed reflectors to the map without a prior pose (thesis 3.4, made robust).

Triangle (constellation) matching: every triple of observed reflectors is compared with the
map's triples by their three pairwise distances and their orientation (a rigid motion cannot
mirror a triangle). Each consistent triple gives a pose hypothesis (least-squares rigid fit);
a hypothesis is scored by how many of *all* observations it explains, so missing reflectors
(occluded, out of range) and spurious ones (shiny surfaces) only lower the count. The best
hypothesis wins only if no hypothesis with a clearly different pose explains as many
observations about as well: a symmetric layout is reported as ambiguous, never guessed.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from reflex_gym.geometry import Pose2D, wrap_angle

_SIN_COLLINEAR = math.sin(math.radians(10.0))

__all__ = ["MatchHypothesis", "match_constellation", "poses_differ", "rigid_fit"]


@dataclass(frozen=True)
class MatchHypothesis:
    """A pose and the (observation, map) pairs it explains, with their RMS position error."""

    pose: Pose2D
    pairs: tuple[tuple[int, int], ...]
    rms_m: float


def rigid_fit(src: np.ndarray, dst: np.ndarray) -> Pose2D:
    """The rigid motion ``T`` (no scaling, no mirroring) minimising ``|T(src) - dst|^2``."""
    cs, cd = src.mean(axis=0), dst.mean(axis=0)
    a, b = src - cs, dst - cd
    theta = math.atan2(float(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])), float(np.sum(a * b)))
    c, s = math.cos(theta), math.sin(theta)
    t = cd - np.array([c * cs[0] - s * cs[1], s * cs[0] + c * cs[1]])
    return Pose2D(float(t[0]), float(t[1]), float(wrap_angle(theta)))


def _assign(obs_map: np.ndarray, map_xy: np.ndarray, gate_m: float) -> tuple[tuple[int, int], ...]:
    """Greedy one-to-one nearest assignment of transformed observations within ``gate_m``."""
    d = np.linalg.norm(obs_map[:, None, :] - map_xy[None, :, :], axis=2)
    pairs = []
    used_o, used_m = set(), set()
    for flat in np.argsort(d, axis=None):
        i, j = divmod(int(flat), d.shape[1])
        if d[i, j] > gate_m:
            break
        if i in used_o or j in used_m:
            continue
        pairs.append((i, j))
        used_o.add(i)
        used_m.add(j)
    return tuple(sorted(pairs))


def _cross(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    return float((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))


def match_constellation(
    obs_xy: np.ndarray,
    map_xy: np.ndarray,
    *,
    distance_tolerance_m: float = 0.08,
    max_observations: int = 10,
) -> list[MatchHypothesis]:
    """Pose hypotheses for observations ``obs_xy`` (K, 2, sensor frame) against ``map_xy``.

    Returns distinct hypotheses, best first (most observations explained, then smallest RMS).
    Only the ``max_observations`` nearest observations seed triangles (they are the most
    precise); all observations are scored.
    """
    obs = np.asarray(obs_xy, float).reshape(-1, 2)
    mp = np.asarray(map_xy, float).reshape(-1, 2)
    k, m = len(obs), len(mp)
    if k < 3 or m < 3:
        return []
    tol = distance_tolerance_m
    dmap = np.linalg.norm(mp[:, None, :] - mp[None, :, :], axis=2)
    dobs = np.linalg.norm(obs[:, None, :] - obs[None, :, :], axis=2)
    seeds = np.argsort(np.linalg.norm(obs, axis=1))[:max_observations]
    hyps: dict[tuple[tuple[int, int], ...], MatchHypothesis] = {}
    # map pair candidates for each observed pair distance
    for i, j, n in itertools.combinations(sorted(int(s) for s in seeds), 3):
        cand_ab = np.argwhere(np.abs(dmap - dobs[i, j]) < tol)
        if len(cand_ab) == 0:
            continue
        orient = _cross(obs[i], obs[j], obs[n])
        # nearly collinear (the angle at i under 10 degrees, or over 170): the sign of the
        # orientation is noise, so both are tried; a reversed match then shows up as an
        # equally good rival and the result is ambiguous rather than a guess
        collinear = abs(orient) < _SIN_COLLINEAR * dobs[i, j] * dobs[i, n]
        for a, b in cand_ab:
            if a == b:
                continue
            ok_c = (np.abs(dmap[a] - dobs[i, n]) < tol) & (np.abs(dmap[b] - dobs[j, n]) < tol)
            ok_c[[a, b]] = False
            for c in np.flatnonzero(ok_c):
                if not collinear and (_cross(mp[a], mp[b], mp[c]) > 0) != (orient > 0):
                    continue
                pose = rigid_fit(obs[[i, j, n]], mp[[a, b, c]])
                obs_map = pose.transform_points(obs)
                pairs = _assign(obs_map, mp, 2.0 * tol)
                if len(pairs) < 3 or pairs in hyps:
                    continue
                oi = [p[0] for p in pairs]
                mi = [p[1] for p in pairs]
                pose = rigid_fit(obs[oi], mp[mi])
                err = pose.transform_points(obs[oi]) - mp[mi]
                rms = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
                hyps[pairs] = MatchHypothesis(pose, pairs, rms)
    ranked = sorted(hyps.values(), key=lambda h: (-len(h.pairs), h.rms_m))
    distinct: list[MatchHypothesis] = []
    for h in ranked:
        if all(poses_differ(h.pose, d.pose) for d in distinct):
            distinct.append(h)
    return distinct


def poses_differ(
    a: Pose2D, b: Pose2D, position_m: float = 0.1, heading_rad: float = math.radians(3)
) -> bool:
    """True when two poses are further apart than ``position_m`` or ``heading_rad``."""
    return (
        math.hypot(a.x_m - b.x_m, a.y_m - b.y_m) > position_m
        or abs(float(wrap_angle(a.heading_rad - b.heading_rad))) > heading_rad
    )
