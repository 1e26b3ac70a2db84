"""ROC, AUC and EER: exact values on hand-made curves and score sets."""

from __future__ import annotations

import numpy as np
import pytest

from sedift_model.evaluate.roc import auc, eer, roc_curve


def test_auc_and_eer_of_a_hand_made_curve() -> None:
    # (0,0) -> (0,0.5) -> (0.5,1) -> (1,1): area 0.375 + 0.5; EER on the middle segment, x = 0.25
    fpr = [0.0, 0.0, 0.5, 1.0]
    tpr = [0.0, 0.5, 1.0, 1.0]
    assert auc(fpr, tpr) == pytest.approx(0.875, abs=1e-12)
    assert eer(fpr, tpr) == pytest.approx(0.25, abs=1e-12)


def test_diagonal_and_perfect_and_inverted_curves() -> None:
    assert auc([0, 1], [0, 1]) == pytest.approx(0.5)
    assert eer([0, 1], [0, 1]) == pytest.approx(0.5)
    assert auc([0, 0, 1], [0, 1, 1]) == pytest.approx(1.0)
    assert eer([0, 0, 1], [0, 1, 1]) == pytest.approx(0.0)
    assert auc([0, 1, 1], [0, 0, 1]) == pytest.approx(0.0)
    assert eer([0, 1, 1], [0, 0, 1]) == pytest.approx(1.0)


def test_eer_at_an_exact_vertex() -> None:
    # the point (0.2, 0.8) lies on FPR = 1 - TPR
    assert eer([0, 0.2, 1], [0, 0.8, 1]) == pytest.approx(0.2)
    # area: 0.2*0.8/2 + 0.8*(0.8+1)/2
    assert auc([0, 0.2, 1], [0, 0.8, 1]) == pytest.approx(0.08 + 0.72)


def test_roc_curve_from_scores_known_points() -> None:
    # lower score = accepted first. Sorted: 0.1 P, 0.2 N, 0.3 P, 0.4 N ; 2 positives, 2 negatives
    curve = roc_curve([0.3, 0.1, 0.4, 0.2], [True, True, False, False])
    np.testing.assert_allclose(curve.fpr, [0, 0, 0.5, 0.5, 1.0])
    np.testing.assert_allclose(curve.tpr, [0, 0.5, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(curve.thresholds[1:], [0.1, 0.2, 0.3, 0.4])
    assert curve.n_pos == 2 and curve.n_neg == 2
    assert curve.auc == pytest.approx(0.75)  # P(score_pos < score_neg) = 3 of 4 pairs
    assert curve.eer == pytest.approx(0.5)


def test_ties_form_one_point() -> None:
    curve = roc_curve([0.5, 0.5, 0.5, 0.5], [True, False, True, False])
    np.testing.assert_allclose(curve.fpr, [0, 1])
    np.testing.assert_allclose(curve.tpr, [0, 1])
    assert curve.auc == pytest.approx(0.5)


def test_auc_equals_the_mann_whitney_statistic() -> None:
    rng = np.random.default_rng(3)
    scores = rng.normal(size=200)
    labels = rng.random(200) < 0.3
    pos, neg = scores[labels], scores[~labels]
    wins = (pos[:, None] < neg[None, :]).sum() + 0.5 * (pos[:, None] == neg[None, :]).sum()
    assert roc_curve(scores, labels).auc == pytest.approx(wins / (pos.size * neg.size))


def test_degenerate_sets() -> None:
    only_pos = roc_curve([0.1, 0.2], [True, True])
    assert only_pos.auc == pytest.approx(1.0) and only_pos.eer == pytest.approx(0.0)
    only_neg = roc_curve([0.1, 0.2], [False, False])
    assert only_neg.auc == pytest.approx(0.0) and only_neg.eer == pytest.approx(1.0)
    empty = roc_curve([], [])
    assert np.isnan(empty.auc) and np.isnan(empty.eer)


@pytest.mark.parametrize(
    ("fpr", "tpr"),
    [([0, 1], [0]), ([0.5, 0.2], [0, 1]), ([[0, 1]], [[0, 1]]), ([0], [0])],
)
def test_bad_curves_raise(fpr: list[float], tpr: list[float]) -> None:
    with pytest.raises(ValueError):
        auc(fpr, tpr)


def test_bad_scores_raise() -> None:
    with pytest.raises(ValueError, match="finite"):
        roc_curve([0.1, np.nan], [True, False])
    with pytest.raises(ValueError, match="one length"):
        roc_curve([0.1, 0.2], [True])


def test_correspondence_roc_of_a_hand_made_set() -> None:
    # 4 correspondences, 2 found by correct matches (0.1, 0.3), 2 wrong matches (0.2, 0.4):
    # points (0, 0), (0, 1/4), (1/2, 1/4), (1/2, 1/2), (1, 1/2)
    curve = roc_curve([0.3, 0.2, 0.1, 0.4], [True, False, True, False], n_positives=4)
    np.testing.assert_allclose(curve.fpr, [0, 0, 0.5, 0.5, 1])
    np.testing.assert_allclose(curve.tpr, [0, 0.25, 0.25, 0.5, 0.5])
    assert curve.recall == pytest.approx(0.5)
    assert curve.auc == pytest.approx(0.5 * 0.25 + 0.5 * 0.5)
    assert curve.eer == pytest.approx(0.5)  # FPR = 1 - TPR at (1/2, 1/2)
    # n_positives = the positive labels: the ranking ROC
    same = roc_curve([0.3, 0.2, 0.1, 0.4], [True, False, True, False], n_positives=2)
    plain = roc_curve([0.3, 0.2, 0.1, 0.4], [True, False, True, False])
    np.testing.assert_allclose(same.tpr, plain.tpr)
    assert same.auc == pytest.approx(plain.auc) == pytest.approx(0.75)


def test_correspondence_roc_degenerate_sets() -> None:
    # no wrong match: TPR rises at FPR 0 to the recall, then runs flat to FPR 1
    only_pos = roc_curve([0.1, 0.2], [True, True], n_positives=4)
    assert only_pos.auc == pytest.approx(0.5)
    assert only_pos.eer == pytest.approx(0.5)
    every = roc_curve([0.1, 0.2], [True, True], n_positives=2)
    assert every.auc == pytest.approx(1.0) and every.eer == pytest.approx(0.0)
    # no correspondence found (or none at all): AUC 0, EER 1
    none_found = roc_curve([0.1, 0.2], [False, False], n_positives=3)
    assert none_found.auc == pytest.approx(0.0) and none_found.eer == pytest.approx(1.0)
    no_corr = roc_curve([0.1, 0.2], [False, False], n_positives=0)
    assert no_corr.auc == pytest.approx(0.0) and no_corr.eer == pytest.approx(1.0)
    assert np.isnan(no_corr.recall)


def test_correspondence_roc_rejects_fewer_positives_than_labels() -> None:
    with pytest.raises(ValueError, match="n_positives"):
        roc_curve([0.1, 0.2], [True, True], n_positives=1)
