"""Bootstrap intervals of the matching figures (issue 16): known answers and bad input."""

from __future__ import annotations

import numpy as np
import pytest

from sedift_model.evaluate.intervals import share_interval, share_ratio_interval
from sedift_model.evaluate.report import FeatureResult


def test_equal_pairs_give_a_point_interval() -> None:
    # every pair has the same share: every resample has it too
    assert share_interval([5, 5, 5, 5], [10, 10, 10, 10]) == (0.5, 0.5)


def test_binomial_interval_covers_the_truth_at_the_normal_width() -> None:
    rng = np.random.default_rng(3)
    matches = np.full(400, 100)
    correct = rng.binomial(100, 0.1, size=400)
    lo, hi = share_interval(correct.tolist(), matches.tolist())  # type: ignore[misc]
    assert lo < 0.1 < hi
    normal_width = 2 * 1.96 * np.sqrt(0.1 * 0.9 / matches.sum())  # 0.0059
    assert hi - lo == pytest.approx(normal_width, rel=0.3)


def test_interval_is_seeded() -> None:
    args = ([1, 0, 3, 2, 0], [50, 40, 60, 55, 30])
    assert share_interval(*args) == share_interval(*args)


def test_ratio_known_answers() -> None:
    c, m = [1, 3, 0, 2, 4], [20, 30, 10, 25, 40]
    assert share_ratio_interval(c, m, c, m) == (1.0, 1.0)
    # twice the baseline's correct matches on every pair, from as many matches: exactly 2x
    doubled = [2 * v for v in c]
    assert share_ratio_interval(doubled, m, c, m) == pytest.approx((2.0, 2.0))
    # a ratio whose pairs disagree has a real spread around the pooled value
    lo, hi = share_ratio_interval([4, 0, 2, 1], [10] * 4, [1, 1, 1, 1], [10] * 4)  # type: ignore[misc]
    assert lo < 7 / 4 < hi


def test_nothing_to_resample_is_none() -> None:
    assert share_interval([3], [10]) is None  # one pair
    assert share_interval([0, 0], [0, 0]) is None  # no match
    assert share_ratio_interval([1, 2], [10, 10], [0, 0], [10, 10]) is None  # base 0 correct


def test_bad_counts_are_refused() -> None:
    with pytest.raises(ValueError, match="equal-length"):
        share_interval([1, 2], [10])
    with pytest.raises(ValueError, match="correct <= matches"):
        share_interval([11, 2], [10, 10])
    with pytest.raises(ValueError, match="same pairs"):
        share_ratio_interval([1, 2], [10, 10], [1, 2, 3], [10, 10, 10])


def test_feature_result_per_pair_counts_must_add_up() -> None:
    FeatureResult(auc=None, eer=None, n_matches=20, n_correct=3,
                  correct_per_pair=(1, 2), matches_per_pair=(10, 10))
    with pytest.raises(ValueError, match="add up"):
        FeatureResult(auc=None, eer=None, n_matches=20, n_correct=4,
                      correct_per_pair=(1, 2), matches_per_pair=(10, 10))
    with pytest.raises(ValueError, match="same pairs"):
        FeatureResult(auc=None, eer=None, correct_per_pair=(1,), matches_per_pair=())
