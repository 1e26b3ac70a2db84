"""sedift_data.parallax: the remaining error of the infinite homography (eq. remainingerror)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from sedift_data.parallax import (
    parallax_bound_px,
    parallax_depth_m,
    parallax_error_px,
    parallax_table,
)
from sedift_data.rig import Camera, Rig


def _rig(t, R=None, rgb_size=(640, 480)) -> Rig:
    w, h = rgb_size
    rgb = Camera(K=[[500.0, 0, (w - 1) / 2], [0, 500.0, (h - 1) / 2], [0, 0, 1]], size_wh=rgb_size)
    th = Camera(K=[[150.0, 0, 79.5], [0, 150.0, 59.5], [0, 0, 1]], size_wh=(160, 120))
    return Rig(rgb=rgb, thermal=th, R=np.eye(3) if R is None else R, t=t)


def test_pure_x_baseline_hand_computed() -> None:
    # t_z = 0: e = f t_x / Z everywhere -> 500 * 0.01 / 2.5 = 2.0 px; 5 px reached at 1.0 m
    rig = _rig([0.01, 0.0, 0.0])
    assert parallax_bound_px(rig, 2.5) == pytest.approx(2.0)
    assert parallax_bound_px(rig, 10.0) == pytest.approx(0.5)
    assert parallax_depth_m(rig, 5.0) == pytest.approx(1.0)
    assert parallax_depth_m(rig, 1.0) == pytest.approx(5.0)


def test_with_tz_hand_computed_at_the_worst_corner() -> None:
    # t = (1, 0, 2) cm; the worst pixel is the corner (0, 0): u = -319.5/500 = -0.639,
    # v = -239.5/500 = -0.479. At Z = 2.5 m:
    #   ex = 500 (u 0.02 - 0.01) / 2.52 = 500 * -0.02278 / 2.52 = -4.519841
    #   ey = 500 (v 0.02)        / 2.52 = 500 * -0.00958 / 2.52 = -1.900794
    #   e  = 4.903259
    rig = _rig([0.01, 0.0, 0.02])
    assert parallax_bound_px(rig, 2.5) == pytest.approx(4.903259, abs=1e-5)
    e = parallax_error_px(rig, [[0, 0], [639, 479]], 2.5)
    assert e[0] == pytest.approx(4.903259, abs=1e-5)
    # other corner: ex = 500 * (0.01278 - 0.01) / 2.52 = 0.551587, ey = 1.900794 -> 1.979209
    assert e[1] == pytest.approx(1.979209, abs=1e-5)
    # 5 px: 500 * |(-0.02278, -0.00958)| / 5 - 0.02 = 2.4511... m
    assert parallax_depth_m(rig, 5.0) == pytest.approx(500 * np.hypot(0.02278, 0.00958) / 5 - 0.02)


def test_bound_equals_the_simulated_error_of_the_homography() -> None:
    # independent check: project points at depth Z into both cameras, map the thermal pixels
    # through rgb_from_thermal and measure the error against the true RGB pixels
    R, _ = cv2.Rodrigues(np.radians([0.5, -1.0, 0.3]))
    rig = _rig([0.012, -0.004, 0.006], R=R)
    z = 3.0
    xs, ys = np.meshgrid(np.linspace(0, 639, 33), np.linspace(0, 479, 25))
    xy = np.c_[xs.ravel(), ys.ravel()]
    u = (xy[:, 0] - rig.rgb.cx) / rig.rgb.fx
    v = (xy[:, 1] - rig.rgb.cy) / rig.rgb.fy
    X = np.c_[u * z, v * z, np.full(len(u), z)]
    rvec, _ = cv2.Rodrigues(rig.R)
    th, _ = cv2.projectPoints(X.reshape(-1, 1, 3), rvec, rig.t, rig.thermal.K, None)
    mapped = cv2.perspectiveTransform(th, rig.rgb_from_thermal()).reshape(-1, 2)
    err = np.linalg.norm(mapped - xy, axis=1)
    np.testing.assert_allclose(parallax_error_px(rig, xy, z), err, rtol=1e-7, atol=1e-9)
    assert parallax_bound_px(rig, z, step_px=20) == pytest.approx(err.max(), rel=1e-6)
    # and the depth for 2 px: the bound there is 2 px
    d = parallax_depth_m(rig, 2.0)
    assert parallax_bound_px(rig, d) == pytest.approx(2.0)


def test_output_grid_scaling_and_rotation() -> None:
    # a portrait 1080x1440 camera on the 640x480 landscape output grid: f scales by 480/1080
    rig = _rig([0.01, 0.0, 0.0], rgb_size=(1080, 1440))
    rig = Rig(
        rgb=Camera(K=[[1000.0, 0, 539.5], [0, 1000.0, 719.5], [0, 0, 1]], size_wh=(1080, 1440)),
        thermal=rig.thermal,
        t=[0.01, 0, 0],
    )
    f_out = 1000.0 * 480 / 1080
    assert parallax_bound_px(rig, 2.5) == pytest.approx(f_out * 0.01 / 2.5)
    assert parallax_bound_px(rig.rotated(1), 2.5) == pytest.approx(parallax_bound_px(rig, 2.5))
    # a portrait output grid keeps the orientation
    assert parallax_bound_px(rig, 2.5, out_size_wh=(540, 720)) == pytest.approx(500 * 0.01 / 2.5)


def test_table_and_bad_values() -> None:
    rig = _rig([0.01, 0.0, 0.0])
    table = parallax_table(rig, tol_px=5.0)
    assert table.depths_m == (1.0, 2.5, 5.0, 10.0, 50.0)
    assert table.bound_px == pytest.approx((5.0, 2.0, 1.0, 0.5, 0.1))
    assert table.depth_below_tol_m == pytest.approx(1.0)
    d = table.to_dict()
    assert d["out_size"] == [640, 480] and d["bound_px"][1] == 2.0
    assert parallax_depth_m(_rig([0.0, 0.0, 0.0]), 5.0) == 0.0
    with pytest.raises(ValueError):
        parallax_bound_px(rig, 0.0)
    with pytest.raises(ValueError):
        parallax_depth_m(rig, -1.0)
