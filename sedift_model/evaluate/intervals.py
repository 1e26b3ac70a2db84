"""Confidence intervals of the matching figures: bootstrap over the evaluated image pairs.

A test split of a few dozen real pairs gives correct-match counts of a few dozen, and a
share of 1 % against 2 % can be chance. The figures are pooled over the pairs (the correct
share is the correct matches of all pairs over their matches), so the unit that is resampled
is the pair: :func:`share_interval` resamples the pairs with replacement and takes the
percentile interval of the pooled share; :func:`share_ratio_interval` does the same for the
ratio of two methods' shares on the *same* pairs (a paired bootstrap: one resample draws the
same pairs for both), which is how "at least 3x the direct match" is read.

``scipy.stats.bootstrap`` does the resampling (seeded: the same counts give the same
interval).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

__all__ = ["CONFIDENCE", "N_RESAMPLES", "share_interval", "share_ratio_interval"]

#: Two-sided confidence level of the intervals.
CONFIDENCE = 0.95
#: Bootstrap resamples per interval.
N_RESAMPLES = 2000
_SEED = 0


def _counts(correct: Sequence[int], matches: Sequence[int], what: str
            ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    c = np.asarray(correct, dtype=np.float64)
    m = np.asarray(matches, dtype=np.float64)
    if c.ndim != 1 or c.shape != m.shape:
        raise ValueError(f"{what}: correct and matches must be two equal-length sequences of "
                         f"per-pair counts, got shapes {c.shape} and {m.shape}")
    if np.any(c < 0) or np.any(c > m):
        raise ValueError(f"{what}: per-pair counts need 0 <= correct <= matches")
    return c, m


def _percentile_interval(data: tuple[npt.NDArray[np.float64], ...], statistic: object,
                         ) -> tuple[float, float]:
    from scipy.stats import bootstrap

    with np.errstate(divide="ignore", invalid="ignore"):
        res = bootstrap(data, statistic, paired=True, vectorized=True, axis=-1,
                        n_resamples=N_RESAMPLES, confidence_level=CONFIDENCE,
                        method="percentile", rng=np.random.default_rng(_SEED))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def share_interval(correct: Sequence[int], matches: Sequence[int]
                   ) -> tuple[float, float] | None:
    """Percentile bootstrap interval of the pooled share ``sum(correct) / sum(matches)``.

    Args:
        correct: Correct matches of each image pair.
        matches: Matches of each image pair (same order and length).

    Returns:
        ``(low, high)`` shares in [0, 1] at :data:`CONFIDENCE`; None when fewer than two pairs
        or no match at all (nothing to resample).

    Raises:
        ValueError: If the sequences differ in length or a count is impossible.
    """
    c, m = _counts(correct, matches, "share_interval")
    if c.size < 2 or m.sum() == 0:
        return None

    def pooled(cc: npt.NDArray[np.float64], mm: npt.NDArray[np.float64],
               axis: int = -1) -> npt.NDArray[np.float64]:
        total = mm.sum(axis=axis)
        return np.where(total > 0, cc.sum(axis=axis) / np.maximum(total, 1.0), 0.0)

    return _percentile_interval((c, m), pooled)


def share_ratio_interval(
    correct: Sequence[int], matches: Sequence[int],
    base_correct: Sequence[int], base_matches: Sequence[int],
) -> tuple[float, float] | None:
    """Paired percentile bootstrap interval of ``share / base share`` on the same pairs.

    Args:
        correct, matches: Per-pair counts of the method (e.g. the prediction).
        base_correct, base_matches: Per-pair counts of the baseline on the same pairs, in the
            same order.

    Returns:
        ``(low, high)`` ratios at :data:`CONFIDENCE` (``high`` is ``inf`` when some resamples
        hold no correct baseline match); None when fewer than two pairs, or either method
        has no match, or the baseline has no correct match at all.

    Raises:
        ValueError: If the four sequences are not of one length or a count is impossible.
    """
    c, m = _counts(correct, matches, "share_ratio_interval")
    bc, bm = _counts(base_correct, base_matches, "share_ratio_interval (baseline)")
    if c.shape != bc.shape:
        raise ValueError(f"share_ratio_interval: the method has {c.size} pairs, the baseline "
                         f"{bc.size}; they must be the same pairs")
    if c.size < 2 or m.sum() == 0 or bm.sum() == 0 or bc.sum() == 0:
        return None

    def ratio(cc: npt.NDArray[np.float64], mm: npt.NDArray[np.float64],
              bcc: npt.NDArray[np.float64], bmm: npt.NDArray[np.float64],
              axis: int = -1) -> npt.NDArray[np.float64]:
        share = cc.sum(axis=axis) / mm.sum(axis=axis)
        base = bcc.sum(axis=axis) / bmm.sum(axis=axis)
        out: npt.NDArray[np.float64] = np.where(base > 0, share / base, np.inf)
        return np.nan_to_num(out, nan=0.0, posinf=np.inf)

    return _percentile_interval((c, m, bc, bm), ratio)
