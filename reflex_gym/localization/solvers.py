"""Pose from matched reflectors: the thesis's trilateration and a weighted least-squares fit.

Both estimate the *sensor* pose ``(x, y, theta)`` in the map frame from observations
(range ``d_i`` and bearing ``alpha_i`` of reflector ``i`` in the sensor frame) matched to map
positions ``(x_i, y_i)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from reflex_gym.geometry import Pose2D, wrap_angle

__all__ = [
    "FitResult",
    "SolverError",
    "fit_pose_wls",
    "thesis_trilateration",
]


class SolverError(ValueError):
    """The matched reflectors do not determine a pose (too few, or degenerate geometry)."""


@dataclass(frozen=True)
class FitResult:
    """A pose fit: the pose, its covariance, the normalised residuals, iterations used."""

    pose: Pose2D
    covariance: np.ndarray
    residuals: np.ndarray  # (2K,) range then bearing residuals, in sigmas
    iterations: int

    @property
    def residual_rms(self) -> float:
        """RMS of the normalised residuals."""
        return float(np.sqrt(np.mean(self.residuals**2))) if len(self.residuals) else math.nan


def thesis_trilateration(
    map_xy: np.ndarray, ranges_m: np.ndarray, bearings_rad: np.ndarray
) -> Pose2D:
    """The thesis's three-reflector solution, eqs. (3.7)-(3.10).

    Position from the linear system of the range-circle differences 1-2 and 2-3::

        (2x2 - 2x1) xn + (2y2 - 2y1) yn = d1^2 - d2^2 - x1^2 + x2^2 - y1^2 + y2^2
        (2x3 - 2x2) xn + (2y3 - 2y2) yn = d2^2 - d3^2 - x2^2 + x3^2 - y2^2 + y3^2

    heading from reflector 1: ``theta = atan2(y1 - yn, x1 - xn) - alpha_1`` (REP-103 signs).
    """
    m = np.asarray(map_xy, dtype=float).reshape(-1, 2)
    d = np.asarray(ranges_m, dtype=float)
    if len(m) != 3 or len(d) != 3 or len(bearings_rad) != 3:
        raise SolverError("the thesis method takes exactly three reflectors")
    (x1, y1), (x2, y2), (x3, y3) = m
    d1, d2, d3 = d
    a = np.array([[2 * x2 - 2 * x1, 2 * y2 - 2 * y1], [2 * x3 - 2 * x2, 2 * y3 - 2 * y2]])
    b = np.array(
        [
            d1**2 - d2**2 - x1**2 + x2**2 - y1**2 + y2**2,
            d2**2 - d3**2 - x2**2 + x3**2 - y2**2 + y3**2,
        ]
    )
    det = np.linalg.det(a)
    if abs(det) < 1e-6:
        raise SolverError("the three reflectors are collinear: no unique position")
    xn, yn = np.linalg.solve(a, b)
    theta = math.atan2(y1 - yn, x1 - xn) - float(bearings_rad[0])
    return Pose2D(float(xn), float(yn), float(wrap_angle(theta)))


@numba.njit(cache=True, nogil=True)
def _wrap(a: float) -> float:
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@numba.njit(cache=True, nogil=True)
def _normal_equations(x, m, z_r, z_b, s_r, s_b, extra, info, rhs, res, sig):
    """Accumulate H^T W H and H^T W r at ``x``; fill normalised residuals and sigmas."""
    k = m.shape[0]
    info[:, :] = 0.0
    rhs[:] = 0.0
    for i in range(k):
        dx = m[i, 0] - x[0]
        dy = m[i, 1] - x[1]
        q = dx * dx + dy * dy
        r = math.sqrt(q)
        vr = s_r[i] ** 2 + extra[i]
        vb = s_b[i] ** 2 + extra[i] / max(q, 0.01)
        er = z_r[i] - r
        eb = _wrap(z_b[i] - (math.atan2(dy, dx) - x[2]))
        hr0, hr1 = -dx / r, -dy / r
        hb0, hb1, hb2 = dy / q, -dx / q, -1.0
        info[0, 0] += hr0 * hr0 / vr + hb0 * hb0 / vb
        info[0, 1] += hr0 * hr1 / vr + hb0 * hb1 / vb
        info[1, 1] += hr1 * hr1 / vr + hb1 * hb1 / vb
        info[0, 2] += hb0 * hb2 / vb
        info[1, 2] += hb1 * hb2 / vb
        info[2, 2] += hb2 * hb2 / vb
        rhs[0] += hr0 * er / vr + hb0 * eb / vb
        rhs[1] += hr1 * er / vr + hb1 * eb / vb
        rhs[2] += hb2 * eb / vb
        res[i] = er / math.sqrt(vr)
        res[k + i] = eb / math.sqrt(vb)
        sig[i] = vr
        sig[k + i] = vb
    info[1, 0] = info[0, 1]
    info[2, 0] = info[0, 2]
    info[2, 1] = info[1, 2]


@numba.njit(cache=True, nogil=True)
def _solve3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve the 3x3 system ``a x = b`` by cofactors (NaN when singular)."""
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c02 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    det = a[0, 0] * c00 + a[0, 1] * c01 + a[0, 2] * c02
    out = np.empty(3)
    if det == 0.0:
        out[:] = np.nan
        return out
    c10 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c20 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c21 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    out[0] = (c00 * b[0] + c10 * b[1] + c20 * b[2]) / det
    out[1] = (c01 * b[0] + c11 * b[1] + c21 * b[2]) / det
    out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det
    return out


@numba.njit(cache=True, nogil=True)
def inv3(a: np.ndarray) -> tuple[np.ndarray, float]:
    """Inverse of a symmetric 3x3 matrix by cofactors, and its Hadamard ratio
    ``det / prod(diag)`` (1 for a diagonal matrix, 0 for a singular one)."""
    out = np.empty((3, 3))
    out[0, 0] = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    out[0, 1] = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    out[0, 2] = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    out[1, 0] = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    out[1, 1] = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    out[1, 2] = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    out[2, 0] = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    out[2, 1] = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    out[2, 2] = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * out[0, 0] + a[0, 1] * out[1, 0] + a[0, 2] * out[2, 0]
    diag = a[0, 0] * a[1, 1] * a[2, 2]
    if det == 0.0 or diag <= 0.0:
        out[:, :] = np.nan
        return out, 0.0
    for r in range(3):
        for c in range(3):
            out[r, c] /= det
    return out, det / diag


@numba.njit(cache=True, nogil=True)
def _gauss_newton(m, z_r, z_b, s_r, s_b, extra, x0, prior_info, has_prior, max_iterations):
    k = m.shape[0]
    x = x0.copy()
    info = np.zeros((3, 3))
    rhs = np.zeros(3)
    res = np.zeros(2 * k)
    sig = np.zeros(2 * k)
    it = 0
    for it in range(1, max_iterations + 1):  # noqa: B007
        _normal_equations(x, m, z_r, z_b, s_r, s_b, extra, info, rhs, res, sig)
        if has_prior:
            e = x0 - x
            e[2] = _wrap(e[2])
            for r in range(3):
                for c in range(3):
                    info[r, c] += prior_info[r, c]
                    rhs[r] += prior_info[r, c] * e[c]
        step = _solve3(info, rhs)
        x += step
        x[2] = _wrap(x[2])
        if abs(step[0]) < 1e-7 and abs(step[1]) < 1e-7 and abs(step[2]) < 1e-8:
            break
    _normal_equations(x, m, z_r, z_b, s_r, s_b, extra, info, rhs, res, sig)
    if has_prior:
        for r in range(3):
            for c in range(3):
                info[r, c] += prior_info[r, c]
    cov, ratio = inv3(info)
    return x, cov, ratio, res, it


@numba.njit(cache=True, nogil=True)
def robust_fit_kernel(
    map_xy,
    map_var,
    rng,
    brg,
    s_r,
    s_b,
    pair_obs,
    pair_map,
    x0,
    prior_info,
    has_prior,
    residual_chi2,
    min_keep,
    max_iterations,
):
    """Fit, drop the worst observation while its chi2 (range + bearing) > ``residual_chi2``
    and more than ``min_keep`` remain, refit. Returns (x, cov, ratio, keep, chi2, iterations);
    ``ratio`` 0 flags a degenerate system."""
    n = pair_obs.shape[0]
    keep = np.ones(n, dtype=np.bool_)
    chi2 = np.zeros(n)
    x = x0.copy()
    cov = np.full((3, 3), np.nan)
    ratio = 0.0
    it = 0
    while True:
        k = 0
        for i in range(n):
            if keep[i]:
                k += 1
        m = np.empty((k, 2))
        zr = np.empty(k)
        zb = np.empty(k)
        sr = np.empty(k)
        sb = np.empty(k)
        ex = np.empty(k)
        idx = np.empty(k, dtype=np.int64)
        c = 0
        for i in range(n):
            if keep[i]:
                o, j = pair_obs[i], pair_map[i]
                m[c, 0] = map_xy[j, 0]
                m[c, 1] = map_xy[j, 1]
                zr[c], zb[c], sr[c], sb[c], ex[c] = rng[o], brg[o], s_r[o], s_b[o], map_var[j]
                idx[c] = i
                c += 1
        for i in range(k):
            if (m[i, 0] - x0[0]) ** 2 + (m[i, 1] - x0[1]) ** 2 < 1e-12:
                return x, cov, 0.0, keep, chi2, 0
        x, cov, ratio, res, it = _gauss_newton(
            m, zr, zb, sr, sb, ex, x0, prior_info, has_prior, max_iterations
        )
        if not ratio > 1e-10:
            return x, cov, 0.0, keep, chi2, it
        worst = -1
        worst_v = -1.0
        for i in range(k):
            v = res[i] ** 2 + res[k + i] ** 2
            chi2[idx[i]] = v
            if v > worst_v:
                worst_v = v
                worst = i
        if worst >= 0 and worst_v > residual_chi2 and k > min_keep:
            keep[idx[worst]] = False
            chi2[idx[worst]] = worst_v
            continue
        return x, cov, ratio, keep, chi2, it


def fit_pose_wls(
    map_xy: np.ndarray,
    ranges_m: np.ndarray,
    bearings_rad: np.ndarray,
    range_sigma_m: np.ndarray,
    bearing_sigma_rad: np.ndarray,
    initial: Pose2D,
    *,
    map_sigma_m: np.ndarray | None = None,
    prior_covariance: np.ndarray | None = None,
    max_iterations: int = 10,
) -> FitResult:
    """Weighted least squares (Gauss-Newton) on every matched range and bearing.

    ``map_sigma_m`` (K,) adds each map position's uncertainty to its range and bearing
    variances. With ``prior_covariance``, ``initial`` is also a prior with that covariance
    (the iterated EKF update); then any number of reflectors works, else at least two
    (four equations for three unknowns).
    """
    m = np.ascontiguousarray(map_xy, dtype=float).reshape(-1, 2)
    k = len(m)
    if k < 2 and prior_covariance is None:
        raise SolverError("at least two reflectors are needed for a range-bearing fit")
    arrays = [
        np.ascontiguousarray(a, dtype=float).reshape(k)
        for a in (ranges_m, bearings_rad, range_sigma_m, bearing_sigma_rad)
    ]
    extra = (
        np.zeros(k)
        if map_sigma_m is None
        else np.ascontiguousarray(map_sigma_m, float).reshape(k) ** 2
    )
    if prior_covariance is None:
        prior_info, has_prior = np.zeros((3, 3)), False
    else:
        prior_info, ratio = inv3(np.ascontiguousarray(prior_covariance, dtype=float))
        has_prior = True
        if not ratio > 0:
            raise SolverError("the prior covariance is singular")
    if np.min(np.hypot(m[:, 0] - initial.x_m, m[:, 1] - initial.y_m), initial=np.inf) < 1e-6:
        raise SolverError("a matched reflector lies at the sensor position")
    x, cov, ratio, res, it = _gauss_newton(
        m, *arrays, extra, initial.as_array(), prior_info, has_prior, max_iterations
    )
    if not (np.isfinite(x).all() and ratio > 1e-10):
        raise SolverError("degenerate reflector geometry")
    return FitResult(Pose2D(float(x[0]), float(x[1]), float(x[2])), cov, res, it)
