"""Known-answer tests of the solves on projected board points (no images): a known rig in, the
same rig out; outlier rejection; constrained baselines; too few views."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sedift_data.calibration._synthetic import board_poses, mapping_errors_px
from sedift_data.calibration.boards import BoardSpec, Detection
from sedift_data.calibration.solve import calibrate_camera, calibrate_stereo
from sedift_data.errors import CalibrationError
from sedift_data.rig import Camera, Rig

BOARD = BoardSpec(corners=(9, 6), square_mm=40)


def _truth(t=(-0.011, 0.0012, 0.0006)) -> Rig:
    rgb = Camera(
        K=[[1010.0, 0, 538.2], [0, 1012.0, 721.7], [0, 0, 1]],
        dist=[-0.11, 0.06, 0.0004, -0.0003, 0.0],
        size_wh=(1080, 1440),
    )
    th_native = Camera(
        K=[[152.0, 0, 61.3], [0, 152.6, 80.9], [0, 0, 1]],
        dist=[-0.21, 0.09, 0, 0, 0],
        size_wh=(120, 160),
    )
    R, _ = cv2.Rodrigues(np.radians([0.35, -0.55, 0.25]))
    return Rig(rgb=rgb, thermal=th_native.scaled((480, 640)), R=R, t=t, source="truth")


def _detections(rig: Rig, n: int, *, noise_px=(0.05, 0.2), seed: int = 0):
    rng = np.random.default_rng(seed)
    obj = BOARD.object_points()
    ids = np.arange(len(obj))
    rgb, th = {}, {}
    for i, (rvec, tvec) in enumerate(board_poses(rig, BOARD, n, seed=seed, distance_m=(0.5, 1.0))):
        a, _ = cv2.projectPoints(obj, rvec, tvec, rig.rgb.K, rig.rgb.dist)
        Rb, _ = cv2.Rodrigues(rvec)
        b, _ = cv2.projectPoints(
            obj, cv2.Rodrigues(rig.R @ Rb)[0], rig.R @ tvec + rig.t, rig.thermal.K, rig.thermal.dist
        )
        name = f"v{i:02d}"
        rgb[name] = Detection(
            xy=a.reshape(-1, 2) + rng.normal(0, noise_px[0], (len(obj), 2)), ids=ids, method="x"
        )
        th[name] = Detection(
            xy=b.reshape(-1, 2) + rng.normal(0, noise_px[1], (len(obj), 2)), ids=ids, method="x"
        )
    return rgb, th


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


@pytest.fixture(scope="module")
def solved():
    rig = _truth()
    # 20 views; detection noise 0.05 px (RGB) and 0.1 stored px = 0.025 native px (thermal)
    d_rgb, d_th = _detections(rig, 20, noise_px=(0.05, 0.1), seed=2)
    s_rgb = calibrate_camera(d_rgb, BOARD, rig.rgb.size_wh, label="rgb")
    s_th = calibrate_camera(d_th, BOARD, rig.thermal.size_wh, label="thermal")
    return rig, s_rgb, s_th, calibrate_stereo(s_rgb, s_th, BOARD)


def test_recovers_intrinsics_of_both_cameras(solved) -> None:
    rig, s_rgb, s_th, _ = solved
    for sol, cam in ((s_rgb, rig.rgb), (s_th, rig.thermal)):
        assert sol.camera.fx == pytest.approx(cam.fx, rel=0.005)
        assert sol.camera.fy == pytest.approx(cam.fy, rel=0.005)
        assert abs(sol.camera.cx - cam.cx) < 2.0 and abs(sol.camera.cy - cam.cy) < 2.0
        assert sol.rms_px < 0.3
        assert not sol.rejected and len(sol.used) == 20
        assert sol.std["fx"] > 0


def test_recovers_the_pose_and_the_homography(solved) -> None:
    rig, _, _, st = solved
    assert _angle_deg(st.R, rig.R) < 0.2
    assert _angle_deg(st.R, rig.R) < 4 * st.rotation_std_deg  # the reported uncertainty is honest
    np.testing.assert_allclose(st.t, rig.t, atol=0.003)
    assert np.all(st.t_std_m > 0) and np.all(st.t_std_m < 0.003)
    est = Rig(rgb=st.rgb, thermal=st.thermal, R=st.R, t=st.t)
    error, excess = mapping_errors_px(est, rig)  # points at 10-200 m
    assert error.max() < 1.0, error.max()
    assert excess.max() < 1.0, excess.max()


def test_outlier_view_is_rejected_with_a_reason() -> None:
    rig = _truth()
    d_rgb, _ = _detections(rig, 10, seed=3)
    bad = d_rgb["v04"]
    d_rgb["v04"] = Detection(
        xy=bad.xy + np.random.default_rng(1).normal(0, 3.0, bad.xy.shape), ids=bad.ids, method="x"
    )
    sol = calibrate_camera(d_rgb, BOARD, rig.rgb.size_wh, label="rgb")
    assert list(sol.rejected) == ["v04"]
    assert "reprojection error" in sol.rejected["v04"] and "median" in sol.rejected["v04"]
    assert "v04" not in sol.used and sol.rms_px < 0.2
    kept = calibrate_camera(d_rgb, BOARD, rig.rgb.size_wh, reject_outliers=False)
    assert not kept.rejected and kept.rms_px > sol.rms_px


def test_too_few_views_is_a_calibration_error() -> None:
    rig = _truth()
    d_rgb, _ = _detections(rig, 2)
    with pytest.raises(CalibrationError, match="2 view"):
        calibrate_camera(d_rgb, BOARD, rig.rgb.size_wh, label="rgb")


@pytest.mark.parametrize(("baseline_m", "tz_zero"), [(None, True), (0.011, False), (0.011, True)])
def test_constrained_baseline_solves(baseline_m, tz_zero) -> None:
    rig = _truth(t=(-0.011, 0.0, 0.0) if tz_zero else (-0.0109, 0.0012, 0.0009))
    d_rgb, d_th = _detections(rig, 8, seed=7)
    s_rgb = calibrate_camera(d_rgb, BOARD, rig.rgb.size_wh)
    s_th = calibrate_camera(d_th, BOARD, rig.thermal.size_wh)
    st = calibrate_stereo(s_rgb, s_th, BOARD, baseline_m=baseline_m, tz_zero=tz_zero)
    assert st.method == "constrained"
    if tz_zero:
        assert st.t[2] == 0.0
    if baseline_m is not None:
        assert np.linalg.norm(st.t) == pytest.approx(baseline_m, rel=1e-9)
    np.testing.assert_allclose(st.t, rig.t, atol=0.003)
    assert _angle_deg(st.R, rig.R) < 0.2
    assert st.rms_px < 0.5
    with pytest.raises(ValueError):
        calibrate_stereo(s_rgb, s_th, BOARD, joint=True, tz_zero=True)


def test_joint_refinement_keeps_a_good_solution(solved) -> None:
    rig, s_rgb, s_th, fixed = solved
    joint = calibrate_stereo(s_rgb, s_th, BOARD, joint=True)
    assert joint.method == "joint"
    assert joint.rms_px <= fixed.rms_px + 1e-6
    assert joint.thermal.fx == pytest.approx(rig.thermal.fx, rel=0.005)
    assert _angle_deg(joint.R, rig.R) < 0.2
