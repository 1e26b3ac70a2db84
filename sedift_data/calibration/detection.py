"""Scored board detection in one image: every variant and detector, the best one kept.

Two stages (docs/calibration.md, "Detection"):

1. **Locate**: full-frame variants (plain; thermal: inverted and background removals at the
   scales of a few board sizes, both polarities) are searched with the fast detectors until one
   finds the board; then the same upsampled; then SB with the exhaustive flags. This gives the
   board's position, square size and polarity.
2. **Score**: on a crop around the board, the variants tied to the measured square size
   (thermal: background removal at 1/3 and 1/2 of a square, x2 upsampling) are each run through
   the classic detector (``cornerSubPix``; no ``FAST_CHECK`` on thermal images) and SB with
   ``EXHAUSTIVE | ACCURACY``. Every detection is a candidate; the one with the lowest score
   (board residual: homography plus smooth warp; + distance to the candidates' median) wins.
   A candidate of the
   unprocessed image is preferred when it is about as good (:data:`PLAIN_TOLERANCE`), since
   filtering and resampling move corners by amounts the residual cannot see.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
import numpy.typing as npt

from sedift_data.calibration._thermal_prep import (
    Variant,
    locate_variants,
    scoring_variants,
    upsample_factor,
)
from sedift_data.calibration.boards import BoardSpec, Detection, Method, detect_board

__all__ = [
    "PLAIN_TOLERANCE",
    "Candidate",
    "DetectorChoice",
    "detect_candidates",
    "detect_in_image",
    "homography_residual_px",
]

logger = logging.getLogger(__name__)

DetectorChoice = Literal["auto", "classic", "sb"]
Modality = Literal["rgb", "thermal"]

# a plain-image candidate wins when its score is within 20 % + 0.05 px of the best one
PLAIN_TOLERANCE = (1.2, 0.05)


@dataclass(frozen=True, kw_only=True, eq=False)
class Candidate:
    """One detection of the board by one variant and one detector.

    Attributes:
        xy: (N, 2) points, input-image pixels.
        ids: (N,) board point ids.
        variant: the variant's name (e.g. ``bg9.5@x2``).
        base: the variant without crop and scale (``plain`` for the unprocessed image).
        detector: ``classic``, ``sb`` or ``sb-exhaustive`` (``circles``, ``charuco``).
        residual_px: the corners' noise: RMS residual of the board-to-image homography plus a
            smooth warp fitted to the points (:func:`homography_residual_px`).
        sharpness_px: ``cv2.estimateChessboardSharpness`` edge width (input px; NaN if n/a).
    """

    xy: npt.NDArray[np.float64]
    ids: npt.NDArray[np.int64]
    variant: str
    base: str
    detector: str
    residual_px: float
    sharpness_px: float


def homography_residual_px(
    xy: npt.NDArray[np.float64], ids: npt.NDArray[np.int64], board: BoardSpec
) -> float:
    """RMS corner noise (px): what a board homography plus a smooth warp leaves unexplained.

    A planar board is a homography of its object points up to lens distortion. The
    distortion varies smoothly over a board, so after the homography a low-order polynomial
    of the board coordinates (cubic from 24 points, quadratic from 12) takes it out; the RMS
    of what remains is the corners' own noise, corrected for the fitted degrees of freedom.
    Within one view, the detection with the least of it has the most precise corners.
    """
    import cv2

    obj = board.object_points()[ids, :2] / board.square_m
    if len(obj) < 5:
        return float("inf")
    H, _ = cv2.findHomography(obj.astype(np.float64), xy.astype(np.float64), 0)
    if H is None:
        return float("inf")
    res = xy - cv2.perspectiveTransform(obj.reshape(-1, 1, 2), H).reshape(-1, 2)
    u, v = (obj - obj.mean(axis=0)).T / max(1.0, float(np.abs(obj - obj.mean(axis=0)).max()))
    degree = 3 if len(obj) >= 24 else 2 if len(obj) >= 12 else 0
    terms = [u**i * v**j for i in range(degree + 1) for j in range(degree + 1 - i)]
    n_params = 8
    if degree:
        A = np.stack(terms, axis=1)
        coef, *_ = np.linalg.lstsq(A, res, rcond=None)
        res = res - A @ coef
        n_params += 2 * A.shape[1]
    dof = max(1, 2 * len(obj) - n_params)
    return float(np.sqrt(np.sum(res**2) / dof))


def _sharpness_px(variant: Variant, xy_variant: npt.NDArray[np.float64], board: BoardSpec) -> float:
    import cv2

    if board.kind != "chessboard" or len(xy_variant) != board.n_points:
        return float("nan")
    try:
        out = cv2.estimateChessboardSharpness(
            variant.image, board.corners, xy_variant.astype(np.float32).reshape(-1, 1, 2)
        )
    except cv2.error:
        return float("nan")
    return float(np.ravel(out[0])[0]) / variant.scale


def _methods(
    detector: DetectorChoice, board: BoardSpec
) -> tuple[tuple[Method, ...], tuple[Method, ...], tuple[Method, ...]]:
    """(locate methods, last-resort methods, scoring methods)."""
    if board.kind != "chessboard":
        return ("classic",), (), ("classic",)  # circle grids and ChArUco have one detector
    if detector == "classic":
        return ("classic",), (), ("classic",)
    if detector == "sb":
        return ("sb",), ("sb-exhaustive",), ("sb-exhaustive",)
    return ("sb", "classic"), ("sb-exhaustive",), ("classic", "sb-exhaustive")


def _run(
    variant: Variant,
    board: BoardSpec,
    method: Method,
    *,
    subpix_win: int | None,
    fast_check: bool,
) -> Candidate | None:
    found = detect_board(
        variant.image, board, methods=(method,), subpix_win=subpix_win, fast_check=fast_check
    )
    if found is None:
        return None
    xy = variant.to_input_xy(found.xy)
    return Candidate(
        xy=xy,
        ids=found.ids,
        variant=variant.name,
        base=variant.base or variant.name,
        detector=found.method,
        residual_px=homography_residual_px(xy, found.ids, board),
        sharpness_px=_sharpness_px(variant, found.xy, board),
    )


def _square_px(c: Candidate, board: BoardSpec) -> float:
    obj = board.object_points()[c.ids, :2] / board.square_m
    d_obj = np.linalg.norm(obj[:, None] - obj[None], axis=2)
    d_img = np.linalg.norm(c.xy[:, None] - c.xy[None], axis=2)
    near = (d_obj > 0.5) & (d_obj < 1.5)  # neighbouring points, one square apart
    return float(np.median(d_img[near] / d_obj[near])) if near.any() else 20.0


def detect_candidates(
    image: npt.NDArray[np.generic],
    board: BoardSpec,
    *,
    modality: Modality,
    detector: DetectorChoice = "auto",
    subpix_win: int | None = None,
) -> list[Candidate]:
    """Every detection of the board in one image (see the module docstring), unscored.

    Returns:
        The candidates (empty when the board is not found), in the order they were found.
    """
    import cv2

    thermal = modality == "thermal"
    fast = not thermal
    locate, last_resort, scoring = _methods(detector, board)
    found: list[Candidate] = []
    full = locate_variants(image, thermal=thermal, corners=board.corners)
    tried: set[tuple[str, str]] = set()

    def run_all(variants: list[Variant], methods: tuple[Method, ...]) -> None:
        for v in variants:
            for m in methods:
                if (v.name, m) in tried:
                    continue
                tried.add((v.name, m))
                c = _run(v, board, m, subpix_win=subpix_win, fast_check=fast)
                if c is not None:
                    found.append(c)

    for name, im in full:
        run_all([Variant(name, im, base=name)], locate)
        if found:
            break
    if not found:
        factor = upsample_factor(full[0][1].shape, thermal=thermal, square_px=None)
        for name, im in full if factor > 1 else []:
            up = np.asarray(
                cv2.resize(im, None, fx=factor, fy=factor, interpolation=cv2.INTER_CUBIC), np.uint8
            )
            run_all([Variant(f"{name}@x{factor}", up, float(factor), base=name)], locate)
            if found:
                break
    if not found and last_resort:
        run_all([Variant(n, im, base=n) for n, im in full[: 3 if thermal else 1]], last_resort)
    if not found:
        return []
    first = found[0]
    square = _square_px(first, board)
    bbox = (*first.xy.min(axis=0), *first.xy.max(axis=0))
    crops = scoring_variants(
        image,
        thermal=thermal,
        square_px=square,
        bbox_xyxy=(float(bbox[0]), float(bbox[1]), float(bbox[2]), float(bbox[3])),
        inverted=first.base.endswith("-inv"),
    )
    # a crop named like a full-frame variant already tried is the same image: not rerun
    run_all(crops, scoring)
    return found


def _aligned(c: Candidate, ref: Candidate) -> npt.NDArray[np.float64] | None:
    """``c``'s points in ``ref``'s order (a half-turn-symmetric board may come out reversed)."""
    if len(c.xy) != len(ref.xy) or not np.array_equal(c.ids, ref.ids):
        return None
    direct = float(np.mean(np.linalg.norm(c.xy - ref.xy, axis=1)))
    flipped = float(np.mean(np.linalg.norm(c.xy[::-1] - ref.xy, axis=1)))
    return c.xy if direct <= flipped else c.xy[::-1]


def choose(candidates: list[Candidate]) -> tuple[Candidate, dict[str, float]]:
    """The best candidate and its scores.

    Score = homography residual + RMS distance to the per-point median of all candidates (the
    agreement term needs at least three candidates). A candidate of the plain image is taken
    (plain or inverted, not resampled) when its score is within :data:`PLAIN_TOLERANCE` of the
    best.

    Returns:
        ``(winner, {"agreement_px": ..., "score": ...})``.
    """
    ref = min(candidates, key=lambda c: c.residual_px)
    stack = [a for a in (_aligned(c, ref) for c in candidates) if a is not None]
    median = np.median(np.stack(stack), axis=0) if len(stack) >= 3 else None
    scores: list[tuple[float, float]] = []
    for c in candidates:
        a = _aligned(c, ref)
        agree = (
            float(np.sqrt(np.mean(np.sum((a - median) ** 2, axis=1))))
            if median is not None and a is not None
            else 0.0
        )
        scores.append((c.residual_px + agree, agree))
    best = int(np.argmin([s for s, _ in scores]))
    plain = [
        i
        for i, c in enumerate(candidates)
        if c.base in ("plain", "plain-inv") and c.variant == c.base
    ]
    if plain:
        p = min(plain, key=lambda i: scores[i][0])
        factor, slack = PLAIN_TOLERANCE
        if scores[p][0] <= factor * scores[best][0] + slack:
            best = p
    return candidates[best], {"agreement_px": scores[best][1], "score": scores[best][0]}


def detect_in_image(
    image: npt.NDArray[np.generic],
    board: BoardSpec,
    *,
    modality: Modality,
    detector: DetectorChoice = "auto",
    subpix_win: int | None = None,
) -> Detection | None:
    """Detect the board in one image: all variants and detectors, the best-scored kept.

    Args:
        image: the image (any dtype: uint8, uint16 counts, float °C; gray or RGB).
        board: the board.
        modality: ``thermal`` images get the radiometric variants and no ``FAST_CHECK``.
        detector: ``auto`` (classic and SB on every variant), ``classic`` or ``sb``.
        subpix_win: classic detector's ``cornerSubPix`` half-window (None = adaptive).

    Returns:
        The winning detection (``method`` = ``"<variant>/<detector>"``; ``quality`` holds
        the residual, sharpness, agreement and the number of candidates), or None.
    """
    candidates = detect_candidates(
        image, board, modality=modality, detector=detector, subpix_win=subpix_win
    )
    if not candidates:
        return None
    win, scores = choose(candidates)
    quality = {
        "variant": win.variant,
        "detector": win.detector,
        "residual_px": round(win.residual_px, 4),
        "sharpness_px": None if not np.isfinite(win.sharpness_px) else round(win.sharpness_px, 3),
        "agreement_px": round(scores["agreement_px"], 4),
        "candidates": len(candidates),
    }
    det = Detection(xy=win.xy, ids=win.ids, method=f"{win.variant}/{win.detector}")
    return replace(det, quality=quality)
