"""The solutions of the calibration solves (leaf module: value types only).

:class:`CameraSolution` (one camera's ``calibrateCamera``) and :class:`StereoSolution` (the
thermal_from_rgb pose) are produced by :mod:`sedift_data.calibration.solve` and its helpers
and read by the pipeline, the verdict and the report.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.rig import Camera
from sedift_data.serde import field_options, to_jsonable

__all__ = ["DIST_NAMES", "INTRINSIC_NAMES", "CameraSolution", "StereoSolution"]

Array = npt.NDArray[np.float64]
_DETAIL = field_options(skip=True)  # kept in memory, left out of the JSON summaries
DIST_NAMES = ("k1", "k2", "p1", "p2", "k3")
INTRINSIC_NAMES = ("fx", "fy", "cx", "cy", *DIST_NAMES)


@dataclass(kw_only=True, eq=False)
class CameraSolution:
    """One camera's calibration.

    Attributes:
        camera: the solved camera.
        rms_px: overall reprojection RMS of the used views, pixels.
        std: standard deviations of fx, fy, cx, cy, k1, k2, p1, p2, k3.
        per_view_px: per-view reprojection RMS (used views, final solve).
        used: names of the views used.
        rejected: dropped views and why.

        rvecs, tvecs: board pose per used view (board -> camera, metres).
        residuals: per used view, (N, 2) detected minus reprojected points, pixels.
        points: per used view, (N, 2) detected points.
        ids: per used view, the board point ids.
    """

    camera: Camera
    rms_px: float
    std: dict[str, float]
    per_view_px: dict[str, float]
    used: list[str]
    rejected: dict[str, str]
    rvecs: dict[str, Array] = field(repr=False, metadata=_DETAIL)
    tvecs: dict[str, Array] = field(repr=False, metadata=_DETAIL)
    residuals: dict[str, Array] = field(repr=False, metadata=_DETAIL)
    points: dict[str, Array] = field(repr=False, metadata=_DETAIL)
    ids: dict[str, npt.NDArray[np.int64]] = field(repr=False, metadata=_DETAIL)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the per-view arrays left out)."""
        return to_jsonable(self)


@dataclass(kw_only=True, eq=False)
class StereoSolution:
    """The thermal_from_rgb pose (X_th = R X_rgb + t) and how well it is determined.

    Attributes:
        R: (3, 3) rotation.
        t: (3,) translation, metres.
        rms_px: stereo reprojection RMS over both cameras, pixels.
        per_view_px: per pair, the RMS over both cameras.
        used: pair names.
        t_std_m: (3,) standard error of t from the spread of per-view relative poses.
        t_spread_m: (3,) standard deviation of the per-view relative translations.
        rotation_std_deg: uncertainty of the rotation angle: the standard error of the per-view
            relative rotations combined with the principal points' standard deviations.
        method: ``fix-intrinsic``, ``joint`` or ``constrained``.
        rgb, thermal: the cameras (changed only by the joint refinement).
        constraints: what was held fixed.
        thermal_std: standard deviations of the refined thermal fx, fy, cx, cy (refine-thermal).
        refined_std: per refined camera, the fit's standard deviations of fx, fy, cx, cy.
        heldout_rms_px: stereo RMS on views the solution was not fitted to (k-fold), if
            there were enough pairs to measure it.
        heldout_folds: how many folds measured it (0: not measured).
        refinement: what the guarded refinement did (requested, accepted, reason, figures).
    """

    R: Array
    t: Array
    rms_px: float
    per_view_px: dict[str, float]
    used: list[str]
    t_std_m: Array
    t_spread_m: Array
    rotation_std_deg: float
    method: str
    rgb: Camera = field(metadata=_DETAIL)
    thermal: Camera = field(metadata=_DETAIL)
    constraints: dict[str, Any] = field(default_factory=dict)
    thermal_std: dict[str, float] = field(default_factory=dict)
    refined_std: dict[str, dict[str, float]] = field(default_factory=dict)
    heldout_rms_px: float | None = None
    heldout_folds: int = 0
    refinement: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the cameras are written by the rig, not here)."""
        return to_jsonable(self)
