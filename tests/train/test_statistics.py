import math

import numpy as np
import pytest

from reflex_gym.train.statistics import bootstrap_interval, iqm, median, paired_ratio_interval


def test_iqm_is_the_mean_of_the_middle_half():
    assert iqm(np.arange(8.0)) == pytest.approx(np.mean([2, 3, 4, 5]))
    assert iqm(np.array([1.0, 2.0, 3.0, 1000.0])) == pytest.approx(2.5)  # an outlier cut
    assert iqm(np.array([[1.0, 2.0], [3.0, 4.0]])) == pytest.approx(2.5)  # flattened
    # inf (a level never reached) sorts last: cut while under a quarter of the scores
    assert iqm(np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, math.inf])) == pytest.approx(4.5)
    assert iqm(np.array([1.0, 2.0, 3.0, math.inf, math.inf])) == math.inf
    assert math.isnan(iqm(np.array([])))


def test_median_does_not_interpolate_across_inf():
    assert median(np.array([1.0, 2.0, math.inf, math.inf])) == 2.0
    assert median(np.array([1.0, math.inf, math.inf])) == math.inf


def test_a_bootstrap_interval_holds_its_statistic_and_narrows_with_more_worlds():
    rng = np.random.default_rng(1)
    few = rng.normal(10.0, 2.0, size=(1, 10))
    many = rng.normal(10.0, 2.0, size=(1, 400))
    v, lo, hi = bootstrap_interval(few)
    assert lo <= v <= hi and lo < hi
    v2, lo2, hi2 = bootstrap_interval(many)
    assert lo2 <= v2 <= hi2 and (hi2 - lo2) < 0.5 * (hi - lo)
    assert lo2 < 10.0 < hi2
    # reproducible: one seeded generator
    assert bootstrap_interval(few) == (v, lo, hi)
    # identical scores: no spread at all
    assert bootstrap_interval(np.full((3, 5), 7.0)) == (7.0, 7.0, 7.0)


def test_training_seeds_widen_the_interval():
    # three runs that disagree on every world: resampling runs within worlds shows it
    worlds = np.linspace(20.0, 30.0, 12)
    runs = np.stack([worlds - 6.0, worlds, worlds + 6.0])
    one = bootstrap_interval(runs[1:2])
    three = bootstrap_interval(runs)
    assert three[0] == pytest.approx(one[0], abs=0.6)
    assert (three[2] - three[1]) > (one[2] - one[1])


def test_paired_ratio_of_the_same_worlds():
    base = np.array([[10.0, 20.0, 30.0, 40.0, 50.0, 60.0]])
    assert paired_ratio_interval(base, base) == (1.0, 1.0, 1.0)  # paired: the same draws
    r, lo, hi = paired_ratio_interval(0.8 * base, base)
    assert (r, lo, hi) == pytest.approx((0.8, 0.8, 0.8))
    noisy = base * np.array([[0.7, 0.9, 0.8, 1.0, 0.75, 0.85]])
    r, lo, hi = paired_ratio_interval(noisy, base)
    assert lo < r < hi <= 1.0  # never worse on any world: the ratio reaches 1 at most
    # never reached by both: no ratio
    never = np.full((1, 6), math.inf)
    assert all(math.isnan(x) for x in paired_ratio_interval(never, never))
    assert paired_ratio_interval(never, base)[0] == math.inf


def test_bad_score_arrays_are_refused():
    with pytest.raises(ValueError, match="shape"):
        bootstrap_interval(np.ones(5))
    with pytest.raises(ValueError, match="NaN"):
        bootstrap_interval(np.array([[1.0, math.nan]]))
    with pytest.raises(ValueError, match="3 worlds against the baseline's 2"):
        paired_ratio_interval(np.ones((1, 3)), np.ones((1, 2)))
