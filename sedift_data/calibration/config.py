"""The options of a board calibration (``sedift-data calibrate``): :class:`CalibrationConfig`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from sedift_data.calibration.boards import BoardSpec
from sedift_data.defaults import MIN_DEPTH_M, OUT_SIZE_WH
from sedift_data.parallax import DEFAULT_DEPTHS_M
from sedift_data.serde import from_mapping, to_jsonable

__all__ = ["CalibrationConfig"]


@dataclass(frozen=True, kw_only=True)
class CalibrationConfig:
    """Options of a board calibration (``sedift-data calibrate``).

    Attributes:
        board: the calibration board.
        detector: chessboard detector: ``auto`` (classic and SB on every pre-processing
            variant, the best-scored detection kept), ``classic`` (OpenCV's sample pipeline)
            or ``sb``.
        subpix_win: classic detector's ``cornerSubPix`` half-window; None adapts it to the
            corner spacing (11 reproduces OpenCV's samples).
        fix_k3: hold k3 = 0 in both cameras.
        reject_outliers: drop outlier views by per-view reprojection error (reasons recorded).
        reject_factor: outlier threshold, multiple of the median per-view error.
        reject_min_px: never drop a view below this per-view error.
        min_views: fewest views per camera (and pairs for the stereo solve).
        refine: after the fixed-intrinsics stereo solve: ``thermal`` (default) refines the
            thermal camera with the pose and the board poses, the RGB camera held fixed;
            ``joint`` refines both cameras and the pose; ``none`` keeps the per-camera
            intrinsics. A refinement is kept only when it lowers the held-out stereo RMS and
            keeps every intrinsic within 3 sigma of its single-camera value
            (:mod:`sedift_data.calibration.refine`); otherwise the report says why.
        baseline_m: fix the baseline length to this measured value (metres).
        tz_zero: constrain t_z = 0.
        min_depth_m: the depth for the headline parallax bound.
        parallax_tol_px: tolerance for the depth beyond which the parallax stays below it.
        out_size_wh: the output grid the parallax refers to (landscape 640x480).
        depths_m: depths of the parallax table.
    """

    board: BoardSpec = field(default_factory=BoardSpec)
    detector: Literal["auto", "classic", "sb"] = "auto"
    subpix_win: int | None = None
    fix_k3: bool = False
    reject_outliers: bool = True
    reject_factor: float = 3.0
    reject_min_px: float = 1.0
    min_views: int = 3
    refine: Literal["none", "thermal", "joint"] = "thermal"
    baseline_m: float | None = None
    tz_zero: bool = False
    min_depth_m: float = MIN_DEPTH_M
    parallax_tol_px: float = 5.0
    out_size_wh: tuple[int, int] = OUT_SIZE_WH
    depths_m: tuple[float, ...] = DEFAULT_DEPTHS_M

    def __post_init__(self) -> None:
        if not isinstance(self.board, BoardSpec):
            raise ValueError("board must be a BoardSpec")
        if self.detector not in ("auto", "classic", "sb"):
            raise ValueError(f"detector must be auto, classic or sb, got {self.detector!r}")
        if self.subpix_win is not None and not 1 <= self.subpix_win <= 50:
            raise ValueError(f"subpix_win must be in 1..50, got {self.subpix_win}")
        if self.min_views < 1:
            raise ValueError(f"min_views must be >= 1, got {self.min_views}")
        if not self.reject_factor > 1:
            raise ValueError(f"reject_factor must be > 1, got {self.reject_factor}")
        if self.baseline_m is not None and not self.baseline_m > 0:
            raise ValueError(f"baseline_m must be > 0, got {self.baseline_m}")
        if self.refine not in ("none", "thermal", "joint"):
            raise ValueError(f"refine must be none, thermal or joint, got {self.refine!r}")
        if self.refine == "joint" and (self.baseline_m is not None or self.tz_zero):
            raise ValueError("joint refinement cannot be combined with a fixed baseline or t_z = 0")
        if not self.min_depth_m > 0 or not self.parallax_tol_px > 0:
            raise ValueError("min_depth_m and parallax_tol_px must be > 0")
        object.__setattr__(self, "depths_m", tuple(float(d) for d in self.depths_m))
        object.__setattr__(
            self, "out_size_wh", (int(self.out_size_wh[0]), int(self.out_size_wh[1]))
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the board by :meth:`BoardSpec.to_dict`)."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CalibrationConfig:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: On an unknown key, a wrongly typed or an invalid value.
        """
        return from_mapping(cls, d)
