"""The evaluation report's data: :class:`EvaluationReport` and ``report.json``.

One :class:`EvaluationReport` holds one run evaluated in one direction; ``tables`` renders one
or several of them in the paper's layout.
"""

from __future__ import annotations

import datetime as dt
import json
import math
import os
import pathlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.atomic import atomic_write_text
from sedift_data.errors import InputNotFoundError, SediftError
from sedift_data.serde import from_mapping, to_jsonable
from sedift_model.evaluate.l1 import L1Table

__all__ = [
    "DIRECTIONS",
    "REPORT_NAME",
    "EvaluationReport",
    "FeatureResult",
    "ReportError",
    "read_report",
    "write_report_json",
]

REPORT_NAME = "report.json"
# 2: AUC/EER over correspondences, the ranking AUC/EER of schema 1 kept beside; 3: the
# baselines "inverted" and "ceiling" beside "no_prediction", keypoint counts (3 reads 2); 4: the
# per-pair counts behind the confidence intervals (4 reads 2 and 3, without intervals)
SCHEMA = 4
_READS = (2, 3, 4)
DIRECTIONS: tuple[str, ...] = ("rgb2thermal", "thermal2rgb")
_ROC_POINTS = 201  # ROC curves are stored resampled on this many FPR values


class ReportError(SediftError, ValueError):
    """An evaluation report file is missing fields or of an unknown schema."""


@dataclass(frozen=True, kw_only=True)
class FeatureResult:
    """Matching result of one detector and one method over a split.

    Two ROC curves are computed from the same pooled matches (docs/evaluation.md):

    * the *correspondence ROC* (``auc``, ``eer``, ``fpr``/``tpr``; the tables' AUC/EER):
      TPR = accepted correct matches / correspondences, FPR = accepted wrong matches / wrong
      matches; it ends at (1, recall) and its area is at most the recall;
    * the *ranking ROC* (``ranking_auc``, ``ranking_eer``): positives = the correct matches
      only; it says how well Lowe's ratio orders correct before wrong matches, whatever their
      number (0.5 = chance).

    Attributes:
        auc: Area under the correspondence ROC (None: unavailable or no match).
        eer: Equal error rate of the correspondence ROC (None likewise).
        ranking_auc: Area under the ranking ROC (None likewise).
        ranking_eer: Equal error rate of the ranking ROC (None likewise).
        n_matches: Matches pooled over the split (one per query keypoint).
        n_correspondences: Query keypoints with a target keypoint < max_distance_px away.
        n_correct: Matches that are correct (keypoints < max_distance_px apart).
        n_images: Image pairs matched.
        n_query_keypoints: Keypoints described in the query images, summed over the pairs.
        n_target_keypoints: Keypoints described in the target images, summed.
        unavailable: Why the detector could not run here (e.g. SURF in PyPI OpenCV), or None.
        fpr: Correspondence ROC false positive rates (resampled, for plots), empty when
            unavailable.
        tpr: Correspondence ROC true positive rates at ``fpr``.
        implementation: Which implementation of the detector ran, e.g. "OpenCV 5.1.0" or
            our SURF's "sedift (numpy + OpenCV primitives); OpenCV's: ..." (None: not
            recorded, e.g. a report written before this field).
        correct_per_pair: Correct matches of each image pair, in the evaluation's order (the
            same order for every method of a report): what the bootstrap intervals of
            :mod:`sedift_model.evaluate.intervals` resample; empty in reports before schema 4.
        matches_per_pair: Matches of each image pair, same order.
    """

    auc: float | None
    eer: float | None
    ranking_auc: float | None = None
    ranking_eer: float | None = None
    n_matches: int = 0
    n_correspondences: int = 0
    n_correct: int = 0
    n_images: int = 0
    n_query_keypoints: int = 0
    n_target_keypoints: int = 0
    unavailable: str | None = None
    fpr: tuple[float, ...] = ()
    tpr: tuple[float, ...] = ()
    implementation: str | None = None
    correct_per_pair: tuple[int, ...] = ()
    matches_per_pair: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if len(self.correct_per_pair) != len(self.matches_per_pair):
            raise ValueError(
                f"correct_per_pair ({len(self.correct_per_pair)} pairs) and matches_per_pair "
                f"({len(self.matches_per_pair)}) must list the same pairs")
        if self.correct_per_pair and (sum(self.correct_per_pair) != self.n_correct
                                      or sum(self.matches_per_pair) != self.n_matches):
            raise ValueError("the per-pair counts must add up to n_correct and n_matches")

    @property
    def recall(self) -> float | None:
        """Correct matches / correspondences (None: no correspondence)."""
        return self.n_correct / self.n_correspondences if self.n_correspondences else None

    @property
    def correct_share(self) -> float | None:
        """Correct matches / matches (None: no match)."""
        return self.n_correct / self.n_matches if self.n_matches else None

    @property
    def keypoints_per_image(self) -> float | None:
        """Query keypoints per image pair (None: no pair)."""
        return self.n_query_keypoints / self.n_images if self.n_images else None

    @property
    def correct_per_image(self) -> float | None:
        """Correct matches per image pair (None: no pair)."""
        return self.n_correct / self.n_images if self.n_images else None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> FeatureResult:
        """Inverse of :meth:`to_dict` (fields a schema-2 report lacks take their defaults).

        Raises:
            ValueError: For unknown keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, d)

    @classmethod
    def from_curve(
        cls,
        fpr: npt.ArrayLike,
        tpr: npt.ArrayLike,
        *,
        auc: float,
        eer: float,
        ranking_auc: float,
        ranking_eer: float,
        n_matches: int,
        n_correspondences: int,
        n_correct: int,
        n_images: int,
        n_query_keypoints: int = 0,
        n_target_keypoints: int = 0,
        correct_per_pair: tuple[int, ...] = (),
        matches_per_pair: tuple[int, ...] = (),
    ) -> FeatureResult:
        """Build from the full correspondence ROC curve (stored resampled, for plotting) and
        the figures; NaN figures become None."""
        x = np.asarray(fpr, dtype=np.float64)
        y = np.asarray(tpr, dtype=np.float64)
        grid = np.linspace(0.0, 1.0, _ROC_POINTS)
        ys = np.zeros_like(grid)
        if x.size:
            # one point per distinct FPR, the top of its vertical segment
            starts = np.flatnonzero(np.r_[True, x[1:] != x[:-1]])
            ys = np.interp(grid, x[starts], np.maximum.reduceat(y, starts))
        grid, ys = np.r_[0.0, grid], np.r_[0.0, ys]  # the curve starts at (0, 0)
        return cls(
            auc=_finite(auc),
            eer=_finite(eer),
            ranking_auc=_finite(ranking_auc),
            ranking_eer=_finite(ranking_eer),
            n_matches=n_matches,
            n_correspondences=n_correspondences,
            n_correct=n_correct,
            n_images=n_images,
            n_query_keypoints=n_query_keypoints,
            n_target_keypoints=n_target_keypoints,
            correct_per_pair=tuple(correct_per_pair),
            matches_per_pair=tuple(matches_per_pair),
            fpr=tuple(float(v) for v in grid),
            tpr=tuple(round(float(v), 6) for v in ys),
        )


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


@dataclass(frozen=True, kw_only=True)
class EvaluationReport:
    """One run evaluated in one direction on one split.

    Attributes:
        label: Row title in the tables, e.g. "Augmented, L1".
        arch: "regular" or "augmented".
        loss: "L1" or "L1+cGAN".
        direction: "rgb2thermal" or "thermal2rgb".
        checkpoint: Path of the checkpoint evaluated.
        data: Path of the dataset.
        split: The split evaluated.
        n_images: Images evaluated.
        l1: The L1 table.
        matching: feature -> {method -> result}, methods "prediction" and the baselines
            "no_prediction", "inverted", "ceiling" (schema 2 reports: "no_prediction" only).
        config: The resolved evaluation config (JSON).
        files: Output name -> file name (relative to the report's folder).
        elapsed_s: Wall time of the evaluation, seconds.
        created_utc: ISO 8601 time of writing.
    """

    label: str
    arch: str
    loss: str
    direction: str
    checkpoint: str
    data: str
    split: str
    n_images: int
    l1: L1Table
    matching: dict[str, dict[str, FeatureResult]]
    config: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)
    elapsed_s: float = 0.0
    created_utc: str = ""

    def __post_init__(self) -> None:
        if self.direction not in DIRECTIONS:
            raise ValueError(f"direction must be one of {DIRECTIONS}, got {self.direction!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (round trip with :meth:`from_dict`), the schema first."""
        return {"schema": SCHEMA, **to_jsonable(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EvaluationReport:
        """Inverse of :meth:`to_dict`; reads schemas 2 and 3.

        Raises:
            ValueError: On another schema, an unknown or missing key, a wrongly typed or an
                invalid value (see :func:`read_report`).
        """
        if d.get("schema") not in _READS:
            hint = " (an older sedift wrote it: re-run 'sedift evaluate')" if (
                isinstance(d.get("schema"), int) and d["schema"] < min(_READS)) else ""
            raise ValueError(
                f"schema {d.get('schema')!r}, this version reads {_READS}{hint}")
        return from_mapping(cls, d, ignore=("schema",))


def write_report_json(report: EvaluationReport, out_dir: str | os.PathLike[str]) -> pathlib.Path:
    """Write ``report.json`` atomically into ``out_dir``; returns its path."""
    path = pathlib.Path(out_dir) / REPORT_NAME
    d = report.to_dict()
    if not d["created_utc"]:
        d["created_utc"] = dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
    atomic_write_text(path, json.dumps(d, indent=1, allow_nan=False) + "\n")
    return path


def read_report(path: str | os.PathLike[str]) -> EvaluationReport:
    """Read a report from ``report.json`` or the folder holding it.

    Raises:
        InputNotFoundError: No such file or folder, or no report.json in the folder.
        ReportError: The file is not valid JSON or not an evaluation report.
    """
    p = pathlib.Path(path)
    if p.is_dir():
        p = p / REPORT_NAME
    if not p.is_file():
        raise InputNotFoundError(
            "no evaluation report here (expected report.json written by 'sedift evaluate')",
            path=p,
        )
    try:
        return EvaluationReport.from_dict(json.loads(p.read_text(encoding="utf-8")))
    except json.JSONDecodeError as err:
        raise ReportError(f"not valid JSON: {err}", path=p) from err
    except (KeyError, ValueError, TypeError, AttributeError) as err:
        raise ReportError(f"not an evaluation report: {type(err).__name__}: {err}", path=p) from err
