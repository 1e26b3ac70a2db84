"""Intermodal feature matching, the paper's protocol (section "Feature Matching").

For one aligned pair (a *query* image, the prediction or, for the baseline, the input image;
and the real *target* image of the other modality):

1. both images, as 8-bit grayscale, are bilateral-filtered;
2. keypoints of one detector (SIFT, SURF or ORB) are detected in each, and the
   ``n_keypoints`` strongest (largest detector response) are kept and described;
3. every query descriptor is matched to its two nearest target descriptors by brute force
   (L2 for SIFT/SURF, Hamming for ORB); the match is the nearest one and its score is Lowe's
   ratio d1 / d2 (lower = more distinctive);
4. a match is correct when the query keypoint and the matched target keypoint lie less than
   ``max_distance_px`` apart: the images are aligned, so a true correspondence sits at the same
   pixel up to the registration error (< 5 px in the paper); a query keypoint has a
   correspondence (is a positive) when some target keypoint lies that close to it.

Sweeping the ratio acceptance threshold over the pooled matches gives the ROC (see ``roc``):
TPR = accepted correct matches / correspondences, FPR = accepted wrong matches / wrong
matches; and, as a second figure, the ranking ROC of the ratio among the matches made
(positives = the correct matches).
SURF is patented and missing from the PyPI OpenCV builds: there our own
(:mod:`sedift_model.surf`) runs (``surf_impl="auto"``; ``"sedift"`` forces ours, ``"opencv"``
allows only OpenCV's). :func:`feature_implementation` names the one that runs;
:func:`feature_unavailable` says why a detector cannot run, and callers record it instead of
failing.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.serde import from_mapping, to_jsonable
from sedift_model.evaluate.detectors import (
    FEATURES,
    Feature,
    create_detector,
    feature_implementation,
    feature_unavailable,
)
from sedift_model.surf import SURF_IMPLS, SurfImpl, SurfUnavailableError

__all__ = [
    "FEATURES",
    "FeatureSet",
    "Matches",
    "MatchingConfig",
    "detect_features",
    "feature_implementation",
    "feature_unavailable",
    "match_features",
    "match_images",
    "to_uint8",
]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class MatchingConfig:
    """Options of the matching protocol (defaults: the paper's).

    Attributes:
        features: Detectors to evaluate, from ``"sift"``, ``"surf"``, ``"orb"``.
        n_keypoints: Keypoints kept per image (the strongest by detector response).
        max_distance_px: A match is correct when its keypoints are less than this apart.
        bilateral_d: Diameter of the bilateral filter's pixel neighbourhood (0 = no filter).
        bilateral_sigma_color: Bilateral filter range sigma, in 8-bit grey levels.
        bilateral_sigma_space: Bilateral filter spatial sigma, in pixels.
        mask_erode_px: The valid mask is eroded by this many pixels before detection, so that
            the edge of the thermal view does not produce keypoints.
        surf_impl: Which SURF runs: ``"auto"`` (OpenCV's where it has one, else ours),
            ``"opencv"`` (OpenCV's only: unavailable in PyPI builds) or ``"sedift"`` (ours).
    """

    features: tuple[Feature, ...] = FEATURES
    n_keypoints: int = 100
    max_distance_px: float = 5.0
    bilateral_d: int = 9
    bilateral_sigma_color: float = 75.0
    bilateral_sigma_space: float = 75.0
    mask_erode_px: int = 3
    surf_impl: SurfImpl = "auto"

    def __post_init__(self) -> None:
        if not self.features:
            raise ValueError("features must name at least one detector")
        for name in self.features:
            if name not in FEATURES:
                raise ValueError(f"unknown feature {name!r}; choose from {', '.join(FEATURES)}")
        if len(set(self.features)) != len(self.features):
            raise ValueError(f"features repeat a name: {self.features}")
        if self.n_keypoints < 2:
            raise ValueError(f"n_keypoints must be >= 2, got {self.n_keypoints}")
        if not self.max_distance_px > 0:
            raise ValueError(f"max_distance_px must be > 0, got {self.max_distance_px}")
        if self.bilateral_d < 0 or self.mask_erode_px < 0:
            raise ValueError("bilateral_d and mask_erode_px must be >= 0")
        if self.bilateral_sigma_color <= 0 or self.bilateral_sigma_space <= 0:
            raise ValueError("bilateral sigmas must be > 0")
        if self.surf_impl not in SURF_IMPLS:
            raise ValueError(f"surf_impl must be one of {SURF_IMPLS}, got {self.surf_impl!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (round trip with :meth:`from_dict`)."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> MatchingConfig:
        """Build from :meth:`to_dict` output.

        Raises:
            ValueError: For unknown keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, d)


@dataclass(frozen=True, kw_only=True)
class FeatureSet:
    """Keypoints and descriptors of one image.

    Attributes:
        xy: (N, 2) float64 keypoint positions, x = column, pixels.
        response: (N,) float64 detector responses.
        descriptors: (N, D) float32 (SIFT/SURF) or uint8 (ORB) descriptors.
    """

    xy: npt.NDArray[np.float64]
    response: npt.NDArray[np.float64]
    descriptors: npt.NDArray[Any]


@dataclass(frozen=True, kw_only=True)
class Matches:
    """The nearest-neighbour matches of the query keypoints, one per query keypoint.

    Attributes:
        ratio: (M,) float64 Lowe ratio d1 / d2 (1.0 where it is undefined: one target
            keypoint only, or both distances 0).
        descriptor_distance: (M,) float64 distance to the nearest target descriptor.
        pixel_distance: (M,) float64 distance between the two keypoints, pixels.
        correct: (M,) bool, ``pixel_distance < max_distance_px``.
        has_correspondence: (M,) bool, the query keypoint has a ground-truth correspondence:
            some target keypoint lies less than ``max_distance_px`` from it (whether or not
            the descriptor matched it). ``correct`` implies ``has_correspondence``.
        n_query: Keypoints described in the query image.
        n_target: Keypoints described in the target image.
    """

    ratio: npt.NDArray[np.float64]
    descriptor_distance: npt.NDArray[np.float64]
    pixel_distance: npt.NDArray[np.float64]
    correct: npt.NDArray[np.bool_]
    has_correspondence: npt.NDArray[np.bool_]
    n_query: int
    n_target: int

    def __len__(self) -> int:
        return int(self.ratio.size)

    @property
    def n_correspondences(self) -> int:
        """Query keypoints with a ground-truth correspondence (the positives of the ROC)."""
        return int(self.has_correspondence.sum())


def _empty_matches(n_query: int, n_target: int) -> Matches:
    z = np.zeros(0, dtype=np.float64)
    return Matches(
        ratio=z,
        descriptor_distance=z.copy(),
        pixel_distance=z.copy(),
        correct=np.zeros(0, dtype=bool),
        has_correspondence=np.zeros(0, dtype=bool),
        n_query=n_query,
        n_target=n_target,
    )


def to_uint8(image: npt.ArrayLike, *, lo: float = -1.0, hi: float = 1.0) -> npt.NDArray[np.uint8]:
    """Map an image linearly from [lo, hi] to 0..255 (clipped; NaN -> 0).

    Args:
        image: (H, W) or (H, W, 3) floats (e.g. network units in [-1, 1]); 3 channels are
            averaged to grey.
        lo: Value mapped to 0.
        hi: Value mapped to 255.

    Returns:
        (H, W) uint8.

    Raises:
        ValueError: If ``hi <= lo`` or the image is not 2-D/3-channel.
    """
    a = np.asarray(image, dtype=np.float64)
    if not hi > lo:
        raise ValueError(f"need hi > lo, got lo={lo}, hi={hi}")
    if a.ndim == 3 and a.shape[2] in (1, 3):
        a = a.mean(axis=2)
    if a.ndim != 2:
        raise ValueError(f"expected an (H, W) or (H, W, 3) image, got shape {a.shape}")
    u = np.nan_to_num((a - lo) / (hi - lo) * 255.0, nan=0.0)
    return np.clip(np.rint(u), 0, 255).astype(np.uint8)


def _prepare(image: npt.NDArray[np.uint8], config: MatchingConfig) -> npt.NDArray[np.uint8]:
    import cv2

    img = np.ascontiguousarray(image)
    if config.bilateral_d > 0:
        img = np.asarray(cv2.bilateralFilter(
            img, config.bilateral_d, config.bilateral_sigma_color, config.bilateral_sigma_space
        ), np.uint8)
    return img


def _detection_mask(
    valid: npt.NDArray[np.bool_] | None, erode_px: int
) -> npt.NDArray[np.uint8] | None:
    if valid is None:
        return None
    import cv2

    m = np.asarray(valid, dtype=np.uint8) * 255
    # close pinholes first (scattered invalid pixels), so that erosion only trims the border
    m = np.asarray(cv2.morphologyEx(m, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)), np.uint8)
    if erode_px > 0:
        m = np.asarray(cv2.erode(m, np.ones((2 * erode_px + 1, 2 * erode_px + 1), np.uint8)),
                       np.uint8)
    return m


def _fill_invalid(
    image: npt.NDArray[np.uint8], valid: npt.NDArray[np.bool_] | None
) -> npt.NDArray[np.uint8]:
    """Invalid pixels take the median of the valid ones: no artificial edge at the mask."""
    if valid is None or valid.all() or not valid.any():
        return image
    out = image.copy()
    out[~valid] = np.uint8(np.median(image[valid]))
    return out


def detect_features(
    image: npt.NDArray[np.uint8],
    feature: Feature,
    *,
    n_keypoints: int = 100,
    mask: npt.NDArray[np.uint8] | None = None,
    surf_impl: SurfImpl = "auto",
) -> FeatureSet:
    """Detect keypoints, keep the ``n_keypoints`` strongest, and describe them.

    Args:
        image: (H, W) uint8 grayscale image (already filtered if wanted).
        feature: ``"sift"``, ``"surf"`` or ``"orb"``.
        n_keypoints: How many of the strongest keypoints (by response) to keep.
        mask: Optional (H, W) uint8, non-zero where keypoints may be detected.
        surf_impl: Which SURF runs (see :class:`MatchingConfig`).

    Returns:
        The kept keypoints (possibly fewer than ``n_keypoints``; the descriptor may drop
        keypoints too close to the border).

    Raises:
        ValueError: If the image is not (H, W) uint8, or the feature is unknown/unavailable.
    """
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ValueError(f"expected an (H, W) uint8 image, got {image.shape} {image.dtype}")
    try:
        det = create_detector(feature, n_keypoints, image.shape[:2], surf_impl=surf_impl)
    except SurfUnavailableError as err:
        raise ValueError(f"{feature} is unavailable: {err}") from err
    kps = det.detect(image, mask)
    kps = sorted(kps, key=lambda k: -k.response)[:n_keypoints]
    kps, desc = det.compute(image, kps) if kps else ((), None)
    if desc is None or len(kps) == 0:
        dtype = np.uint8 if feature == "orb" else np.float32
        width = 32 if feature == "orb" else (64 if feature == "surf" else 128)
        return FeatureSet(
            xy=np.zeros((0, 2)), response=np.zeros(0), descriptors=np.zeros((0, width), dtype)
        )
    xy = np.array([k.pt for k in kps], dtype=np.float64).reshape(-1, 2)
    response = np.array([k.response for k in kps], dtype=np.float64)
    return FeatureSet(xy=xy, response=response, descriptors=np.asarray(desc))


def match_features(
    query: FeatureSet,
    target: FeatureSet,
    *,
    norm: Literal["l2", "hamming"],
    max_distance_px: float = 5.0,
) -> Matches:
    """Brute-force 2-NN matching of query to target descriptors, with Lowe's ratio as score.

    Args:
        query: Features of the query image (prediction, or input for the baseline).
        target: Features of the real target image, in the same pixel frame.
        norm: ``"l2"`` (SIFT, SURF) or ``"hamming"`` (ORB).
        max_distance_px: A match is correct when its keypoints are less than this apart.

    Returns:
        One match per query keypoint (none when either set is empty), with its label
        (``correct``) and whether the query keypoint has a correspondence at all.

    Raises:
        ValueError: For an unknown norm or descriptors of different widths.
    """
    import cv2

    if norm not in ("l2", "hamming"):
        raise ValueError(f"norm must be 'l2' or 'hamming', got {norm!r}")
    nq, nt = len(query.xy), len(target.xy)
    if nq == 0 or nt == 0:
        return _empty_matches(nq, nt)
    if query.descriptors.shape[1] != target.descriptors.shape[1]:
        raise ValueError(
            f"descriptor widths differ: {query.descriptors.shape} vs {target.descriptors.shape}"
        )
    matcher = cv2.BFMatcher(cv2.NORM_L2 if norm == "l2" else cv2.NORM_HAMMING, crossCheck=False)
    knn = matcher.knnMatch(query.descriptors, target.descriptors, k=2)
    ratio = np.ones(nq, dtype=np.float64)
    d1 = np.zeros(nq, dtype=np.float64)
    qi = np.zeros(nq, dtype=np.int64)
    ti = np.zeros(nq, dtype=np.int64)
    n = 0
    for pair in knn:
        if not pair:
            continue
        best = pair[0]
        qi[n], ti[n], d1[n] = best.queryIdx, best.trainIdx, best.distance
        if len(pair) > 1 and pair[1].distance > 0:
            ratio[n] = best.distance / pair[1].distance
        n += 1
    qi, ti, d1, ratio = qi[:n], ti[:n], d1[:n], ratio[:n]
    # (n, nt) pixel distances from each matched query keypoint to every target keypoint: the
    # matched one's gives the label, the nearest one's the correspondence
    dist_px = np.linalg.norm(query.xy[qi, None, :] - target.xy[None, :, :], axis=2)
    px = dist_px[np.arange(n), ti]
    nearest_px = dist_px.min(axis=1)
    return Matches(
        ratio=ratio,
        descriptor_distance=d1,
        pixel_distance=px,
        correct=px < max_distance_px,
        has_correspondence=nearest_px < max_distance_px,
        n_query=nq,
        n_target=nt,
    )


def match_images(
    query: npt.NDArray[np.uint8],
    target: npt.NDArray[np.uint8],
    *,
    feature: Feature,
    config: MatchingConfig | None = None,
    valid: npt.NDArray[np.bool_] | None = None,
) -> Matches:
    """The whole protocol on one aligned pair: filter, detect, describe, match, label.

    Args:
        query: (H, W) uint8 grey query image (prediction, or input for the baseline).
        target: (H, W) uint8 grey real target image, aligned with ``query``.
        feature: ``"sift"``, ``"surf"`` or ``"orb"``.
        config: Protocol options (defaults: the paper's).
        valid: Optional (H, W) bool, where both images hold data. Invalid pixels of both
            images are set to the median of their valid pixels, and keypoints are detected only
            inside the mask (pinholes closed, then eroded by ``config.mask_erode_px``).

    Returns:
        The matches of this pair.

    Raises:
        ValueError: On shape mismatch or an unavailable feature.
    """
    cfg = config or MatchingConfig()
    if query.shape != target.shape or query.ndim != 2:
        raise ValueError(
            f"query and target must be (H, W) of one shape: {query.shape}, {target.shape}"
        )
    if valid is not None and valid.shape != query.shape:
        raise ValueError(f"valid {valid.shape} does not match the images {query.shape}")
    mask = _detection_mask(valid, cfg.mask_erode_px)
    q_img = _prepare(_fill_invalid(query, valid), cfg)
    t_img = _prepare(_fill_invalid(target, valid), cfg)
    q = detect_features(q_img, feature, n_keypoints=cfg.n_keypoints, mask=mask,
                        surf_impl=cfg.surf_impl)
    t = detect_features(t_img, feature, n_keypoints=cfg.n_keypoints, mask=mask,
                        surf_impl=cfg.surf_impl)
    norm: Literal["l2", "hamming"] = "hamming" if feature == "orb" else "l2"
    return match_features(q, t, norm=norm, max_distance_px=cfg.max_distance_px)
