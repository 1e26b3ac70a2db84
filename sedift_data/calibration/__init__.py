"""Board calibration of an RGB-thermal rig: detection, solves, report, factory PiP alignment.

See docs/calibration.md. OpenCV, scipy and matplotlib are imported inside the functions that
need them, so importing this package stays cheap.
"""

from __future__ import annotations

from sedift_data.calibration.boards import BoardSpec, Detection, detect_board
from sedift_data.calibration.config import CalibrationConfig
from sedift_data.calibration.pip import rig_from_pip, rig_from_pip_files
from sedift_data.calibration.pipeline import (
    calibrate_rig,
    calibrate_rig_from_views,
    run_calibration,
)
from sedift_data.calibration.refine import refine_stereo
from sedift_data.calibration.report import format_calibration_summary, write_report
from sedift_data.calibration.result import CalibrationResult, write_calibration
from sedift_data.calibration.solutions import CameraSolution, StereoSolution
from sedift_data.calibration.solve import calibrate_camera, calibrate_stereo
from sedift_data.calibration.verdict import Verdict, VerdictThresholds, judge

__all__ = [
    "BoardSpec",
    "CalibrationConfig",
    "CalibrationResult",
    "CameraSolution",
    "Detection",
    "StereoSolution",
    "Verdict",
    "VerdictThresholds",
    "calibrate_camera",
    "calibrate_rig",
    "calibrate_rig_from_views",
    "calibrate_stereo",
    "detect_board",
    "format_calibration_summary",
    "judge",
    "refine_stereo",
    "rig_from_pip",
    "rig_from_pip_files",
    "run_calibration",
    "write_calibration",
    "write_report",
]
