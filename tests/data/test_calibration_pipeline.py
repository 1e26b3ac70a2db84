"""calibrate_rig end to end on rendered board views with a known rig (paired layout and FLIR
files), single-modality folders, the report, and bad input."""

from __future__ import annotations

import json
import pathlib
import shutil

import cv2
import numpy as np
import pytest

from sedift_data.calibration._synthetic import mapping_errors_px, write_paired_board_set
from sedift_data.calibration.boards import BoardSpec, Detection
from sedift_data.calibration.pipeline import (
    CalibrationConfig,
    calibrate_rig,
    run_calibration,
    write_calibration,
)
from sedift_data.calibration.report import format_calibration_summary, write_report
from sedift_data.calibration.views import make_pair_order_consistent
from sedift_data.errors import CalibrationError, InputNotFoundError, RigFileError
from sedift_data.rig import Camera, Rig, read_rig

BOARD = BoardSpec(corners=(9, 6), square_mm=40)


def _truth() -> Rig:
    rgb = Camera(
        K=[[520.0, 0, 322.3], [0, 521.0, 238.1], [0, 0, 1]],
        dist=[-0.12, 0.05, 0.0005, -0.0003, 0],
        size_wh=(640, 480),
    )
    th_native = Camera(
        K=[[150.0, 0, 80.7], [0, 150.5, 58.9], [0, 0, 1]],
        dist=[-0.2, 0.1, 0, 0, 0],
        size_wh=(160, 120),
    )
    R, _ = cv2.Rodrigues(np.radians([0.4, -0.6, 0.2]))
    return Rig(
        rgb=rgb,
        thermal=th_native.scaled((640, 480)),
        R=R,
        t=[-0.011, 0.001, 0.0005],
        source="truth",
    )


@pytest.fixture(scope="module")
def board_set(tmp_path_factory: pytest.TempPathFactory):
    # FLIR-like thermal: rendered on the native 160x120 grid, blurred, inverted polarity
    # (black squares warmer), upsampled 4x, stored as 16-bit counts over a warm gradient
    folder = tmp_path_factory.mktemp("boards")
    return write_paired_board_set(folder, _truth(), BOARD, n_views=10, thermal_native_wh=(160, 120))


@pytest.fixture(scope="module")
def classic_result(board_set):
    # OpenCV's classic detector: unbiased corners on these blurred, upsampled thermal boards
    # (the default SB detector's corners shift the thermal principal point by ~3 px here;
    # the default pipeline is checked against its targets on a synth_session in
    # test_calibration_synth.py)
    return calibrate_rig(board_set.folder, CalibrationConfig(board=BOARD, detector="classic"))


def _angle_deg(Ra, Rb) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


def test_known_rig_is_recovered_from_rendered_views(board_set, classic_result) -> None:
    truth, res = board_set.rig, classic_result
    assert res.rig is not None and res.rig.source == "board"
    for m, cam in (("rgb", truth.rgb), ("thermal", truth.thermal)):
        got = res.cameras[m].camera
        assert got.fx == pytest.approx(cam.fx, rel=0.01), m
        assert got.fy == pytest.approx(cam.fy, rel=0.01), m
        assert abs(got.cx - cam.cx) < 2.0 and abs(got.cy - cam.cy) < 2.0, m
        assert len(res.cameras[m].used) >= (10 if m == "rgb" else 8), (
            m
        )  # classic misses a few blurry thermal boards
    # 10 views; the guarded refinement keeps the thermal camera next to its own solve, whose
    # corner bias on these blurred renders tilts R by 0.2 deg (an unguarded one reached 0.1)
    assert _angle_deg(res.rig.R, truth.R) < 0.25
    np.testing.assert_allclose(res.rig.t, truth.t, atol=0.004)
    error, excess = mapping_errors_px(res.rig, truth)  # points at 10-200 m
    assert error.max() < 1.0, error.max()
    assert excess.max() < 1.0, excess.max()


def test_rig_file_and_report(classic_result, tmp_path: pathlib.Path) -> None:
    res = classic_result
    write_calibration(res, tmp_path / "rig.json")
    write_report(res, tmp_path / "report")
    rig = read_rig(tmp_path / "rig.json")
    assert rig.source == "board" and rig.opencv == cv2.__version__
    assert set(rig.rms) == {"rgb", "thermal", "stereo", "stereo_heldout"}
    assert rig.rms["stereo_heldout"] == pytest.approx(res.stereo.heldout_rms_px)
    # per view: the winning variant, detector and its residual
    det = rig.views["detections"][rig.views["used"][0]]["thermal"]
    assert det["method"] == f"{det['variant']}/{det['detector']}"
    assert det["detector"] == "classic" and 0 < det["residual_px"] < 1.0 and det["candidates"] >= 1
    ref = rig.extra["refinement"]
    assert ref["requested"] == "thermal" and ref["heldout_folds"] == 5
    assert ref["reason"].startswith("accepted" if ref["accepted"] else "rejected")
    assert rig.board["corners"] == [9, 6] and rig.board["square_mm"] == 40
    assert len(rig.views["used"]) >= 8
    assert rig.parallax["depths_m"] == [1.0, 2.5, 5.0, 10.0, 50.0] and rig.parallax["tol_px"] == 5.0
    assert rig.extra["verdict"] == res.verdict.to_dict()
    files = {p.name for p in (tmp_path / "report").iterdir()}
    assert {
        "report.json",
        "per_view_errors.png",
        "residuals.png",
        "coverage_rgb.png",
        "coverage_thermal.png",
        "parallax.txt",
        "summary.txt",
    } <= files
    for name in files:
        if name.endswith(".png"):
            assert (tmp_path / "report" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = json.loads((tmp_path / "report" / "report.json").read_text())
    assert report["verdict"]["level"] == res.verdict.level and report["verdict"]["reasons"]
    text = format_calibration_summary(res)
    assert "verdict" in text and "parallax" in text and "thermal RMS" in text


def test_reversed_corner_order_is_made_consistent(classic_result) -> None:
    # a detector may list a half-turn-symmetric board's corners in the opposite order in one
    # view of a pair (seen on the real opencv_stereo_9x6 set: classic vs SB); the pair code
    # re-orders the thermal points to match the RGB ones
    view = next(v for v in classic_result.views if {"rgb", "thermal"} <= set(v.detections))
    rgb, th = view.detections["rgb"], view.detections["thermal"]
    flipped = Detection(xy=th.xy[::-1].copy(), ids=th.ids, method="x")
    fixed = make_pair_order_consistent(rgb, flipped, BOARD)
    np.testing.assert_array_equal(fixed.xy, th.xy)
    assert fixed.method.endswith("+reversed")
    assert make_pair_order_consistent(rgb, th, BOARD) is th


def test_one_modality_calibrates_that_camera_alone(board_set, tmp_path: pathlib.Path) -> None:
    folder = tmp_path / "rgb_only"
    shutil.copytree(board_set.folder / "rgb", folder / "rgb")
    res = run_calibration(folder, CalibrationConfig(board=BOARD), out=tmp_path / "cam.json")
    assert set(res.cameras) == {"rgb"} and res.rig is None and res.stereo is None
    doc = json.loads((tmp_path / "cam.json").read_text())
    assert doc["kind"] == "camera" and doc["modality"] == "rgb"
    assert doc["camera"]["K"][0][0] == pytest.approx(board_set.rig.rgb.fx, rel=0.01)
    with pytest.raises(RigFileError):
        read_rig(tmp_path / "cam.json")


# ------------------------------------------------------------------------------ bad input
def _pair_dirs(root: pathlib.Path) -> tuple[pathlib.Path, pathlib.Path]:
    (root / "rgb").mkdir(parents=True)
    (root / "thermal").mkdir()
    return root / "rgb", root / "thermal"


def test_missing_or_empty_folder(tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputNotFoundError, match="not found"):
        calibrate_rig(tmp_path / "nope", CalibrationConfig(board=BOARD))
    with pytest.raises(InputNotFoundError, match="no board captures"):
        calibrate_rig(tmp_path, CalibrationConfig(board=BOARD))
    _pair_dirs(tmp_path / "empty")
    with pytest.raises(InputNotFoundError, match="hold no images"):
        calibrate_rig(tmp_path / "empty", CalibrationConfig(board=BOARD))


def test_no_board_anywhere(tmp_path: pathlib.Path) -> None:
    rgb, th = _pair_dirs(tmp_path)
    rng = np.random.default_rng(0)
    for i in range(2):
        cv2.imwrite(str(rgb / f"a{i}.png"), rng.integers(0, 255, (120, 160), dtype=np.uint8))
        cv2.imwrite(str(th / f"a{i}.png"), rng.integers(0, 65535, (60, 80), dtype=np.uint16))
    with pytest.raises(CalibrationError, match="no chessboard with 9x6 corners found") as info:
        calibrate_rig(tmp_path, CalibrationConfig(board=BOARD))
    assert str(tmp_path) in str(info.value)


def test_too_few_views(board_set, tmp_path: pathlib.Path) -> None:
    rgb, th = _pair_dirs(tmp_path)
    for name in ("board00", "board01"):
        shutil.copy(board_set.folder / "rgb" / f"{name}.png", rgb)
        shutil.copy(board_set.folder / "thermal" / f"{name}.png", th)
    with pytest.raises(CalibrationError, match="2 view"):
        calibrate_rig(tmp_path, CalibrationConfig(board=BOARD, detector="classic"))


def test_mismatched_pair_names(board_set, tmp_path: pathlib.Path) -> None:
    rgb, th = _pair_dirs(tmp_path)
    for i in range(4):
        shutil.copy(board_set.folder / "rgb" / f"board{i:02d}.png", rgb / f"left{i}.png")
        shutil.copy(board_set.folder / "thermal" / f"board{i:02d}.png", th / f"right{i}.png")
    with pytest.raises(CalibrationError, match="share no file names"):
        calibrate_rig(tmp_path, CalibrationConfig(board=BOARD, detector="classic"))


def test_unreadable_odd_sized_and_unpaired_views_are_recorded(
    board_set, tmp_path: pathlib.Path
) -> None:
    folder = tmp_path / "mixed"
    rgb, th = _pair_dirs(folder)
    for i in range(5):
        shutil.copy(board_set.folder / "rgb" / f"board{i:02d}.png", rgb)
        shutil.copy(board_set.folder / "thermal" / f"board{i:02d}.png", th)
    (folder / "rgb" / "broken.png").write_bytes(b"this is not a PNG")
    (folder / "thermal" / "broken.png").write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    small = cv2.resize(cv2.imread(str(folder / "rgb" / "board00.png")), (320, 240))
    cv2.imwrite(str(folder / "rgb" / "small.png"), small)
    cv2.imwrite(
        str(folder / "thermal" / "small.png"),
        cv2.imread(str(folder / "thermal" / "board00.png"), -1),
    )
    shutil.copy(folder / "rgb" / "board01.png", folder / "rgb" / "lonely.png")
    res = calibrate_rig(folder, CalibrationConfig(board=BOARD, detector="classic"))
    rejected = res.rejected_views()
    assert "cannot decode image" in rejected["broken"]
    assert "differs from the first view" in rejected["small"]
    assert "no thermal image named 'lonely'" in rejected["lonely"]
    assert res.rig is not None and len(res.stereo.used) >= 4
    assert set(res.rig.views["rejected"]) >= {"broken", "small", "lonely"}


def test_flir_board_captures(board_set, tmp_path: pathlib.Path) -> None:
    # the same views as FLIR radiometric JPEGs: visible + raw counts from the temperatures
    from sedift_data.flir.writer import write_flir_jpeg
    from sedift_data.radiometry import RadiometricParams, temp_c_to_raw

    params = RadiometricParams(
        planck_r1=17096.453,
        planck_r2=0.046642166,
        planck_b=1428.0,
        planck_f=1.0,
        planck_o=-342,
        emissivity=0.95,
        object_distance_m=1.0,
        reflected_temp_c=20.0,
        atmospheric_temp_c=20.0,
        ir_window_temp_c=20.0,
        ir_window_transmission=1.0,
        relative_humidity=0.5,
        atm_alpha1=0.006569,
        atm_alpha2=0.01262,
        atm_beta1=-0.002276,
        atm_beta2=-0.00667,
        atm_x=1.9,
    )
    names = sorted(p.stem for p in (board_set.folder / "rgb").glob("*.png"))[:5]
    for name in names:
        vis = cv2.cvtColor(
            cv2.imread(str(board_set.folder / "rgb" / f"{name}.png")), cv2.COLOR_BGR2RGB
        )
        counts = cv2.imread(str(board_set.folder / "thermal" / f"{name}.png"), cv2.IMREAD_UNCHANGED)
        temp_c = 20.0 + (counts.astype(np.float32) - 21000.0) / 100.0  # about 20-33 degC
        raw = np.round(temp_c_to_raw(temp_c, params)).astype(np.uint16)
        write_flir_jpeg(tmp_path / f"{name}.jpg", raw=raw, params=params, visible=vis)
    (tmp_path / "notes.jpg").write_bytes(b"\xff\xd8\xff\xe0 not a FLIR file")
    res = calibrate_rig(tmp_path, CalibrationConfig(board=BOARD, detector="classic"))
    assert res.rig is not None and len(res.stereo.used) >= 4
    assert "unreadable capture" in res.rejected_views()["notes"]
    assert res.cameras["thermal"].camera.fx == pytest.approx(
        board_set.rig.thermal.fx, rel=0.02
    )  # 5 views only
    assert _angle_deg(res.rig.R, board_set.rig.R) < 0.5
