"""sedift_data.rig: cameras, poses, homographies and the rig file."""

from __future__ import annotations

import json
import math
import pathlib

import cv2
import numpy as np
import pytest

from sedift_data.errors import RigFileError
from sedift_data.rig import Camera, Rig, available_rigs, read_rig, write_rig


def _rot(axis: str, deg: float) -> np.ndarray:
    rvec = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}[axis]
    R, _ = cv2.Rodrigues(np.radians(deg) * np.array(rvec, dtype=np.float64))
    return R


def _rig(*, dist_rgb=(0, 0, 0, 0, 0), dist_th=(0, 0, 0, 0, 0)) -> Rig:
    rgb = Camera(
        K=[[1060.0, 0, 541.2], [0, 1064.0, 718.3], [0, 0, 1]], dist=dist_rgb, size_wh=(1080, 1440)
    )
    th = Camera(
        K=[[612.0, 0, 236.0], [0, 615.0, 322.5], [0, 0, 1]], dist=dist_th, size_wh=(480, 640)
    )
    R = _rot("y", 1.2) @ _rot("x", -0.7) @ _rot("z", 0.4)
    return Rig(rgb=rgb, thermal=th, R=R, t=[-0.011, 0.002, 0.001], source="truth")


def _project(cam: Camera, X: np.ndarray, R: np.ndarray | None = None, t=None) -> np.ndarray:
    R = np.eye(3) if R is None else R
    t = np.zeros(3) if t is None else np.asarray(t, dtype=np.float64)
    rvec, _ = cv2.Rodrigues(R)
    xy, _ = cv2.projectPoints(X.reshape(-1, 1, 3), rvec, t, cam.K, cam.dist)
    return xy.reshape(-1, 2)


def _apply(H: np.ndarray, xy: np.ndarray) -> np.ndarray:
    return cv2.perspectiveTransform(xy.reshape(-1, 1, 2), H).reshape(-1, 2)


def _points(n: int = 200, depth=(2.0, 30.0), seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    z = rng.uniform(*depth, n)
    return np.c_[rng.uniform(-0.4, 0.4, n) * z, rng.uniform(-0.5, 0.5, n) * z, z]


# ---------------------------------------------------------------------------------- camera
def test_camera_validates_shapes_and_values() -> None:
    with pytest.raises(ValueError, match="shape"):
        Camera(K=np.eye(2), size_wh=(10, 10))
    with pytest.raises(ValueError, match="focal"):
        Camera(K=[[0, 0, 1], [0, 1, 1], [0, 0, 1]], size_wh=(10, 10))
    with pytest.raises(ValueError, match="dist"):
        Camera(K=np.eye(3), dist=[1, 2, 3], size_wh=(10, 10))
    with pytest.raises(ValueError, match="size_wh"):
        Camera(K=np.eye(3), size_wh=(0, 10))
    with pytest.raises(ValueError, match="finite"):
        Camera(K=[[1, 0, np.nan], [0, 1, 0], [0, 0, 1]], size_wh=(10, 10))
    cam = Camera(K=np.eye(3), dist=[0.1, 0.2, 0, 0], size_wh=(10, 10))  # k3 defaults to 0
    assert cam.dist.tolist() == [0.1, 0.2, 0, 0, 0]
    with pytest.raises(ValueError):
        cam.K[0, 0] = 5.0  # read-only


def test_from_fov_matches_field_of_view() -> None:
    cam = Camera.from_fov((480, 640), 55.0, axis="long")
    assert cam.fx == pytest.approx(320 / math.tan(math.radians(27.5)))
    assert (cam.cx, cam.cy) == (239.5, 319.5)
    assert cam.fov_deg[1] == pytest.approx(55.0)


def _blob(size_wh: tuple[int, int], x: float, y: float, sigma: float = 6.0) -> np.ndarray:
    w, h = size_wh
    xx, yy = np.meshgrid(np.arange(w), np.arange(h))
    return np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * sigma**2)).astype(np.float32)


def _centroid(img: np.ndarray) -> tuple[float, float]:
    yy, xx = np.indices(img.shape)
    return float((xx * img).sum() / img.sum()), float((yy * img).sum() / img.sum())


def test_scaled_follows_the_pixel_centre_convention_of_cv2_resize() -> None:
    # a blob at a known sub-pixel spot, downscaled by exactly 4 with INTER_AREA: its centroid
    # lands at s * (x + 0.5) - 0.5, which is what Camera.scaled does to the principal point
    x, y = 101.3, 77.8
    img = _blob((240, 160), x, y)
    small = cv2.resize(img, (60, 40), interpolation=cv2.INTER_AREA)
    cam = Camera(K=[[500.0, 0, x], [0, 500.0, y], [0, 0, 1]], size_wh=(240, 160)).scaled((60, 40))
    cx, cy = _centroid(small)
    assert cam.cx == pytest.approx(cx, abs=0.02)
    assert cam.cy == pytest.approx(cy, abs=0.02)
    assert cam.fx == pytest.approx(125.0)
    assert cam.size_wh == (60, 40)
    # hand-computed: 0.25 * (101.3 + 0.5) - 0.5 = 24.95
    assert cam.cx == pytest.approx(24.95)


def test_scaled_projects_like_resized_image() -> None:
    rig = _rig()
    X = _points()
    big = _project(rig.rgb, X)
    small = _project(rig.rgb.scaled((480, 640)), X)
    s = 480 / 1080
    np.testing.assert_allclose(small, s * (big + 0.5) - 0.5, atol=1e-9)


def _rot90_pixel_map(size_wh: tuple[int, int], k: int):
    """Where np.rot90(image, k) puts pixel centres, learnt from single marked pixels (affine)."""
    w, h = size_wh
    src, dst = [], []
    for x, y in [(0, 0), (5, 0), (0, 7)]:
        img = np.zeros((h, w), np.uint8)
        img[y, x] = 1
        ry, rx = np.argwhere(np.rot90(img, k))[0]
        src.append((x, y))
        dst.append((rx, ry))
    A = cv2.getAffineTransform(np.float32(src), np.float32(dst)).astype(np.float64)
    return lambda xy: xy @ A[:, :2].T + A[:, 2]


@pytest.mark.parametrize("k", [1, 2, 3, -1])
def test_rotated_matches_np_rot90(k: int) -> None:
    cam = Camera(
        K=[[500.0, 0, 101.3], [0, 520.0, 77.8], [0, 0, 1]],
        dist=[-0.2, 0.05, 0.003, -0.002, 0.01],
        size_wh=(240, 160),
    )
    X = _points(50, depth=(2, 5))
    rcam, Q = cam.rotated(k)
    to_rot = _rot90_pixel_map(cam.size_wh, k)
    np.testing.assert_allclose(_project(rcam, X @ Q.T), to_rot(_project(cam, X)), atol=1e-6)
    assert rcam.size_wh == ((160, 240) if k % 2 else (240, 160))
    np.testing.assert_allclose(np.linalg.det(Q), 1.0)
    back, Q_back = rcam.rotated(-k)
    np.testing.assert_allclose(back.K, cam.K, atol=1e-12)
    np.testing.assert_allclose(back.dist, cam.dist, atol=1e-15)
    np.testing.assert_allclose(Q_back @ Q, np.eye(3), atol=1e-12)


# ---------------------------------------------------------------------------------- rig
def test_rig_validates_pose() -> None:
    rig = _rig()
    with pytest.raises(ValueError, match="rotation"):
        Rig(rgb=rig.rgb, thermal=rig.thermal, R=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="shape"):
        Rig(rgb=rig.rgb, thermal=rig.thermal, t=[0.0, 0.0])
    with pytest.raises(ValueError, match="source"):
        Rig(rgb=rig.rgb, thermal=rig.thermal, source="guess")  # type: ignore[arg-type]


def test_rgb_from_thermal_maps_far_points_exactly_and_matches_findhomography() -> None:
    rig = _rig()
    X = _points(300, depth=(1e6, 2e6))  # at infinity for any practical purpose
    xy_rgb = _project(rig.rgb, X)
    xy_th = _project(rig.thermal, X, rig.R, rig.t)
    H = rig.rgb_from_thermal()
    np.testing.assert_allclose(_apply(H, xy_th), xy_rgb, atol=1e-4)
    H_fit, _ = cv2.findHomography(xy_th, xy_rgb, 0)
    np.testing.assert_allclose(H, H_fit / H_fit[2, 2], rtol=1e-5, atol=1e-7)
    # the paper's H = M1 R M2^-1 with R the rgb_from_thermal rotation
    paper = rig.rgb.K @ rig.R.T @ np.linalg.inv(rig.thermal.K)
    np.testing.assert_allclose(H, paper / paper[2, 2], atol=1e-9)
    prod = rig.thermal_from_rgb() @ H
    np.testing.assert_allclose(prod / prod[2, 2], np.eye(3), atol=1e-9)


def test_homographies_for_other_image_sizes() -> None:
    rig = _rig()
    X = _points(100, depth=(1e6, 2e6))
    small = rig.scaled(rgb_size_wh=(480, 640), thermal_size_wh=(120, 160))
    xy_rgb = _project(small.rgb, X)
    xy_th = _project(small.thermal, X, rig.R, rig.t)
    H = rig.rgb_from_thermal(rgb_size_wh=(480, 640), thermal_size_wh=(120, 160))
    np.testing.assert_allclose(_apply(H, xy_th), xy_rgb, atol=1e-4)
    Hi = rig.thermal_from_rgb(rgb_size_wh=(480, 640), thermal_size_wh=(120, 160))
    np.testing.assert_allclose(_apply(Hi, xy_rgb), xy_th, atol=1e-4)


def test_rotated_rig_keeps_the_geometry() -> None:
    rig = _rig(dist_rgb=(-0.1, 0.02, 0.001, 0.0005, 0.0), dist_th=(-0.3, 0.1, 0.0, 0.001, 0.0))
    X = _points(100, depth=(2, 20))
    xy_rgb, xy_th = _project(rig.rgb, X), _project(rig.thermal, X, rig.R, rig.t)
    for k in (1, 3):
        rot = rig.rotated(k)
        _, Q = rig.rgb.rotated(k)
        Xr = X @ Q.T  # the same points in the rotated RGB frame
        np.testing.assert_allclose(
            _project(rot.rgb, Xr), _rot90_pixel_map((1080, 1440), k)(xy_rgb), atol=1e-6
        )
        np.testing.assert_allclose(
            _project(rot.thermal, Xr, rot.R, rot.t),
            _rot90_pixel_map((480, 640), k)(xy_th),
            atol=1e-6,
        )
        assert rot.baseline_m == pytest.approx(rig.baseline_m)


@pytest.mark.parametrize("normal", [(0, 0, 1), (0.3, -0.2, 1.0)])
def test_plane_homography_is_exact_on_the_plane(normal) -> None:
    rig = _rig()
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    d = 1.7
    rng = np.random.default_rng(3)
    # points on n . X = d: pick (x, y) rays and solve for the depth
    rays = np.c_[rng.uniform(-0.4, 0.4, 100), rng.uniform(-0.5, 0.5, 100), np.ones(100)]
    X = rays * (d / (rays @ n))[:, None]
    xy_rgb = _project(rig.rgb, X)
    xy_th = _project(rig.thermal, X, rig.R, rig.t)
    np.testing.assert_allclose(
        _apply(rig.thermal_from_rgb_plane(d, normal=normal), xy_rgb), xy_th, atol=1e-6
    )
    np.testing.assert_allclose(
        _apply(rig.rgb_from_thermal_plane(d, normal=normal), xy_th), xy_rgb, atol=1e-6
    )
    # the infinite homography is off by the parallax at 1.7 m
    assert np.abs(_apply(rig.rgb_from_thermal(), xy_th) - xy_rgb).max() > 1.0
    with pytest.raises(ValueError):
        rig.thermal_from_rgb_plane(0.0)


# ---------------------------------------------------------------------------------- files
def test_rig_file_round_trip(tmp_path: pathlib.Path) -> None:
    rig = _rig(dist_rgb=(-0.1, 0.02, 0.001, 0.0005, 0.03))
    rig = Rig(
        **{
            **rig.__dict__,
            "rms": {"rgb": 0.3, "thermal": 0.4, "stereo": 0.5},
            "views": {"used": ["a", "b"], "rejected": {"c": "no board"}},
            "opencv": cv2.__version__,
            "extra": {"homography_note": "x"},
        }
    )
    path = write_rig(rig, tmp_path / "sub" / "rig.json")
    data = json.loads(path.read_text())
    assert data["schema"] == 1 and data["source"] == "truth"
    assert data["rgb"]["size"] == [1080, 1440] and len(data["rgb"]["dist"]) == 5
    back = read_rig(path)
    np.testing.assert_array_equal(back.rgb.K, rig.rgb.K)
    np.testing.assert_array_equal(back.thermal.dist, rig.thermal.dist)
    np.testing.assert_array_equal(back.R, rig.R)
    np.testing.assert_array_equal(back.t, rig.t)
    assert (
        back.rms == rig.rms and back.views == rig.views and back.extra == {"homography_note": "x"}
    )
    assert back.to_dict() == rig.to_dict()
    assert not list(tmp_path.glob("sub/*.tmp"))


def test_read_rig_by_name_finds_the_shipped_nominal_rig() -> None:
    assert "flir-one-pro" in available_rigs()
    rig = read_rig("flir-one-pro")
    assert rig.source == "nominal"
    assert rig.rgb.size_wh == (1080, 1440) and rig.thermal.size_wh == (480, 640)
    assert rig.baseline_m == pytest.approx(0.01)
    assert 50 < rig.thermal.fov_deg[1] < 60  # FLIR spec: 55 x 43 degrees


@pytest.mark.parametrize(
    ("content", "match"),
    [
        ("{not json", "not valid JSON"),
        ('{"schema": 2}', "schema 2"),
        ("[1, 2]", "JSON object"),
        ('{"schema": 1, "rgb": {}, "thermal": {}, "R": [], "t": []}', "rgb camera"),
        (None, "K must have shape"),
        (None, "rotation"),
    ],
)
def test_bad_rig_files_raise_rigfileerror_naming_the_file(
    tmp_path: pathlib.Path, content: str | None, match: str
) -> None:
    path = tmp_path / "bad.json"
    if content is None:
        data = _rig().to_dict()
        if match.startswith("K"):
            data["thermal"]["K"] = [[1, 0], [0, 1]]
        else:
            data["R"] = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]
        content = json.dumps(data)
    path.write_text(content)
    with pytest.raises(RigFileError, match=match) as info:
        read_rig(path)
    assert str(path) in str(info.value)


def test_missing_rig_file_or_name(tmp_path: pathlib.Path) -> None:
    with pytest.raises(RigFileError, match="not found") as info:
        read_rig(tmp_path / "nope.json")
    assert "nope.json" in str(info.value)
    with pytest.raises(RigFileError, match="flir-one-pro"):
        read_rig("no-such-rig")
