"""Aggregate scores with their uncertainty (``reflex evaluate``'s second table).

Scores are arrays of shape ``(runs, worlds)``: one row per training seed of a learned agent
(one row for a scripted one), one column per world of the suite. Following Agarwal et al.,
"Deep RL at the edge of the statistical precipice" (NeurIPS 2021; the ``rliable`` library):

* the **interquartile mean** (IQM): the mean of the middle 50 % of all runs x worlds scores
  (a quarter cut at each end), robust to a few outlying worlds yet using half the data;
* **95 % bootstrap intervals** by resampling worlds with replacement and, within each drawn
  world, runs with replacement (a hierarchical bootstrap: the worlds are a sample of the
  floors an agent will meet, the seeds a sample of the trainings it could have had);
* **paired ratios** of two agents on the same worlds (the same worlds drawn for both in each
  replicate), for example the median T95 of an agent over the baseline's.

Scores may be ``inf`` (a level never reached): they sort last, so the IQM is finite while
fewer than a quarter of the scores are ``inf``, as the median is while fewer than half are.
Pure numpy; the random draws come from one seeded generator, so a table is reproducible.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["BOOTSTRAP_REPLICATES", "bootstrap_interval", "iqm", "paired_ratio_interval"]

#: bootstrap replicates per interval
BOOTSTRAP_REPLICATES = 2000

Statistic = Callable[[np.ndarray], float]


def iqm(scores: np.ndarray) -> float:
    """The mean of the middle 50 % of ``scores`` (any shape, flattened; ``floor(n / 4)``
    cut from each end, as ``scipy.stats.trim_mean(x, 0.25)``); ``nan`` when empty."""
    x = np.sort(np.asarray(scores, dtype=float).ravel())
    n = len(x)
    if n == 0:
        return float("nan")
    cut = n // 4
    middle = x[cut : n - cut]
    if np.isinf(middle).any():
        return float("inf")
    return float(middle.mean())


def median(scores: np.ndarray) -> float:
    """The median of the flattened scores, without interpolating across ``inf``: the lower
    middle value for an even count (numpy's ``inverted_cdf``)."""
    x = np.asarray(scores, dtype=float).ravel()
    return float(np.percentile(x, 50, method="inverted_cdf")) if len(x) else float("nan")


def _check(scores: np.ndarray) -> np.ndarray:
    s = np.asarray(scores, dtype=float)
    if s.ndim != 2 or s.shape[0] < 1 or s.shape[1] < 1:
        raise ValueError(f"scores must be (runs, worlds) with both >= 1, got shape {s.shape}")
    if np.isnan(s).any():
        raise ValueError("scores contain NaN")
    return s


def _draws(rng: np.random.Generator, runs: int, worlds: int, reps: int):
    """(reps, worlds) world indices and (reps, runs, worlds) run indices."""
    w = rng.integers(0, worlds, size=(reps, worlds))
    r = rng.integers(0, runs, size=(reps, runs, worlds)) if runs > 1 else None
    return w, r


def _sample(s: np.ndarray, w: np.ndarray, r: np.ndarray | None, k: int) -> np.ndarray:
    cols = s[:, w[k]]  # (runs, worlds) for the drawn worlds
    if r is None:
        return cols
    return np.take_along_axis(cols, r[k], axis=0)


def bootstrap_interval(
    scores: np.ndarray,
    statistic: Statistic = iqm,
    *,
    level: float = 0.95,
    replicates: int = BOOTSTRAP_REPLICATES,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(statistic, low, high)``: the statistic of ``scores`` (runs, worlds) and its
    percentile bootstrap interval at ``level`` (module docstring). Raises ``ValueError`` for
    a shape that is not (runs >= 1, worlds >= 1) or NaN scores."""
    s = _check(scores)
    rng = np.random.default_rng(seed)
    w, r = _draws(rng, s.shape[0], s.shape[1], replicates)
    boot = np.array([statistic(_sample(s, w, r, k)) for k in range(replicates)])
    lo, hi = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)], method="inverted_cdf")
    return statistic(s), float(lo), float(hi)


def _ratio(a: float, b: float) -> float:
    if np.isinf(a) and np.isinf(b):
        return float("nan")
    if b == 0:
        return float("inf") if a > 0 else float("nan")
    return a / b


def paired_ratio_interval(
    scores: np.ndarray,
    baseline: np.ndarray,
    statistic: Statistic = median,
    *,
    level: float = 0.95,
    replicates: int = BOOTSTRAP_REPLICATES,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(ratio, low, high)``: ``statistic(scores) / statistic(baseline)`` on the same worlds
    (columns) and its paired bootstrap interval: each replicate draws one set of worlds for
    both, and runs within each agent's own rows. A ratio of two ``inf`` is ``nan``;
    replicates where it is are left out of the interval (all of them: ``nan`` bounds)."""
    a, b = _check(scores), _check(baseline)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"{a.shape[1]} worlds against the baseline's {b.shape[1]}")
    rng = np.random.default_rng(seed)
    w, ra = _draws(rng, a.shape[0], a.shape[1], replicates)
    rb = rng.integers(0, b.shape[0], size=(replicates, b.shape[0], b.shape[1]))
    rb = rb if b.shape[0] > 1 else None
    boot = np.array(
        [
            _ratio(statistic(_sample(a, w, ra, k)), statistic(_sample(b, w, rb, k)))
            for k in range(replicates)
        ]
    )
    boot = boot[~np.isnan(boot)]
    point = _ratio(statistic(a), statistic(b))
    if len(boot) == 0:
        return point, float("nan"), float("nan")
    lo, hi = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)], method="inverted_cdf")
    return point, float(lo), float(hi)
