"""ROC curves, area under the curve and equal error rate, from match scores and labels.

Every feature match is one sample: a *score* (lower = more confident, e.g. Lowe's ratio) and a
*label* (True = a correct match, a positive). A match is *accepted* at threshold ``t`` when its
score is ``<= t``. Sweeping ``t`` from below the smallest score (nothing accepted: the point
(0, 0)) to the largest score (everything accepted: the point (1, 1)) gives the curve:

* TPR(t) = accepted positives / all positives,
* FPR(t) = accepted negatives / all negatives.

Tied scores form one point (they are accepted together). Degenerate sets follow fixed
conventions, so a table never holds an undefined value for a non-empty set: with no negatives
FPR is 0 at every threshold (nothing can be falsely accepted: AUC 1, EER 0); with no positives
TPR is 0 (AUC 0, EER 1). An empty set gives NaN.

*Positives the samples miss.* In feature matching a positive is a ground-truth
correspondence, and some correspondences never appear among the scored samples (their
nearest-neighbour match is wrong). ``roc_curve(..., n_positives=P)`` divides TPR by ``P``
instead of by the positive labels, so the curve ends at (1, labels.sum() / P) (the recall
when everything is accepted) and its area is at most that recall.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["RocCurve", "auc", "eer", "roc_curve"]


@dataclass(frozen=True, kw_only=True)
class RocCurve:
    """A ROC curve, points ordered by increasing threshold.

    Attributes:
        fpr: (K,) float64 false positive rates, non-decreasing, from 0 to 1.
        tpr: (K,) float64 true positive rates, non-decreasing, from 0 to 1 (to
            ``recall`` when positives are missed, see ``n_positives`` of :func:`roc_curve`).
        thresholds: (K,) float64 acceptance thresholds (score <= threshold is accepted); the
            first is ``-inf`` (nothing accepted).
        n_pos: Number of positives (``n_positives`` when given, else the positive labels).
        n_neg: Number of negative samples.
    """

    fpr: npt.NDArray[np.float64]
    tpr: npt.NDArray[np.float64]
    thresholds: npt.NDArray[np.float64]
    n_pos: int
    n_neg: int

    @property
    def recall(self) -> float:
        """TPR when everything is accepted: 1 unless positives are missed (NaN: none)."""
        return float(self.tpr[-1]) if self.n_pos else float("nan")

    @property
    def auc(self) -> float:
        """Area under the curve (trapezoids); NaN for an empty set."""
        if self.n_pos + self.n_neg == 0:
            return float("nan")
        return auc(self.fpr, self.tpr)

    @property
    def eer(self) -> float:
        """Equal error rate (FPR = 1 - TPR); NaN for an empty set."""
        if self.n_pos + self.n_neg == 0:
            return float("nan")
        return eer(self.fpr, self.tpr)


def roc_curve(
    scores: npt.ArrayLike, labels: npt.ArrayLike, *, n_positives: int | None = None
) -> RocCurve:
    """The ROC curve of scores (lower = accepted first) against boolean labels.

    Args:
        scores: (N,) finite floats; a sample is accepted at threshold t when score <= t.
        labels: (N,) bools, True for a positive (a correct match).
        n_positives: All positives, when more exist than the positive labels (positives that
            no sample stands for are never accepted); None = the positive labels.

    Returns:
        The curve from (0, 0) (threshold -inf) to (1, 1) (threshold = the largest score), or
        to (1, labels.sum() / n_positives) when ``n_positives`` is given.

    Raises:
        ValueError: If the shapes differ, are not 1-D, a score is not finite, or
            ``n_positives`` is smaller than the positive labels.
    """
    s = np.asarray(scores, dtype=np.float64)
    y = np.asarray(labels, dtype=bool)
    if s.ndim != 1 or s.shape != y.shape:
        raise ValueError(f"scores and labels must be 1-D of one length, got {s.shape}, {y.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("scores must be finite")
    n_labelled = int(y.sum())
    n_neg = int(y.size - n_labelled)
    if n_positives is not None and n_positives < n_labelled:
        raise ValueError(f"n_positives={n_positives} is less than the {n_labelled} positive labels")
    n_pos = n_labelled if n_positives is None else int(n_positives)
    order = np.argsort(s, kind="stable")
    s, y = s[order], y[order]
    # the last index of each group of tied scores: one point per distinct threshold
    last = np.flatnonzero(np.r_[s[1:] != s[:-1], True]) if s.size else np.zeros(0, dtype=int)
    tp = np.cumsum(y)[last].astype(np.float64)
    fp = np.cumsum(~y)[last].astype(np.float64)
    tpr = tp / n_pos if n_pos else np.zeros_like(tp)
    fpr = fp / n_neg if n_neg else np.zeros_like(fp)
    thresholds = s[last]
    tpr = np.r_[0.0, tpr]
    fpr = np.r_[0.0, fpr]
    thresholds = np.r_[-np.inf, thresholds]
    # close the curve where accepting everything leads: (1, 1), or (1, recall) when positives
    # are missed (a degenerate set, no negatives or no positives, ends short of it)
    end_tpr = 1.0 if n_positives is None else (n_labelled / n_pos if n_pos else 0.0)
    if fpr[-1] < 1.0 or tpr[-1] < end_tpr:
        tpr = np.r_[tpr, end_tpr]
        fpr = np.r_[fpr, 1.0]
        thresholds = np.r_[thresholds, np.inf]
    return RocCurve(fpr=fpr, tpr=tpr, thresholds=thresholds, n_pos=n_pos, n_neg=n_neg)


def _check_curve(
    fpr: npt.ArrayLike, tpr: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    x = np.asarray(fpr, dtype=np.float64)
    y = np.asarray(tpr, dtype=np.float64)
    if x.ndim != 1 or x.shape != y.shape or x.size < 2:
        raise ValueError(f"fpr and tpr must be 1-D, one length >= 2, got {x.shape}, {y.shape}")
    if np.any(np.diff(x) < 0) or np.any(np.diff(y) < 0):
        raise ValueError("fpr and tpr must be non-decreasing (points ordered by threshold)")
    return x, y


def auc(fpr: npt.ArrayLike, tpr: npt.ArrayLike) -> float:
    """Area under a ROC curve given by its points, with the trapezoid rule.

    Args:
        fpr: (K,) non-decreasing false positive rates.
        tpr: (K,) non-decreasing true positive rates.

    Returns:
        The area, in [0, 1] for a curve from (0, 0) to (1, 1).

    Raises:
        ValueError: If the arrays are not 1-D of one length >= 2 or not non-decreasing.
    """
    x, y = _check_curve(fpr, tpr)
    return float(np.sum(np.diff(x) * (y[1:] + y[:-1]) / 2.0))


def eer(fpr: npt.ArrayLike, tpr: npt.ArrayLike) -> float:
    """Equal error rate: the FPR where FPR equals the false negative rate 1 - TPR.

    The curve is taken as piecewise linear between its points; the crossing is interpolated
    on the segment where FPR - (1 - TPR) changes sign.

    Args:
        fpr: (K,) non-decreasing false positive rates, from 0 to 1.
        tpr: (K,) non-decreasing true positive rates, from 0 (to 1, or less when positives
            are missed).

    Returns:
        The rate at the crossing, in [0, 1].

    Raises:
        ValueError: If the arrays are not a valid curve, or it never crosses FPR = 1 - TPR.
    """
    x, y = _check_curve(fpr, tpr)
    d = x - (1.0 - y)  # non-decreasing along the curve
    hit = np.flatnonzero(d >= 0)
    if hit.size == 0 or d[0] > 0:
        raise ValueError("the curve does not cross FPR = 1 - TPR; does it run from (0,0) to (1,1)?")
    i = int(hit[0])
    if d[i] == 0 or i == 0:
        return float(x[i])
    # linear interpolation between points i-1 (d < 0) and i (d > 0)
    w = -d[i - 1] / (d[i] - d[i - 1])
    return float(x[i - 1] + w * (x[i] - x[i - 1]))
