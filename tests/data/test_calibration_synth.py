"""Known answer on a synthetic FLIR One Pro session (sedift_data.synth): the boards of
``synth_session`` calibrated with the defaults, through the command line as in the demo,
against the true rig in truth.json.

Targets (issue 4): focal lengths within 1 %, principal points within 2 px, R within 0.2 deg,
and rgb_from_thermal mapping thermal pixels of points beyond 10 m to within 1 px of the true
rig's mapping, measured on the 640x480 output grid (the dataset's RGB image; 1 output px =
2.25 px of the stored 1080x1440 visible image). Then the demo's next step: the session's 6
scene captures built into a dataset with that rig, registered within 1 stored thermal px of
the truth (median) beyond 10 m.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest
from _sampling import sample_bilinear
from click.testing import CliRunner

from sedift_cli.data import cli
from sedift_data.assemble.pipeline import BuildConfig, build_dataset
from sedift_data.calibration._synthetic import mapping_errors_px
from sedift_data.registration import Registrar
from sedift_data.rig import Rig, read_rig


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    from sedift_data.synth import SynthConfig, synth_session

    # seed 0; the boards do not depend on the number of scene captures (each job has its own
    # random stream), the 6 captures are for the build with the calibrated rig
    out = tmp_path_factory.mktemp("synth_session") / "session"
    synth_session(out, SynthConfig(captures=6, boards=15, seed=0, workers=1, layout="flir"))
    return out


@pytest.fixture(scope="module")
def calibrated(session: pathlib.Path, tmp_path_factory: pytest.TempPathFactory):
    truth = json.loads((session / "truth.json").read_text())
    board = truth["board"]
    out = tmp_path_factory.mktemp("synth_rig")
    cols, rows = board["inner_corners"]
    result = CliRunner().invoke(
        cli,
        [
            "calibrate",
            str(session / "boards"),
            "--board",
            "chessboard",
            "--corners",
            f"{cols}x{rows}",
            "--square-mm",
            str(board["square_m"] * 1000),
            "--out",
            str(out / "rig.json"),
            "--report",
            str(out / "report"),
        ],
    )
    assert result.exit_code == 0, result.output
    return Rig.from_dict(truth["rig"]), read_rig(out / "rig.json"), result.output, out


def test_intrinsics_within_targets(calibrated) -> None:
    truth, rig, _, _ = calibrated
    for name in ("rgb", "thermal"):
        got, want = getattr(rig, name), getattr(truth, name)
        assert got.size_wh == want.size_wh
        assert got.fx == pytest.approx(want.fx, rel=0.01), name
        assert got.fy == pytest.approx(want.fy, rel=0.01), name
        assert abs(got.cx - want.cx) < 2.0, (name, got.cx, want.cx)
        assert abs(got.cy - want.cy) < 2.0, (name, got.cy, want.cy)


def test_rotation_and_mapping_within_targets(calibrated) -> None:
    truth, rig, _, _ = calibrated
    angle = np.degrees(np.arccos(np.clip((np.trace(rig.R @ truth.R.T) - 1) / 2, -1, 1)))
    assert angle < 0.2
    error_px, _ = mapping_errors_px(rig, truth)  # stored-visible px, points at 10-200 m
    to_output = 640 / max(rig.rgb.size_wh)
    assert error_px.max() * to_output < 1.0, error_px.max()


def test_demo_outputs(calibrated) -> None:
    _, rig, output, out = calibrated
    assert rig.source == "board" and len(rig.views["used"]) >= 12
    assert "verdict" in output and "parallax" in output
    assert (out / "report" / "report.json").is_file()


def test_detected_corners_match_the_true_corners(session: pathlib.Path) -> None:
    # the detector's corners against truth.json's true corner positions (5 views)
    from sedift_data.calibration.boards import BoardSpec
    from sedift_data.calibration.views import detect_in_image
    from sedift_data.capture import read_capture

    truth = json.loads((session / "truth.json").read_text())
    board = BoardSpec(corners=tuple(truth["board"]["inner_corners"]), square_mm=35)
    errors: dict[str, list[np.ndarray]] = {"rgb": [], "thermal": []}
    for rec in truth["boards"][:5]:
        cap = read_capture(session / rec["file"])
        for modality, image in (("rgb", cap.visible), ("thermal", cap.temp_c)):
            det = detect_in_image(image, board, modality=modality)
            assert det is not None, (rec["name"], modality)
            true_xy = np.asarray(rec[f"corners_{modality}_xy"])
            # match by position: OpenCV lists this board's rows in the opposite order to
            # truth.json's board frame (a flipped but equally valid planar frame)
            nearest = np.linalg.norm(det.xy[:, None] - true_xy[None], axis=2).argmin(axis=1)
            assert len(set(nearest.tolist())) == board.n_points
            errors[modality].append(det.xy - true_xy[nearest])
    rms = {
        m: float(np.sqrt(np.mean(np.sum(np.concatenate(e) ** 2, axis=1))))
        for m, e in errors.items()
    }
    assert rms["rgb"] < 0.3, rms  # visible px (1080x1440)
    assert rms["thermal"] < 0.75, rms  # stored thermal px (480x640) = 0.19 native px


def test_with_a_rig_calibrated_from_the_sessions_boards(
    session: pathlib.Path, calibrated, tmp_path: pathlib.Path
) -> None:
    """The demo's path: synth -> calibrate (its boards) -> build-dataset -> compare with truth.

    Measured (seed 0, 15 boards; December 2026): median 0.44, max 0.76 stored thermal px
    beyond 10 m (an earlier detector: 0.82 and 1.20). The
    median must stay under 1 stored px; the worst point under 1.5 stored px (0.4 px of the
    160x120 sensor, which the FLIR One Pro stores upsampled 4x): the calibrated rotation
    carries about 0.1 degree of error, what a 1 cm rig calibrated from 15 boards resolves.
    """
    _, _, _, out = calibrated
    truth = json.loads((session / "truth.json").read_text())
    build_dataset(
        BuildConfig(
            capture_dirs=(str(session / "captures"),),
            rig=str(out / "rig.json"),
            out=str(tmp_path / "data"),
            weather=f"csv:{session / 'weather.csv'}",
            store=str(tmp_path / "weather.sqlite"),
            workers=1,
        )
    )
    rig = read_rig(out / "rig.json")
    maps = Registrar(rig).maps_for(rig.rgb.size_wh, rig.thermal.size_wh)
    upsample = truth["rig"]["thermal"]["size"][0] / truth["rig_native"]["thermal"]["size"][0]
    errors = []
    for cap in truth["captures"]:
        far = [p for p in cap["points"] if p["depth_m"] > 10.0]
        if far:
            out_xy = maps.output_from_rgb_xy(np.array([p["rgb_xy"] for p in far]))
            mapped = np.column_stack(
                [sample_bilinear(m, out_xy) for m in (maps.thermal_map_x, maps.thermal_map_y)]
            )
            errors += list(np.hypot(*(mapped - np.array([p["thermal_xy"] for p in far])).T))
    assert len(truth["captures"]) == 6 and len(errors) >= 20
    assert upsample == 4.0
    assert np.median(errors) < 1.0, (np.median(errors), max(errors))
    assert max(errors) < 1.5, (np.median(errors), max(errors))
