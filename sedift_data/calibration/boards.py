"""Calibration boards: their geometry and their detection in one 8-bit image.

Boards (design.md section 5): chessboard (the classic detector with sub-pixel refinement, and
OpenCV's sector-based ``findChessboardCornersSB``), symmetric and asymmetric circle grids, and
ChArUco (the OpenCV >= 4.7 / 5 ``cv2.aruco.CharucoDetector`` API). ``corners`` is always the
pattern size OpenCV takes: inner corners ``(columns, rows)`` for chessboards and ChArUco
(a ChArUco board of ``corners`` has ``corners + 1`` squares), circles ``(columns, rows)`` for
circle grids. Points are returned row-major in OpenCV's order; object points are in metres.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.serde import field_options, from_mapping, to_jsonable

__all__ = ["BOARD_KINDS", "BoardSpec", "Detection", "detect_board"]

BoardKind = Literal["chessboard", "circles", "acircles", "charuco"]
BOARD_KINDS: tuple[str, ...] = ("chessboard", "circles", "acircles", "charuco")


@dataclass(frozen=True, kw_only=True)
class BoardSpec:
    """A calibration board.

    Attributes:
        kind: ``chessboard``, ``circles`` (symmetric grid), ``acircles`` (asymmetric grid) or
            ``charuco``.
        corners: ``(columns, rows)``: inner corners (chessboard, ChArUco) or circles.
        square_mm: square size (chessboard, ChArUco) or circle spacing (circle grids; for an
            asymmetric grid the distance between neighbouring circles of one row is 2x this).
        marker_mm: ChArUco marker side (default 0.75 x ``square_mm``).
        dictionary: ChArUco ArUco dictionary name, e.g. ``DICT_4X4_50``.
    """

    kind: BoardKind = "chessboard"
    corners: tuple[int, int] = field(default=(9, 6), metadata=field_options(required=True))
    square_mm: float = field(default=25.0, metadata=field_options(required=True))

    marker_mm: float | None = None
    dictionary: str = "DICT_4X4_50"

    def __post_init__(self) -> None:
        if self.kind not in BOARD_KINDS:
            raise ValueError(f"board kind must be one of {BOARD_KINDS}, got {self.kind!r}")
        if len(self.corners) != 2 or min(self.corners) < 2:
            raise ValueError(f"corners must be (columns, rows) >= 2, got {self.corners}")
        object.__setattr__(self, "corners", (int(self.corners[0]), int(self.corners[1])))
        if not self.square_mm > 0:
            raise ValueError(f"square_mm must be > 0, got {self.square_mm}")
        if self.kind == "charuco":
            marker = 0.75 * self.square_mm if self.marker_mm is None else self.marker_mm
            if not 0 < marker < self.square_mm:
                raise ValueError(f"marker_mm must be in (0, square_mm), got {marker}")
            object.__setattr__(self, "marker_mm", float(marker))
            import cv2

            if not self.dictionary.startswith("DICT_") or not hasattr(cv2.aruco, self.dictionary):
                raise ValueError(
                    f"unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_4X4_50, DICT_5X5_100)"
                )

    @property
    def n_points(self) -> int:
        """Number of points of a complete detection."""
        return self.corners[0] * self.corners[1]

    @property
    def square_m(self) -> float:
        """Square size (or circle spacing) in metres."""
        return self.square_mm / 1000.0

    def object_points(self) -> npt.NDArray[np.float64]:
        """(N, 3) board points in metres (z = 0), in the order the detectors return them."""
        cols, rows = self.corners
        s = self.square_m
        if self.kind == "acircles":
            pts = [((2 * j + i % 2) * s, i * s, 0.0) for i in range(rows) for j in range(cols)]
            return np.array(pts, dtype=np.float64)
        if self.kind == "charuco":
            # ChArUco chessboard corners start one square in from the board's corner
            gx, gy = np.meshgrid(np.arange(1, cols + 1), np.arange(1, rows + 1))
        else:
            gx, gy = np.meshgrid(np.arange(cols), np.arange(rows))
        return np.stack([gx.ravel() * s, gy.ravel() * s, np.zeros(cols * rows)], axis=1)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the rig file's ``board`` field)."""
        out = to_jsonable(self)
        if self.kind != "charuco":  # the marker and its dictionary belong to ChArUco only
            del out["marker_mm"], out["dictionary"]
        return out

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> BoardSpec:
        """Inverse of :meth:`to_dict` (``corners`` and ``square_mm`` are required).

        Raises:
            ValueError: On an unknown or missing key, a wrongly typed or an invalid value.
        """
        return from_mapping(cls, d)


@dataclass(frozen=True, kw_only=True, eq=False)
class Detection:
    """Board points found in one image.

    Attributes:
        xy: (N, 2) float64 image points, pixel-centre convention.
        ids: (N,) int indices into :meth:`BoardSpec.object_points` (all of them for grids).
        method: the pre-processing variant and detector that found it, e.g.
            ``"bg9.5@x2/sb-exhaustive"``.
        quality: how good the winning detection is (filled by the scored detection of
            :func:`sedift_data.calibration.detection.detect_in_image`): ``residual_px`` (RMS
            residual of the board homography), ``sharpness_px`` (OpenCV's
            ``estimateChessboardSharpness``, edge width in input px), ``agreement_px`` (RMS
            distance to the median of all candidate detections), ``candidates`` (how many
            variant/detector runs found the board), ``variant``, ``detector``.
    """

    xy: npt.NDArray[np.float64]
    ids: npt.NDArray[np.int64]
    method: str
    quality: dict[str, Any] = field(default_factory=dict)


def _subpix_window(xy: npt.NDArray[np.float64], corners: tuple[int, int]) -> int:
    """Half-size of the cornerSubPix window: 11 (OpenCV's samples) unless the squares are small."""
    cols, rows = corners
    grid = xy.reshape(rows, cols, 2)
    spacing = min(
        float(np.linalg.norm(np.diff(grid, axis=1), axis=2).min()) if cols > 1 else np.inf,
        float(np.linalg.norm(np.diff(grid, axis=0), axis=2).min()) if rows > 1 else np.inf,
    )
    return int(max(2, min(11, round(0.4 * spacing))))


def _chessboard_classic(
    gray: npt.NDArray[np.uint8], board: BoardSpec, subpix_win: int | None, fast_check: bool
) -> npt.NDArray[np.float64] | None:
    import cv2

    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    if fast_check:
        flags |= cv2.CALIB_CB_FAST_CHECK
    ok, corners = cv2.findChessboardCorners(gray, board.corners, flags=flags)
    if not ok:
        return None
    xy = corners.reshape(-1, 2).astype(np.float64)
    win = _subpix_window(xy, board.corners) if subpix_win is None else int(subpix_win)
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 0.01)
    refined = cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), criteria)
    return np.asarray(refined.reshape(-1, 2), dtype=np.float64)


def _chessboard_sb(
    gray: npt.NDArray[np.uint8], board: BoardSpec, flags: int
) -> npt.NDArray[np.float64] | None:
    import cv2

    # SB's corners are used as they are: on real heated boards (uav_rgbt_6x5) a cornerSubPix
    # pass moves them by 1-2 px and doubles the RMS, and against the true corners of a
    # synthetic session they are the most accurate we have (docs/calibration.md)
    ok, corners = cv2.findChessboardCornersSB(gray, board.corners, flags=flags)
    if not ok:
        return None
    return np.asarray(corners.reshape(-1, 2), dtype=np.float64)


def _circles(gray: npt.NDArray[np.uint8], board: BoardSpec) -> npt.NDArray[np.float64] | None:
    import cv2

    flags = (
        cv2.CALIB_CB_ASYMMETRIC_GRID if board.kind == "acircles" else cv2.CALIB_CB_SYMMETRIC_GRID
    )
    ok, centres = cv2.findCirclesGrid(gray, board.corners, flags=flags)
    if not ok:
        return None
    return np.asarray(centres.reshape(-1, 2), dtype=np.float64)


def _charuco(
    gray: npt.NDArray[np.uint8], board: BoardSpec
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]] | None:
    import cv2

    aruco = cv2.aruco
    name = board.dictionary
    if not hasattr(aruco, name):
        raise ValueError(f"unknown ArUco dictionary {name!r} (e.g. DICT_4X4_50, DICT_5X5_100)")
    dictionary = aruco.getPredefinedDictionary(getattr(aruco, name))
    squares = (board.corners[0] + 1, board.corners[1] + 1)
    cb = aruco.CharucoBoard(
        squares, board.square_m, float(board.marker_mm or 0) / 1000.0, dictionary
    )
    ch_corners, ch_ids, _, _ = aruco.CharucoDetector(cb).detectBoard(gray)
    if ch_ids is None or len(ch_ids) < 6:  # fewer than 6 corners do not constrain a pose well
        return None
    return (
        np.asarray(ch_corners, dtype=np.float64).reshape(-1, 2),
        np.asarray(ch_ids, dtype=np.int64).ravel(),
    )


Method = Literal["classic", "sb", "sb-exhaustive"]


def detect_board(
    gray: npt.NDArray[np.uint8],
    board: BoardSpec,
    *,
    methods: tuple[Method, ...] = ("classic", "sb"),
    subpix_win: int | None = None,
    fast_check: bool = True,
) -> Detection | None:
    """Find the board in one 8-bit grayscale image.

    Args:
        gray: (H, W) uint8 image.
        board: the board.
        methods: chessboard detectors tried in turn: ``classic`` (``findChessboardCorners`` with
            ``cornerSubPix``, OpenCV's sample pipeline), ``sb`` (``findChessboardCornersSB``)
            and ``sb-exhaustive`` (SB with the exhaustive and accuracy flags, slower). Circle
            grids and ChArUco have one detector each and ignore this.
        subpix_win: half-size of the ``cornerSubPix`` window of the classic detector. None
            (default) adapts it: 11 px like OpenCV's samples, but at most 0.4 x the smallest
            corner spacing, so that the window never reaches the neighbouring corners. 11
            reproduces OpenCV's calibration samples exactly.
        fast_check: classic detector: ``CALIB_CB_FAST_CHECK`` (a quick rejection of images
            without a board). It also drops real low-contrast heated boards early, so the
            thermal tries run without it.

    The same inputs give the same detection whatever ran before: OpenCV's global RNG is
    reset first (``cv2.setRNGSeed(-1)``), a side effect on it.

    Returns:
        The detection, or None when the board is not found.

    Raises:
        ValueError: If ``gray`` is not a 2-D uint8 array, or the ChArUco dictionary is unknown.
    """
    import cv2

    if gray.dtype != np.uint8 or gray.ndim != 2:
        raise ValueError(f"detect_board needs a (H, W) uint8 image, got {gray.dtype} {gray.shape}")
    # OpenCV's detectors draw from its global RNG: without a fixed start a detection depended
    # on what the process had run before (a thermal view of the UAV set gave 6 or 7
    # candidates, and a test failed now and then). With it, it depends on its inputs alone.
    cv2.setRNGSeed(-1)
    all_ids = np.arange(board.n_points, dtype=np.int64)
    if board.kind in ("circles", "acircles"):
        xy = _circles(gray, board)
        return None if xy is None else Detection(xy=xy, ids=all_ids, method="circles")
    if board.kind == "charuco":
        found = _charuco(gray, board)
        return None if found is None else Detection(xy=found[0], ids=found[1], method="charuco")
    for name in methods:
        if name == "classic":
            xy = _chessboard_classic(gray, board, subpix_win, fast_check)
        elif name == "sb":
            xy = _chessboard_sb(gray, board, 0)
        elif name == "sb-exhaustive":
            xy = _chessboard_sb(gray, board, cv2.CALIB_CB_EXHAUSTIVE | cv2.CALIB_CB_ACCURACY)
        else:
            raise ValueError(f"unknown chessboard detector {name!r} (classic, sb, sb-exhaustive)")
        if xy is not None:
            return Detection(xy=xy, ids=all_ids, method=name)
    return None
