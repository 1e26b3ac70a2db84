"""The true rig of the synthetic session: projection model, upsampling convention, rig file."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sedift_data.rig import Rig
from sedift_data.synth import make_true_rig
from sedift_data.synth._rig_truth import PinholeCamera, upsampled_camera
from sedift_data.synth._scene import BoardSpec
from sedift_data.synth._worker import rig_dict


@pytest.mark.parametrize("seed", [0, 3])
def test_projection_matches_opencv(seed: int) -> None:
    rig = make_true_rig(seed)
    pts = np.random.default_rng(1).uniform([-2, -3, 3], [2, 3, 9], (200, 3))
    for cam in (rig.rgb, rig.thermal_native, rig.thermal_stored):
        ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), cam.K, cam.dist)
        assert np.abs(ref.reshape(-1, 2) - cam.project(pts)).max() < 1e-9


def test_undistort_inverts_projection() -> None:
    cam = make_true_rig(0).rgb
    pts = np.random.default_rng(2).uniform([-2, -3, 3], [2, 3, 9], (100, 3))
    n = cam.undistort_normalized(cam.project(pts))
    assert np.abs(n - pts[:, :2] / pts[:, 2:]).max() < 1e-9


def test_pixel_rays_reproject_to_their_pixels() -> None:
    cam = make_true_rig(0).thermal_stored
    rays = cam.pixel_rays()
    assert rays.shape == (640, 480, 3)
    xy = cam.project(rays.reshape(-1, 3).astype(np.float64))
    gx, gy = np.meshgrid(np.arange(480), np.arange(640))
    assert np.abs(xy - np.stack([gx.ravel(), gy.ravel()], 1)).max() < 0.01


def test_upsampled_camera_follows_cv2_resize_pixel_centres() -> None:
    # a smooth blob at a known native sub-pixel position lands where the stored K says
    native = PinholeCamera(
        K=np.array([[150.0, 0, 59.3], [0, 151.0, 80.1], [0, 0, 1]]),
        dist=np.zeros(5),
        size_wh=(120, 160),
    )
    stored = upsampled_camera(native, 4)
    x0, y0 = 40.3, 90.7
    gx, gy = np.meshgrid(np.arange(120.0), np.arange(160.0))
    blob = np.exp(-((gx - x0) ** 2 + (gy - y0) ** 2) / (2 * 2.0**2)).astype(np.float32)
    up = cv2.resize(blob, (480, 640), interpolation=cv2.INTER_LINEAR).astype(np.float64)
    sx, sy = np.meshgrid(np.arange(480.0), np.arange(640.0))
    cx, cy = (up * sx).sum() / up.sum(), (up * sy).sum() / up.sum()
    assert abs(cx - (4 * x0 + 1.5)) < 0.05 and abs(cy - (4 * y0 + 1.5)) < 0.05
    assert stored.K[0, 0] == pytest.approx(600.0)
    assert stored.K[0, 2] == pytest.approx(4 * 59.3 + 1.5)
    assert stored.size_wh == (480, 640)


def test_true_rig_is_flir_one_pro_like() -> None:
    for seed in range(5):
        rig = make_true_rig(seed)
        assert rig.rgb.size_wh == (1080, 1440)
        assert rig.thermal_native.size_wh == (120, 160)
        assert rig.thermal_stored.size_wh == (480, 640)
        assert np.allclose(rig.R @ rig.R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(rig.R) == pytest.approx(1.0)
        angle = np.degrees(np.linalg.norm(cv2.Rodrigues(rig.R)[0]))
        assert 0.05 < angle < 1.0
        assert 0.009 < np.linalg.norm(rig.t) < 0.013
        assert abs(rig.t[0]) > 5 * max(abs(rig.t[1]), abs(rig.t[2]))
        fov_v = np.degrees(2 * np.arctan(80 / rig.thermal_native.K[1, 1]))
        assert 53 < fov_v < 57


def test_truth_rig_dict_loads_as_a_rig() -> None:
    rig = make_true_rig(0)
    for layout, size in (("flir", (480, 640)), ("paired", (120, 160))):
        loaded = Rig.from_dict(rig_dict(rig, layout, BoardSpec()))
        assert loaded.source == "truth"
        assert loaded.thermal.size_wh == size
        assert np.allclose(loaded.R, rig.R) and np.allclose(loaded.t, rig.t)
        assert np.allclose(loaded.rgb.K, rig.rgb.K)


def test_same_seed_same_rig_other_seed_other_rig() -> None:
    a, b, c = make_true_rig(1), make_true_rig(1), make_true_rig(2)
    assert np.array_equal(a.rgb.K, b.rgb.K) and np.array_equal(a.t, b.t)
    assert not np.array_equal(a.rgb.K, c.rgb.K)
