"""sim_bridge.reports.stats: bootstrap intervals against an exact reference and scipy, IQM, time to competence."""
import itertools
import math

import numpy as np
import pytest
from scipy import stats as sps

from sim_bridge.reports import stats

SAMPLE = [24.1, 26.2, 27.0, 27.5, 29.1]  # five seeds' mean crash-free durations (s)


def exact_percentile_interval(sample, confidence=0.95):
    """The percentile bootstrap interval by hand: every one of the n^n equally likely resamples, no randomness."""
    means = np.sort([np.mean(r) for r in itertools.product(sample, repeat=len(sample))])
    alpha = (1 - confidence) / 2
    return float(np.quantile(means, alpha)), float(np.quantile(means, 1 - alpha))


def test_the_bootstrap_interval_of_a_known_sample_matches_the_exact_bootstrap():
    low, high = stats.bootstrap_ci(SAMPLE)
    ref_low, ref_high = exact_percentile_interval(SAMPLE)  # 3125 resamples: 25.20, 28.18 (about)
    # 10 000 random resamples estimate the exact quantiles to a few hundredths of a second.
    assert low == pytest.approx(ref_low, abs=0.05) and high == pytest.approx(ref_high, abs=0.05)
    assert low < np.mean(SAMPLE) < high


def test_the_bootstrap_interval_is_scipys_percentile_bootstrap():
    ref = sps.bootstrap((np.array(SAMPLE),), np.mean, confidence_level=0.95, n_resamples=stats.RESAMPLES,
                        method="percentile", rng=np.random.default_rng(stats.BOOTSTRAP_SEED)).confidence_interval
    assert stats.bootstrap_ci(SAMPLE) == pytest.approx((ref.low, ref.high), rel=1e-12)
    assert stats.bootstrap_ci(SAMPLE) == stats.bootstrap_ci(list(SAMPLE))  # fixed seed: the same every time


def test_iqm_is_the_mean_of_the_middle_half():
    values = [1, 2, 3, 4, 5, 6, 7, 8, 9, 100]
    assert stats.iqm(values) == pytest.approx(np.mean([3, 4, 5, 6, 7, 8]))  # 2 of 10 cut from each end
    e = stats.estimate(values)
    assert e.n == 10 and e.mean == pytest.approx(14.5) and e.iqm == pytest.approx(5.5)
    assert e.iqm_low <= e.iqm <= e.iqm_high and e.low <= e.mean <= e.high


def test_degenerate_samples_get_an_honest_interval():
    one = stats.estimate([3.0])
    assert one.mean == 3.0 and math.isnan(one.low) and "one seed" in stats.format_estimate(one)
    same = stats.estimate([600.0] * 4)  # every seed drove the whole greedy drive
    assert (same.low, same.high) == (600.0, 600.0)
    with pytest.raises(ValueError, match="NaN"):
        stats.estimate([1.0, math.nan])


def test_above_means_the_whole_interval():
    e = stats.estimate(SAMPLE)
    assert e.above(e.low - 0.01) and not e.above(e.mean) and not e.above(e.high + 1)
    assert stats.format_estimate(e).startswith(f"{e.mean:.2f} ± ")


def test_time_to_competence_over_seeds():
    assert stats.competence([None, None], [75, 75]).estimate is None
    full = stats.competence([10.0, 15.0, 20.0], [75] * 3)
    assert full.reached == 3 and not full.bounded and full.estimate.mean == pytest.approx(15.0)
    part = stats.competence([10.0, None], [75, 75])  # the seed that never got there counts its whole training
    assert part.bounded and part.estimate.mean == pytest.approx(42.5)
    assert part.as_dict()["lower_bound"] is True
