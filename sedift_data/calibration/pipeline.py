"""``calibrate_rig``: board folder -> detections -> per-camera and stereo solves -> rig, verdict."""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from sedift_data.calibration.config import CalibrationConfig
from sedift_data.calibration.refine import refine_stereo
from sedift_data.calibration.report import write_report
from sedift_data.calibration.result import CalibrationResult, board_coverage, write_calibration
from sedift_data.calibration.solutions import CameraSolution, StereoSolution
from sedift_data.calibration.solve import calibrate_camera
from sedift_data.calibration.verdict import Verdict, judge
from sedift_data.calibration.views import ViewDetection, detect_views, find_board_views
from sedift_data.errors import CalibrationError
from sedift_data.parallax import ParallaxTable, parallax_table
from sedift_data.rig import Rig

# CalibrationConfig, CalibrationResult, Verdict, judge and write_calibration live in leaf
# modules (config, result, verdict); they are re-exported here, where they were first defined
__all__ = [
    "CalibrationConfig",
    "CalibrationResult",
    "Verdict",
    "calibrate_rig",
    "calibrate_rig_from_views",
    "judge",
    "run_calibration",
    "write_calibration",
]

logger = logging.getLogger(__name__)


def calibrate_rig(
    board_dir: str | Path,
    config: CalibrationConfig,
    *,
    on_view: Callable[[int, int, str], None] | None = None,
) -> CalibrationResult:
    """Calibrate the cameras (and the rig, if both modalities are present) from board views.

    Args:
        board_dir: FLIR board captures, or the paired layout ``rgb/`` + ``thermal/`` (one of
            them alone calibrates that camera alone).
        config: the options.
        on_view: called as ``on_view(done, total, name)`` after each view's detection
            (progress).

    Returns:
        The result; ``result.rig`` is None when only one camera was calibrated.

    Raises:
        InputNotFoundError: If the folder does not exist or holds no images.
        CalibrationError: If no board is found anywhere, too few views have it, the pairs do
            not match, or a solve fails.
    """
    root = Path(board_dir)
    sources, modalities = find_board_views(root)
    views = detect_views(
        sources,
        config.board,
        modalities=modalities,
        detector=config.detector,
        subpix_win=config.subpix_win,
        on_view=on_view,
    )
    return calibrate_rig_from_views(views, config, modalities=modalities, board_dir=root)


def calibrate_rig_from_views(
    views: Sequence[ViewDetection],
    config: CalibrationConfig,
    *,
    modalities: tuple[str, ...],
    board_dir: str | Path,
) -> CalibrationResult:
    """The solving half of :func:`calibrate_rig`, from views whose boards were already detected.

    Cameras, stereo, rig, parallax table and verdict, exactly as :func:`calibrate_rig` computes
    them after its detection. The views come from
    :func:`~sedift_data.calibration.views.detect_views`, or are read back from a record of an
    earlier detection.

    Args:
        views: one :class:`ViewDetection` per board view, in name order.
        config: the options (its detector options are not used here).
        modalities: the cameras to calibrate (``("rgb", "thermal")`` for a rig).
        board_dir: the folder the views came from (recorded in the result and named in errors).

    Returns:
        The result, as :func:`calibrate_rig` returns it for the same detections.

    Raises:
        CalibrationError: If no board is found anywhere, too few views have it, the pairs do
            not match, or a solve fails.
    """
    import cv2

    root = Path(board_dir)
    sources = [v.source for v in views]
    found = {m: {v.name: v.detections[m] for v in views if m in v.detections} for m in modalities}
    if not any(found.values()):
        reasons = sorted({r for v in views for r in v.reasons.values()})
        raise CalibrationError(
            f"no {config.board.kind} with {config.board.corners[0]}x{config.board.corners[1]} "
            f"corners found in any of {len(views)} view(s) ({'; '.join(reasons)[:300]}); "
            "check --board and --corners (inner corners, columns x rows)",
            path=root,
        )
    if len(modalities) == 2:
        both = set(found["rgb"]) & set(found["thermal"])
        rgb_names = {s.name for s in sources if s.kind == "flir" or s.rgb_path is not None}
        th_names = {s.name for s in sources if s.kind == "flir" or s.thermal_path is not None}
        if not rgb_names & th_names:
            raise CalibrationError(
                f"rgb/ and thermal/ share no file names (rgb e.g. {sorted(rgb_names)[:3]}, "
                f"thermal e.g. {sorted(th_names)[:3]}); pairs are matched by name",
                path=root,
            )
        if not both:
            raise CalibrationError(
                f"the board was never found in both images of a pair (rgb in {len(found['rgb'])}, "
                f"thermal in {len(found['thermal'])} view(s))",
                path=root,
            )
    cameras: dict[str, CameraSolution] = {}
    for m in modalities:
        size = next(v.sizes_wh[m] for v in views if m in v.sizes_wh)
        cameras[m] = calibrate_camera(
            found[m],
            config.board,
            size,
            fix_k3=config.fix_k3,
            reject_outliers=config.reject_outliers,
            reject_factor=config.reject_factor,
            reject_min_px=config.reject_min_px,
            min_views=config.min_views,
            label=m,
        )
    coverage = {m: board_coverage(s) for m, s in cameras.items()}
    stereo: StereoSolution | None = None
    rig: Rig | None = None
    table: ParallaxTable | None = None
    if len(modalities) == 2:
        stereo = refine_stereo(
            cameras["rgb"],
            cameras["thermal"],
            config.board,
            mode=config.refine,
            fix_k3=config.fix_k3,
            baseline_m=config.baseline_m,
            tz_zero=config.tz_zero,
            min_views=config.min_views,
        )
        rig = Rig(rgb=stereo.rgb, thermal=stereo.thermal, R=stereo.R, t=stereo.t, source="board")
        table = parallax_table(
            rig,
            depths_m=config.depths_m,
            tol_px=config.parallax_tol_px,
            out_size_wh=config.out_size_wh,
        )
    verdict = judge(
        cameras,
        stereo,
        coverage,
        table,
        min_depth_m=config.min_depth_m,
        tol_px=config.parallax_tol_px,
    )
    result = CalibrationResult(
        config=config,
        board_dir=root,
        views=list(views),
        cameras=cameras,
        stereo=stereo,
        rig=None,
        parallax=table,
        coverage=coverage,
        verdict=verdict,
    )
    if rig is not None and stereo is not None and table is not None:
        result.rig = Rig(
            rgb=rig.rgb,
            thermal=rig.thermal,
            R=rig.R,
            t=rig.t,
            source="board",
            rms={
                "rgb": cameras["rgb"].rms_px,
                "thermal": cameras["thermal"].rms_px,
                "stereo": stereo.rms_px,
                **(
                    {}
                    if stereo.heldout_rms_px is None
                    else {"stereo_heldout": stereo.heldout_rms_px}
                ),
            },
            std={
                "rgb": cameras["rgb"].std,
                "thermal": {**cameras["thermal"].std, **stereo.refined_std.get("thermal", {})},
                **(
                    {"rgb": {**cameras["rgb"].std, **stereo.refined_std["rgb"]}}
                    if "rgb" in stereo.refined_std
                    else {}
                ),
                "t_m": stereo.t_std_m.tolist(),
                "t_spread_m": stereo.t_spread_m.tolist(),
                "rotation_deg": stereo.rotation_std_deg,
                "baseline_m": float(np.linalg.norm(stereo.t_std_m)),
            },
            board=config.board.to_dict(),
            views={
                "used": stereo.used,
                "rejected": result.rejected_views(),
                "detections": result.detections(),
            },
            parallax=table.to_dict(),
            opencv=cv2.__version__,
            extra={
                "stereo_method": stereo.method,
                "refinement": stereo.refinement,
                "constraints": stereo.constraints,
                "verdict": verdict.to_dict(),
                "coverage": coverage,
            },
        )
    return result


def run_calibration(
    board_dir: str | Path,
    config: CalibrationConfig,
    *,
    out: str | Path | None = None,
    report_dir: str | Path | None = None,
    on_view: Callable[[int, int, str], None] | None = None,
) -> CalibrationResult:
    """:func:`calibrate_rig`, then write the rig (or camera) file and the report, if asked.

    Raises:
        InputNotFoundError, CalibrationError: as :func:`calibrate_rig`.
    """
    result = calibrate_rig(board_dir, config, on_view=on_view)
    if out is not None:
        write_calibration(result, out)
    if report_dir is not None:
        write_report(result, report_dir)
    return result
