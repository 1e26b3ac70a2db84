"""The true rig of a synthetic session: two pinhole cameras with OpenCV distortion, R and t.

Everything is in the STORED (portrait) orientation of a FLIR One Pro file: the visible camera
is 1080 x 1440 (W x H), the thermal sensor 120 x 160 native (W x H), stored 4x upsampled as
480 x 640. Frames: X_thermal = R @ X_rgb + t (metres); pixel coordinates follow the OpenCV
pixel-centre convention (integer coordinates are pixel centres).

The 4x upsampling (bilinear, half-pixel centres, as ``cv2.resize`` does) maps a native pixel
coordinate ``x_n`` to the stored coordinate ``x_s = 4 * x_n + 1.5``, so the stored camera has
``fx_s = 4 fx_n``, ``cx_s = 4 cx_n + 1.5`` (same for y) and the same distortion coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.serde import field_options, to_jsonable

__all__ = ["PinholeCamera", "TrueRig", "make_true_rig", "upsampled_camera"]

F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]

UPSAMPLE = 4  # the FLIR One Pro app stores the 160x120 sensor image upsampled 4x


@dataclass(frozen=True, kw_only=True, eq=False)
class PinholeCamera:
    """A pinhole camera with the OpenCV 5-coefficient distortion model.

    Attributes:
        K: (3, 3) float64 intrinsic matrix (pixels).
        dist: (5,) float64 ``k1, k2, p1, p2, k3``.
        size_wh: image size ``(width, height)`` in pixels.
    """

    K: F64
    dist: F64
    size_wh: tuple[int, int] = field(metadata=field_options(key="size"))
    _cache: dict[str, Any] = field(
        default_factory=dict, repr=False, compare=False, metadata=field_options(skip=True)
    )

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        dist = np.asarray(self.dist, dtype=np.float64).reshape(-1)
        if K.shape != (3, 3):
            raise ValueError(f"K must be (3, 3), got {K.shape}")
        if dist.shape != (5,):
            raise ValueError(f"dist must have 5 coefficients (k1,k2,p1,p2,k3), got {dist.shape}")
        if len(self.size_wh) != 2 or min(self.size_wh) <= 0:
            raise ValueError(f"size_wh must be (w, h) > 0, got {self.size_wh}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "size_wh", (int(self.size_wh[0]), int(self.size_wh[1])))

    @property
    def width(self) -> int:
        """Image width in pixels."""
        return self.size_wh[0]

    @property
    def height(self) -> int:
        """Image height in pixels."""
        return self.size_wh[1]

    def distort_normalized(self, xn: npt.NDArray[Any], yn: npt.NDArray[Any]) -> tuple[F64, F64]:
        """Apply the distortion to undistorted normalized coordinates (x/z, y/z)."""
        k1, k2, p1, p2, k3 = self.dist
        r2 = xn * xn + yn * yn
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        xd = xn * radial + 2.0 * p1 * xn * yn + p2 * (r2 + 2.0 * xn * xn)
        yd = yn * radial + p1 * (r2 + 2.0 * yn * yn) + 2.0 * p2 * xn * yn
        return xd, yd

    def project(self, xyz: npt.ArrayLike) -> F64:
        """Project camera-frame points to pixels.

        Args:
            xyz: (N, 3) points in this camera's frame, metres, z > 0.

        Returns:
            (N, 2) float64 pixel ``xy`` (x = column), distortion applied.
        """
        pts = np.asarray(xyz, dtype=np.float64).reshape(-1, 3)
        z = pts[:, 2]
        xd, yd = self.distort_normalized(pts[:, 0] / z, pts[:, 1] / z)
        K = self.K
        return np.stack([K[0, 0] * xd + K[0, 1] * yd + K[0, 2], K[1, 1] * yd + K[1, 2]], axis=1)

    def undistort_normalized(self, xy: npt.ArrayLike, *, iterations: int = 30) -> F64:
        """Pixels -> undistorted normalized coordinates (the inverse of ``project``).

        Fixed-point iteration; with the mild distortion used here it converges to < 1e-9.

        Args:
            xy: (N, 2) pixel coordinates.
            iterations: Number of fixed-point iterations.

        Returns:
            (N, 2) float64 ``(x/z, y/z)``.
        """
        pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        K = self.K
        yd = (pts[:, 1] - K[1, 2]) / K[1, 1]
        xd = (pts[:, 0] - K[0, 2] - K[0, 1] * yd) / K[0, 0]
        k1, k2, p1, p2, k3 = self.dist
        x, y = xd.copy(), yd.copy()
        for _ in range(iterations):
            r2 = x * x + y * y
            radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
            dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
            dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
            x = (xd - dx) / radial
            y = (yd - dy) / radial
        return np.stack([x, y], axis=1)

    def pixel_rays(self) -> F32:
        """Ray directions ``(x/z, y/z, 1)`` of every pixel centre, (H, W, 3) float32 (cached).

        The inverse distortion is solved exactly on every 4th pixel and interpolated
        bilinearly in between (error < 1e-3 px for the mild distortion used here; a full-size
        solve would take seconds).
        """
        rays = self._cache.get("rays")
        if rays is None:
            w, h = self.size_wh
            step = 4
            xs = np.arange(0, w + step, step, dtype=np.float64)
            ys = np.arange(0, h + step, step, dtype=np.float64)
            gx, gy = np.meshgrid(xs, ys)
            n = self.undistort_normalized(np.stack([gx.ravel(), gy.ravel()], axis=1))
            nx = n[:, 0].reshape(len(ys), len(xs))
            ny = n[:, 1].reshape(len(ys), len(xs))
            px, py = np.arange(w), np.arange(h)
            ix, fx = px // step, (px % step) / step
            iy, fy = py // step, (py % step) / step
            rays = np.empty((h, w, 3), dtype=np.float32)
            for c, grid in ((0, nx), (1, ny)):
                top = grid[iy][:, ix] * (1 - fx) + grid[iy][:, ix + 1] * fx
                bot = grid[iy + 1][:, ix] * (1 - fx) + grid[iy + 1][:, ix + 1] * fx
                rays[..., c] = top * (1 - fy)[:, None] + bot * fy[:, None]
            rays[..., 2] = 1.0
            self._cache["rays"] = rays
        return rays

    def normalized_extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the undistorted normalized coordinates of the image."""
        ext = self._cache.get("extent")
        if ext is None:
            w, h = self.size_wh
            xs = np.linspace(-0.5, w - 0.5, 64)
            ys = np.linspace(-0.5, h - 0.5, 64)
            border = np.concatenate(
                [
                    np.stack([xs, np.full_like(xs, -0.5)], 1),
                    np.stack([xs, np.full_like(xs, h - 0.5)], 1),
                    np.stack([np.full_like(ys, -0.5), ys], 1),
                    np.stack([np.full_like(ys, w - 0.5), ys], 1),
                ]
            )
            n = self.undistort_normalized(border)
            ext = (
                float(n[:, 0].min()),
                float(n[:, 0].max()),
                float(n[:, 1].min()),
                float(n[:, 1].max()),
            )
            self._cache["extent"] = ext
        return ext

    def to_dict(self) -> dict[str, Any]:
        """The contract-4 camera entry: ``{"K": 3x3, "dist": [5], "size": [w, h]}``."""
        return to_jsonable(self)


def upsampled_camera(camera: PinholeCamera, factor: int = UPSAMPLE) -> PinholeCamera:
    """The camera of an image upsampled ``factor`` x with half-pixel centres (``cv2.resize``).

    ``x_up = factor * x + (factor - 1) / 2``: fx, fy and the skew scale by ``factor``, the
    principal point by the same affine map; the distortion (in normalized coordinates) is
    unchanged.
    """
    A = np.array([[factor, 0.0, (factor - 1) / 2], [0.0, factor, (factor - 1) / 2], [0, 0, 1]])
    w, h = camera.size_wh
    return PinholeCamera(K=A @ camera.K, dist=camera.dist.copy(), size_wh=(w * factor, h * factor))


@dataclass(frozen=True, kw_only=True, eq=False)
class TrueRig:
    """The ground-truth rig: rgb camera, native thermal camera, ``X_thermal = R @ X_rgb + t``.

    Attributes:
        rgb: The visible camera at its stored size (1080 x 1440 W x H).
        thermal_native: The thermal sensor at its native size (120 x 160 W x H, portrait).
        R: (3, 3) float64 rotation, thermal_from_rgb.
        t: (3,) float64 translation in metres.
    """

    rgb: PinholeCamera
    thermal_native: PinholeCamera
    R: F64
    t: F64

    @cached_property
    def thermal_stored(self) -> PinholeCamera:
        """The thermal camera of the stored 4x-upsampled image (480 x 640 W x H)."""
        return upsampled_camera(self.thermal_native, UPSAMPLE)

    @property
    def thermal_centre_in_rgb(self) -> F64:
        """The thermal camera centre in the rgb frame, ``-R^T t`` (metres)."""
        return -(self.R.T @ self.t)

    def rgb_to_thermal_frame(self, xyz_rgb: npt.ArrayLike) -> F64:
        """(N, 3) points rgb frame -> thermal frame."""
        pts = np.asarray(xyz_rgb, dtype=np.float64).reshape(-1, 3)
        return pts @ self.R.T + self.t

    def to_rig_dict(self, *, layout: Literal["flir", "paired"] = "flir") -> dict[str, Any]:
        """The rig as a contract-4 rig-file dict (schema 1, ``"source": "truth"``).

        Args:
            layout: ``"flir"`` describes the stored 480x640 thermal image, ``"paired"`` the
                native 120x160 one (the paired layout stores the sensor's native size).
        """
        import cv2  # lazy: keeps `import sedift_data...` cheap (CLI --help, workers)

        thermal = self.thermal_stored if layout == "flir" else self.thermal_native
        rvec, _ = cv2.Rodrigues(self.R)
        return {
            "schema": 1,
            "rgb": self.rgb.to_dict(),
            "thermal": thermal.to_dict(),
            "R": self.R.tolist(),
            "t": self.t.tolist(),
            "rms": {},
            "std": {},
            "board": {},
            "views": {"used": [], "rejected": {}},
            "parallax": {},
            "source": "truth",
            "opencv": cv2.__version__,
            "rotation_deg": float(np.degrees(np.linalg.norm(rvec))),
            "baseline_m": float(np.linalg.norm(self.t)),
        }


def make_true_rig(seed: int) -> TrueRig:
    """The true rig for a seed: FLIR One Pro-like intrinsics with small per-seed variation.

    Visible: f about 1150 px (field of view about 50 x 64 degrees portrait), principal point
    within about 10 px of the centre, mild radial distortion. Thermal: the 160x120 sensor with a
    55 x 43 degree field of view (f about 154 native px), mild barrel distortion. R a rotation
    of a few tenths of a degree, t about 1.1 cm mostly along x.

    Args:
        seed: Any integer; the same seed gives the same rig.

    Returns:
        The :class:`TrueRig`.
    """
    import cv2

    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 7001])
    f_rgb = 1150.0 * (1.0 + 0.02 * rng.uniform(-1, 1))
    K_rgb = np.array(
        [
            [f_rgb, 0.0, 539.5 + rng.uniform(-8, 8)],
            [0.0, f_rgb * (1.0 + 0.002 * rng.uniform(-1, 1)), 719.5 + rng.uniform(-8, 8)],
            [0.0, 0.0, 1.0],
        ]
    )
    dist_rgb = np.array(
        [
            0.04 + 0.01 * rng.uniform(-1, 1),
            -0.06 + 0.01 * rng.uniform(-1, 1),
            2e-4 * rng.uniform(-1, 1),
            2e-4 * rng.uniform(-1, 1),
            0.0,
        ]
    )
    f_th = 80.0 / np.tan(np.radians(27.5)) * (1.0 + 0.02 * rng.uniform(-1, 1))
    K_th = np.array(
        [
            [f_th, 0.0, 59.5 + rng.uniform(-1.5, 1.5)],
            [0.0, f_th * (1.0 + 0.003 * rng.uniform(-1, 1)), 79.5 + rng.uniform(-1.5, 1.5)],
            [0.0, 0.0, 1.0],
        ]
    )
    dist_th = np.array(
        [
            -0.10 + 0.02 * rng.uniform(-1, 1),
            0.05 + 0.02 * rng.uniform(-1, 1),
            3e-4 * rng.uniform(-1, 1),
            3e-4 * rng.uniform(-1, 1),
            0.0,
        ]
    )
    rvec = np.radians(rng.uniform(0.15, 0.45, size=3) * rng.choice([-1.0, 1.0], size=3))
    R, _ = cv2.Rodrigues(rvec.reshape(3, 1))
    t = np.array(
        [
            0.0112 * (1.0 + 0.05 * rng.uniform(-1, 1)),
            0.0006 * rng.uniform(-1, 1),
            0.0004 * rng.uniform(-1, 1),
        ]
    )
    return TrueRig(
        rgb=PinholeCamera(K=K_rgb, dist=dist_rgb, size_wh=(1080, 1440)),
        thermal_native=PinholeCamera(K=K_th, dist=dist_th, size_wh=(120, 160)),
        R=np.asarray(R, dtype=np.float64),
        t=t,
    )
