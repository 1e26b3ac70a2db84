"""Real board images (../shared/samples/calib) against reference.json.

opencv_stereo_9x6: OpenCV's own stereo sample; the reference is "plain OpenCV calls", i.e.
OpenCV's sample pipeline: findChessboardCorners + cornerSubPix with an 11 px half-window
(``detector="classic", subpix_win=11``). Tolerances: 0.01 px RMS, 0.1 % in fx (the issue's).
The default detector's end-to-end solve starts from its recorded detections
(tests/fixtures/board_detections/, kept honest by image hashes, two views detected again here
and the full detection as a ``slow`` test). uav_rgbt_6x5_pairs47 is in
test_calibration_uav47.py.
"""

from __future__ import annotations

import json
import os
import pathlib
import sys

import cv2
import numpy as np
import pytest

from sedift_data.calibration.boards import BoardSpec
from sedift_data.calibration.pipeline import (
    CalibrationConfig,
    calibrate_rig,
    calibrate_rig_from_views,
)
from sedift_data.calibration.solve import calibrate_camera, calibrate_stereo
from sedift_data.calibration.views import detect_views, find_board_views

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "fixtures"))
import board_detections as record


def _version_key(available: list[str]) -> str:
    """This OpenCV's version if the reference has it, else the closest one."""
    if cv2.__version__ in available:
        return cv2.__version__

    def parse(v: str) -> tuple[int, ...]:
        return tuple(int(x) for x in v.split(".")[:3])

    mine = np.array(parse(cv2.__version__))
    return min(available, key=lambda v: float(np.abs(np.array(parse(v)) - mine) @ [1e4, 1e2, 1]))


@pytest.fixture(scope="module")
def reference(shared_samples: pathlib.Path) -> dict:
    return json.loads((shared_samples / "calib" / "reference.json").read_text())["summary"]


def _link_pairs(
    src: pathlib.Path, dst: pathlib.Path, pattern: str, modality: str, strip: str
) -> None:
    (dst / modality).mkdir(parents=True, exist_ok=True)
    for f in sorted(src.glob(pattern)):
        os.symlink(f, dst / modality / f.name.replace(strip, ""))


@pytest.fixture(scope="module")
def stereo_9x6(shared_samples: pathlib.Path, tmp_path_factory: pytest.TempPathFactory):
    src = shared_samples / "calib" / "opencv_stereo_9x6"
    folder = tmp_path_factory.mktemp("stereo_9x6")
    _link_pairs(src, folder, "left*.jpg", "rgb", "left")  # "rgb" = left camera
    _link_pairs(src, folder, "right*.jpg", "thermal", "right")  # "thermal" = right camera
    board = BoardSpec(corners=(9, 6), square_mm=1000.0)  # T in squares, as the reference
    sources, modalities = find_board_views(folder)
    views = detect_views(sources, board, modalities=modalities, detector="classic", subpix_win=11)
    dets = {m: {v.name: v.detections[m] for v in views if m in v.detections} for m in modalities}
    return folder, board, views, dets


def _check_camera(sol, ref: dict) -> None:
    assert sol.rms_px == pytest.approx(ref["rms"], abs=0.01)
    assert sol.camera.fx == pytest.approx(ref["fx"], rel=0.001)
    assert sol.camera.fy == pytest.approx(ref["fy"], rel=0.001)
    assert sol.camera.cx == pytest.approx(ref["cx"], abs=0.5)
    assert sol.camera.cy == pytest.approx(ref["cy"], abs=0.5)


@pytest.mark.parametrize(("modality", "camera"), [("rgb", "left"), ("thermal", "right")])
def test_opencv_stereo_per_camera_matches_reference(
    stereo_9x6, reference, modality, camera
) -> None:
    _, board, views, dets = stereo_9x6
    refs = reference["opencv_stereo_9x6"]["cameras"][camera]
    ref = refs[_version_key(list(refs))]
    assert len(dets[modality]) == ref["n_views"] == 13
    size = views[0].sizes_wh[modality]
    plain = calibrate_camera(dets[modality], board, size, reject_outliers=False)
    _check_camera(plain, ref)
    np.testing.assert_allclose(plain.camera.dist, ref["dist"], atol=2e-4)
    assert plain.std["fx"] == pytest.approx(ref["std_fx"], rel=0.05)
    _check_camera(
        calibrate_camera(dets[modality], board, size, reject_outliers=False, fix_k3=True),
        ref["fix_k3"],
    )
    # default outlier rejection drops exactly the reference's outlier view
    inliers = calibrate_camera(dets[modality], board, size)
    assert sorted(inliers.rejected) == ref["inliers"]["dropped"] == ["02"]
    _check_camera(inliers, ref["inliers"])


def _rotation_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))))


def test_opencv_stereo_extrinsics_match_reference(stereo_9x6, reference) -> None:
    _, board, views, dets = stereo_9x6
    size = views[0].sizes_wh["rgb"]
    st_ref = reference["opencv_stereo_9x6"]["stereo"]
    cams = {
        m: calibrate_camera(dets[m], board, size, reject_outliers=False) for m in ("rgb", "thermal")
    }
    for key, kwargs in (("fix_intrinsic", {}), ("joint_refine", {"joint": True})):
        ref = st_ref[key][_version_key(list(st_ref[key]))]
        st = calibrate_stereo(cams["rgb"], cams["thermal"], board, **kwargs)
        assert len(st.used) == ref["n_pairs"]
        assert st.rms_px == pytest.approx(ref["rms"], abs=0.01), key
        np.testing.assert_allclose(st.t, ref["T"], atol=2e-3 * ref["T_norm"])
        assert _rotation_deg(st.R) == pytest.approx(ref["rotation_deg"], abs=0.01)
    # with the default outlier rejection (view 02 dropped in both cameras)
    ref = st_ref["fix_intrinsic_inliers"][_version_key(list(st_ref["fix_intrinsic_inliers"]))]
    cams = {m: calibrate_camera(dets[m], board, size) for m in ("rgb", "thermal")}
    st = calibrate_stereo(cams["rgb"], cams["thermal"], board)
    assert len(st.used) == ref["n_pairs"] == 12
    assert st.rms_px == pytest.approx(ref["rms"], abs=0.01)
    np.testing.assert_allclose(st.t, ref["T"], atol=2e-3 * ref["T_norm"])


@pytest.fixture(scope="module")
def recorded_9x6(shared_samples: pathlib.Path) -> tuple[dict, list]:
    # the default detector's detections of these images (tests/fixtures/board_detections/):
    # about 50 CPU-s to detect again, most of it the thermal variants on the right images
    return record.read(shared_samples, "opencv_stereo_9x6")


def test_the_9x6_record_describes_these_images(shared_samples: pathlib.Path, recorded_9x6) -> None:
    doc, views = recorded_9x6
    assert doc["images_sha256"] == record.image_hashes(shared_samples, "opencv_stereo_9x6"), (
        record.REGENERATE
    )
    assert len(views) == 13 and all(set(v.detections) == {"rgb", "thermal"} for v in views)


def test_the_default_detector_finds_the_recorded_9x6_corners_again(
    shared_samples: pathlib.Path, recorded_9x6
) -> None:
    # 02: the right image's winner is a background-removed variant; 05: the left image's
    # winner is the classic detector, the right one's SB-exhaustive
    doc, views = recorded_9x6
    want = [v for v in views if v.name in ("02", "05")]
    assert [v.detections["thermal"].quality["variant"] for v in want] == ["bg19.7", "plain"]
    got = record.detect(shared_samples, "opencv_stereo_9x6", ["02", "05"])
    record.assert_same_detections(got, want, xy_tol_px=record.corner_tolerance_px(doc))


def _end_to_end_default_checks(res) -> None:
    assert res.rig is not None and len(res.stereo.used) >= 11
    assert res.stereo.rms_px < 0.5
    assert float(np.linalg.norm(res.rig.t)) == pytest.approx(3.34, rel=0.02)


def test_opencv_stereo_end_to_end_with_default_detector(stereo_9x6, recorded_9x6) -> None:
    # the default detector (its recorded detections) and refinement on the same images
    folder, board, _, _ = stereo_9x6
    _, views = recorded_9x6
    assert board == record.board("opencv_stereo_9x6")
    config = CalibrationConfig(board=board)
    res = calibrate_rig_from_views(views, config, modalities=("rgb", "thermal"), board_dir=folder)
    _end_to_end_default_checks(res)


@pytest.mark.slow
def test_opencv_stereo_end_to_end_with_default_detection_of_every_image(
    stereo_9x6, recorded_9x6
) -> None:
    # calibrate_rig itself, detecting every image: the record's detections and the same checks
    folder, board, _, _ = stereo_9x6
    doc, views = recorded_9x6
    res = calibrate_rig(folder, CalibrationConfig(board=board))
    record.assert_same_detections(res.views, views, xy_tol_px=record.corner_tolerance_px(doc))
    _end_to_end_default_checks(res)


def test_opencv_stereo_cli_recipe_reproduces_plain_opencv(stereo_9x6, reference) -> None:
    # `calibrate --detector classic --subpix-win 11 --refine none --no-reject` end to end
    folder, board, _, _ = stereo_9x6
    config = CalibrationConfig(
        board=board, detector="classic", subpix_win=11, refine="none", reject_outliers=False
    )
    res = calibrate_rig(folder, config)
    cams = reference["opencv_stereo_9x6"]["cameras"]
    for modality, camera in (("rgb", "left"), ("thermal", "right")):
        ref = cams[camera][_version_key(list(cams[camera]))]
        assert len(res.cameras[modality].used) == ref["n_views"] == 13
        _check_camera(res.cameras[modality], ref)
    st = reference["opencv_stereo_9x6"]["stereo"]["fix_intrinsic"]
    ref = st[_version_key(list(st))]
    assert res.stereo.rms_px == pytest.approx(ref["rms"], abs=0.01)
    assert float(np.linalg.norm(res.rig.t)) == pytest.approx(ref["T_norm"], rel=0.001)
    assert res.stereo.refinement["requested"] == "none" and res.stereo.heldout_rms_px > 0
