"""The evaluation's core over evaluated images, without torch: L1 and feature matching of the
prediction and of the baselines against the real target, pooled over the split.

The methods (query images matched against the target): ``prediction``; the baselines
``no_prediction`` (the input itself, the direct intermodal match), ``inverted`` (the input
negated, 255 - gray: white-hot thermal often looks like a negative of the visible image) and
``ceiling`` (the target blurred by 1 px over its valid pixels: what a near-perfect prediction
gets). See ``docs/evaluation.md``.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_model.evaluate.l1 import L1Accumulator, masked_l1
from sedift_model.evaluate.matching import (
    Matches,
    MatchingConfig,
    feature_implementation,
    feature_unavailable,
    match_images,
    to_uint8,
)
from sedift_model.evaluate.report import FeatureResult
from sedift_model.evaluate.roc import roc_curve

__all__ = [
    "BASELINES",
    "METHODS",
    "EvalItem",
    "ItemsResult",
    "baseline_queries",
    "blur_valid",
    "evaluate_items",
    "stretch_to_uint8",
]

logger = logging.getLogger(__name__)

#: The query images matched against the target: the prediction, then the baselines.
METHODS = ("prediction", "no_prediction", "inverted", "ceiling")
BASELINES = METHODS[1:]


@dataclass(frozen=True, kw_only=True)
class EvalItem:
    """One evaluated image, everything in the network's [-1, 1] units unless stated.

    Attributes:
        image_id: The sample's id.
        category: ``"object"``, ``"urban"`` or ``"nature"``.
        input_unit: (H, W) float, the input image in [-1, 1] (gray, or thermal mapped from its
            fixed range), for the "no prediction" and "inverted" baselines.
        prediction: (H, W) float in [-1, 1].
        target: (H, W) float in [-1, 1].
        valid: (H, W) bool.
        unit_to_c: Factor from [-1, 1] units to °C for a thermal target, else None.
        index: Position of the sample in the evaluated dataset selection (-1: none).
    """

    image_id: str
    category: str
    input_unit: npt.NDArray[np.floating[Any]]
    prediction: npt.NDArray[np.floating[Any]]
    target: npt.NDArray[np.floating[Any]]
    valid: npt.NDArray[np.bool_]
    unit_to_c: float | None = None
    index: int = -1


def stretch_to_uint8(
    image: npt.NDArray[np.floating[Any]], valid: npt.NDArray[np.bool_] | None, *, stretch: bool
) -> npt.NDArray[np.uint8]:
    """8-bit grey image for the detectors.

    Args:
        image: (H, W) float in [-1, 1].
        valid: (H, W) bool or None; percentiles are taken over valid pixels only.
        stretch: Map the 1st..99th percentile to 0..255 (else [-1, 1] -> 0..255).

    Returns:
        (H, W) uint8.
    """
    if not stretch:
        return to_uint8(image)
    values = image[valid] if valid is not None else image.ravel()
    values = values[np.isfinite(values)]
    if values.size == 0:
        return to_uint8(image)
    lo, hi = (float(v) for v in np.percentile(values, [1.0, 99.0]))
    if not hi > lo:
        return to_uint8(image)
    return to_uint8(image, lo=lo, hi=hi)


class _Pool:
    """Pooled match scores, labels and correspondences of one (feature, method)."""

    def __init__(self) -> None:
        self.scores: list[npt.NDArray[np.float64]] = []
        self.labels: list[npt.NDArray[np.bool_]] = []
        self.n_correspondences = 0
        self.n_images = 0
        self.n_query_keypoints = 0
        self.n_target_keypoints = 0
        self.correct_per_pair: list[int] = []
        self.matches_per_pair: list[int] = []

    def add(self, m: Matches) -> None:
        self.scores.append(m.ratio)
        self.labels.append(m.correct)
        self.n_correspondences += m.n_correspondences
        self.n_images += 1
        self.n_query_keypoints += m.n_query
        self.n_target_keypoints += m.n_target
        self.correct_per_pair.append(int(np.count_nonzero(m.correct)))
        self.matches_per_pair.append(len(m.correct))

    def result(self) -> FeatureResult:
        s = np.concatenate(self.scores) if self.scores else np.zeros(0)
        y = np.concatenate(self.labels) if self.labels else np.zeros(0, bool)
        curve = roc_curve(s, y, n_positives=self.n_correspondences)
        ranking = roc_curve(s, y)
        return FeatureResult.from_curve(
            curve.fpr,
            curve.tpr,
            auc=curve.auc,
            eer=curve.eer,
            ranking_auc=ranking.auc,
            ranking_eer=ranking.eer,
            n_matches=int(s.size),
            n_correspondences=self.n_correspondences,
            n_correct=int(y.sum()),
            n_images=self.n_images,
            n_query_keypoints=self.n_query_keypoints,
            n_target_keypoints=self.n_target_keypoints,
            correct_per_pair=tuple(self.correct_per_pair),
            matches_per_pair=tuple(self.matches_per_pair),
        )


@dataclass
class ItemsResult:
    """What :func:`evaluate_items` returns: the L1 table and {feature: {method: result}}."""

    l1: Any
    matching: dict[str, dict[str, FeatureResult]]


def blur_valid(image: npt.NDArray[np.floating[Any]], valid: npt.NDArray[np.bool_],
               sigma_px: float) -> npt.NDArray[np.float32]:
    """Gaussian blur of the valid pixels only (normalised convolution); invalid pixels keep
    their value. ``image`` (H, W) float, ``valid`` (H, W) bool; returns (H, W) float32."""
    import cv2

    w = valid.astype(np.float32)
    img = np.where(valid, image, 0.0).astype(np.float32)
    num = cv2.GaussianBlur(img, (0, 0), sigma_px)
    den = cv2.GaussianBlur(w, (0, 0), sigma_px)
    out = np.where(valid, num / np.maximum(den, 1e-6), image)
    return out.astype(np.float32)


def baseline_queries(item: EvalItem, *, ceiling_sigma_px: float = 1.0
                     ) -> dict[str, npt.NDArray[np.floating[Any]]]:
    """The baselines' query images of one item, in [-1, 1]: ``no_prediction`` (the input),
    ``inverted`` (the input negated: 255 - gray) and ``ceiling`` (the target blurred by
    :func:`blur_valid`)."""
    return {
        "no_prediction": item.input_unit,
        "inverted": -np.asarray(item.input_unit),
        "ceiling": blur_valid(item.target, item.valid, ceiling_sigma_px),
    }


def evaluate_items(
    items: Any,
    *,
    matching: MatchingConfig,
    thermal_target: bool,
    baseline: bool = True,
    ceiling_sigma_px: float = 1.0,
    stretch: bool = True,
    on_item: Callable[[EvalItem, float], None] | None = None,
) -> ItemsResult:
    """The L1 table and matching results over evaluated images (no torch involved).

    Args:
        items: Iterable of :class:`EvalItem`.
        matching: Protocol options.
        thermal_target: Whether targets are thermal (°C figures then required).
        baseline: Also match the baselines (:func:`baseline_queries`) against the target.
        ceiling_sigma_px: Blur of the ceiling baseline, pixels.
        stretch: See :func:`stretch_to_uint8`.
        on_item: Called with each item and its L1 (e.g. to keep examples).

    Returns:
        The L1 table and ``{feature: {method: FeatureResult}}`` with the methods of
        :data:`METHODS` (only ``"prediction"`` without baselines); a detector that cannot be
        created here gets results carrying ``unavailable``.
    """
    acc = L1Accumulator(thermal=thermal_target)
    unavailable = {f: feature_unavailable(f, surf_impl=matching.surf_impl)
                   for f in matching.features}
    implementation = {f: feature_implementation(f, surf_impl=matching.surf_impl)
                      for f in matching.features}
    for f, why in unavailable.items():
        if why:
            logger.warning("%s unavailable: %s", f.upper(), why)
    methods = METHODS if baseline else ("prediction",)
    pools = {f: {m: _Pool() for m in methods} for f in matching.features if not unavailable[f]}
    for item in items:
        l1 = masked_l1(item.prediction, item.target, item.valid)
        l1_c = None
        if thermal_target:
            if item.unit_to_c is None:
                raise ValueError(f"{item.image_id}: a thermal target needs unit_to_c")
            l1_c = l1 * item.unit_to_c  # the [-1, 1] mapping is linear in °C
        acc.add(item.category, l1=l1, l1_c=l1_c)
        if on_item is not None:
            on_item(item, l1)
        if not item.valid.any():
            continue
        target_u8 = stretch_to_uint8(item.target, item.valid, stretch=stretch)
        query = {"prediction": stretch_to_uint8(item.prediction, item.valid, stretch=stretch)}
        if baseline:
            for name, image in baseline_queries(item, ceiling_sigma_px=ceiling_sigma_px).items():
                query[name] = stretch_to_uint8(image, item.valid, stretch=stretch)
        for f, per in pools.items():
            for method, pool in per.items():
                pool.add(match_images(query[method], target_u8, feature=f, config=matching,
                                      valid=item.valid))
    results: dict[str, dict[str, FeatureResult]] = {}
    for f in matching.features:
        why = unavailable[f]
        if why:
            results[f] = {m: FeatureResult(auc=None, eer=None, unavailable=why) for m in methods}
        else:
            results[f] = {m: dataclasses.replace(pool.result(), implementation=implementation[f])
                          for m, pool in pools[f].items()}
    return ItemsResult(l1=acc.table(), matching=results)
