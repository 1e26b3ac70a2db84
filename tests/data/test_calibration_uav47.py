"""Real board images: uav_rgbt_6x5_pairs47 (../shared/samples/calib) against its reference.json.

A heated board seen by a 640x480 thermal camera and a visible camera, 47 pairs (not
simultaneous). With the defaults all 47 pairs are kept, the intrinsics match the plain-OpenCV
reference (fx 1 %, principal point 3 sigma) and the refinement does not move the thermal camera
beyond 3 sigma (issue 14).

The default detector costs about 1.3 CPU-s per thermal and 0.2 per RGB image, so the solves
start from its recorded detections (``tests/fixtures/board_detections/<set>.json``, written by
``tests/fixtures/board_detections.py``). The record cannot go stale silently: the images'
hashes are checked, three pairs are detected again here (one per RGB winning detector), and
the full detection of all 47 pairs, compared view by view and solved end to end, is a ``slow``
test (``make test-slow``).
"""

from __future__ import annotations

import json
import os
import pathlib
import sys

import numpy as np
import pytest

from sedift_data.calibration.boards import BoardSpec
from sedift_data.calibration.pipeline import (
    CalibrationConfig,
    CalibrationResult,
    calibrate_rig,
    calibrate_rig_from_views,
)

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "fixtures"))
import board_detections as record

SET = "uav_rgbt_6x5_pairs47"
CONFIG = CalibrationConfig(board=BoardSpec(corners=(6, 5), square_mm=100))
# one pair per RGB winning detector (classic, sb, sb-exhaustive); their thermal winners are
# plain/sb and plain/sb-exhaustive in the reversed order (a half-turn of the board)
REDETECTED = ("Img05", "Img08", "Img14")


@pytest.fixture(scope="module")
def recorded(shared_samples: pathlib.Path) -> tuple[dict, list]:
    return record.read(shared_samples, SET)


@pytest.fixture(scope="module")
def uav47(shared_samples: pathlib.Path, recorded) -> tuple[CalibrationResult, dict]:
    # the 47 RGB + thermal pairs with the command's defaults, solved from the recorded
    # detections (the thermal files are those of uav_rgbt_6x5); cached for the module
    root = record.set_dir(shared_samples, SET)
    ref = json.loads((root / "reference.json").read_text())["result"]
    _, views = recorded
    res = calibrate_rig_from_views(views, CONFIG, modalities=("rgb", "thermal"), board_dir=root)
    return res, ref


def test_the_record_describes_these_images(shared_samples: pathlib.Path, recorded) -> None:
    doc, views = recorded
    assert doc["images_sha256"] == record.image_hashes(shared_samples, SET), record.REGENERATE
    assert BoardSpec.from_dict(doc["board"]) == CONFIG.board == record.board(SET)
    assert len(views) == 47 and all(set(v.detections) == {"rgb", "thermal"} for v in views)
    assert all(len(d.xy) == CONFIG.board.n_points for v in views for d in v.detections.values())


def test_the_detector_finds_the_recorded_corners_again(
    shared_samples: pathlib.Path, recorded
) -> None:
    doc, views = recorded
    want = [v for v in views if v.name in REDETECTED]
    assert sorted(v.detections["rgb"].quality["detector"] for v in want) == [
        "classic",
        "sb",
        "sb-exhaustive",
    ]
    got = record.detect(shared_samples, SET, list(REDETECTED))
    record.assert_same_detections(got, want, xy_tol_px=record.corner_tolerance_px(doc))


def test_the_detection_does_not_depend_on_what_ran_before(
    shared_samples: pathlib.Path, recorded
) -> None:
    import cv2

    doc, views = recorded
    want = [v for v in views if v.name == "Img08"]
    # other states of OpenCV's global RNG, as earlier OpenCV work in the process leaves it:
    # Img08's thermal view gave 6 or 7 candidates depending on it
    for seed in (0, 1, 12345, -1):
        cv2.setRNGSeed(seed)
        got = record.detect(shared_samples, SET, ["Img08"])
        record.assert_same_detections(got, want, xy_tol_px=record.corner_tolerance_px(doc))


def test_uav47_defaults_keep_all_pairs_and_match_plain_opencv(uav47) -> None:
    res, ref = uav47
    assert len(res.views) == 47
    for modality, name in (("rgb", "rgb_eighth"), ("thermal", "thermal")):
        want = ref["cameras"][name]
        sol = res.cameras[modality]
        assert len(sol.used) == want["n_views"] == 47, sol.rejected
        std = want["std_intrinsics"]
        assert sol.camera.fx == pytest.approx(want["fx"], rel=0.01)
        assert sol.camera.fy == pytest.approx(want["fy"], rel=0.01)
        assert abs(sol.camera.cx - want["cx"]) < 3 * std["cx"], modality
        assert abs(sol.camera.cy - want["cy"]) < 3 * std["cy"], modality
    assert len(res.stereo.used) == 47
    # the pairs are not simultaneous (reference stereo RMS 3.17 px): the baseline is no truth,
    # but with the per-camera intrinsics kept the fixed-intrinsics solve is plain OpenCV's
    st = ref["stereo"]["fix_intrinsic"]
    assert res.stereo.refinement["in_sample_rms_px"]["fixed"] == pytest.approx(st["rms"], abs=0.05)


def test_uav47_refinement_leaves_the_thermal_camera_within_3_sigma(uav47) -> None:
    res, _ = uav47
    mono = res.cameras["thermal"]
    kept = res.rig.thermal
    for k in ("fx", "fy", "cx", "cy"):
        assert abs(getattr(kept, k) - getattr(mono.camera, k)) <= 3 * mono.std[k], k
    info = res.stereo.refinement
    assert info["requested"] == "thermal" and not info["accepted"]
    assert info["max_shift_sigma"] > 3  # an unguarded refinement moves the thermal fx ~14 sigma
    # the verdict says why: the pairs are not simultaneous and the refinement was rejected
    reasons = " ".join(res.verdict.reasons)
    assert res.verdict.level == "poor"
    assert "non-simultaneous" in reasons and "refinement (thermal) rejected" in reasons


@pytest.mark.slow
def test_full_detection_of_all_47_pairs_equals_the_record(
    shared_samples: pathlib.Path,
    tmp_path: pathlib.Path,
    recorded,
    uav47,
) -> None:
    # calibrate_rig end to end on the set's folders (linked as rgb/ + thermal/, as the command
    # reads them): every view's detections are the record's, and so is the whole solution
    for src in record.sources(shared_samples, SET):
        for modality, path in (("rgb", src.rgb_path), ("thermal", src.thermal_path)):
            (tmp_path / modality).mkdir(exist_ok=True)
            os.symlink(path, tmp_path / modality / path.name)
    doc, views = recorded
    full = calibrate_rig(tmp_path, CONFIG)
    tol = record.corner_tolerance_px(doc)
    record.assert_same_detections(full.views, views, xy_tol_px=tol)
    cached, _ = uav47
    same = tol < 1e-6  # the OpenCV that wrote the record: the same numbers throughout
    for m in ("rgb", "thermal"):
        np.testing.assert_allclose(
            full.cameras[m].camera.K, cached.cameras[m].camera.K, rtol=1e-9 if same else 1e-3
        )
    np.testing.assert_allclose(full.rig.t, cached.rig.t, rtol=1e-9 if same else 0.02)
    assert full.verdict.level == cached.verdict.level
    if same:
        assert full.verdict.to_dict() == cached.verdict.to_dict()
