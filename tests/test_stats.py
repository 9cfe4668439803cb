"""studies/plumbing/stats.py: the 95% bootstrap interval over seeds and the probability of improvement."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studies.plumbing.stats import bootstrap_ci, interval, probability_of_improvement

seeds = st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=8)


@settings(max_examples=50, deadline=None)
@given(seeds)
def test_bootstrap_interval_holds_the_mean_and_lies_within_the_seeds(values):
    mean, low, high = bootstrap_ci(values, resamples=2000)
    assert mean == pytest.approx(np.mean(values))
    assert min(values) - 1e-9 <= low <= mean + 1e-9 <= high + 2e-9 <= max(values) + 3e-9


def test_one_seed_or_equal_seeds_give_a_zero_width_interval():
    assert bootstrap_ci([0.7]) == (0.7, 0.7, 0.7)
    assert bootstrap_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)


def test_interval_narrows_with_more_seeds_of_the_same_spread():
    rng = np.random.default_rng(0)
    few, many = rng.normal(size=3), rng.normal(size=300)
    width = [np.subtract(*bootstrap_ci(v)[:0:-1]) for v in (few / few.std(), many / many.std())]
    assert width[1] < width[0] / 4  # about 1/sqrt(n): 10x narrower for 100x the seeds


def test_the_interval_has_95_percent_coverage_width_where_the_normal_approximation_holds():
    """For many values the percentile bootstrap's 95% interval is the mean's normal one, +- 1.96 s / sqrt(n): the
    confidence level is 95%, not any interval between the smallest and the largest seed."""
    values = np.random.default_rng(1).normal(size=400)
    mean, low, high = bootstrap_ci(values)
    half = 1.96 * values.std() / np.sqrt(len(values))
    assert (high - low) / 2 == pytest.approx(half, rel=0.1) and (mean - low) == pytest.approx(half, rel=0.15)
    narrower = bootstrap_ci(values, confidence=0.5)
    assert (narrower[2] - narrower[1]) / 2 == pytest.approx(0.674 * values.std() / np.sqrt(len(values)), rel=0.1)


def test_bootstrap_interval_is_seeded_and_refuses_what_is_not_per_seed_values():
    assert bootstrap_ci([1, 5, 2]) == bootstrap_ci([1, 5, 2])
    for bad in ([], [1.0, float("nan")], [[1.0, 2.0]]):
        with pytest.raises(ValueError):
            bootstrap_ci(bad)
    assert interval([1, 2]) == dict(per_seed=[1.0, 2.0], mean=1.5, ci95=list(bootstrap_ci([1, 2])[1:]))


def test_probability_of_improvement_counts_seed_pairs_and_ties_half():
    assert probability_of_improvement([3, 4], [1, 2]) == 1.0
    assert probability_of_improvement([1, 2], [3, 4]) == 0.0
    assert probability_of_improvement([1, 3], [2]) == 0.5
    assert probability_of_improvement([2, 2], [2, 2]) == 0.5
    assert probability_of_improvement([1, 2, 3], [2]) == pytest.approx((0 + 0.5 + 1) / 3)


@settings(max_examples=50, deadline=None)
@given(seeds, seeds)
def test_probability_of_improvement_of_a_over_b_and_b_over_a_sum_to_one(a, b):
    assert probability_of_improvement(a, b) + probability_of_improvement(b, a) == pytest.approx(1.0)
