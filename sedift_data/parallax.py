"""The parallax left by the infinite homography (paper eq. remainingerror, design.md section 5).

A point ``X = (X, Y, Z)`` in the RGB frame is seen by the thermal camera along the ray
``R X + t``; the infinite homography maps that ray back to the RGB ray ``X + t'`` with
``t' = R.T @ t`` (the thermal centre offset expressed in the RGB frame). The registration error
in RGB (output-grid) pixels is therefore, exactly for a pinhole output camera,

    e = | ( fx (X t'_z - Z t'_x), fy (Y t'_z - Z t'_y) ) | / ( Z (Z + t'_z) ),

which is the paper's equation with ``R = I``. For the pixel with normalised coordinates
``(u, v)`` (``X = u Z``) this is ``e = |(fx (u t'_z - t'_x), fy (v t'_z - t'_y))| / (Z + t'_z)``:
it falls monotonically with depth, so the bound for all points beyond ``Z_min`` is its value
at ``Z_min``, maximised over the output image, and the depth beyond which it stays under a
tolerance has a closed form. ``Z`` is the depth along the RGB optical axis (not the range).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.defaults import MIN_DEPTH_M, OUT_SIZE_WH
from sedift_data.projection import project_points, thermal_points
from sedift_data.rig import Camera, Rig
from sedift_data.serde import field_options, to_jsonable

__all__ = [
    "DEFAULT_DEPTHS_M",
    "OUTPUT_SIZE_WH",
    "ParallaxTable",
    "output_camera",
    "parallax_bound_of_rays_px",
    "parallax_bound_px",
    "parallax_depth_m",
    "parallax_error_px",
    "parallax_table",
]

OUTPUT_SIZE_WH = OUT_SIZE_WH  # the dataset's output grid (sedift_data.defaults), as (W, H)
DEFAULT_DEPTHS_M = (1.0, MIN_DEPTH_M, 5.0, 10.0, 50.0)
#: Written beside the parallax table in rig files, for their readers.
PARALLAX_FORMULA = "e = f |(X t'z - Z t'x, Y t'z - Z t'y)| / (Z (Z + t'z)), t' = R^T t"


def output_camera(rig: Rig, out_size_wh: tuple[int, int] = OUTPUT_SIZE_WH) -> Camera:
    """The RGB camera on the output grid (undistorted, scaled, and rotated if needed).

    If the RGB camera's stored orientation (portrait/landscape) differs from the output's, the
    camera is turned a quarter (the parallax magnitudes do not depend on the direction).
    """
    cam = rig.rgb
    w, h = cam.size_wh
    if (w > h) != (out_size_wh[0] > out_size_wh[1]) and w != h:
        cam, _ = cam.rotated(1)
    return Camera(K=cam.scaled(out_size_wh).K, dist=np.zeros(5), size_wh=out_size_wh)


def _thermal_offset_rgb(rig: Rig) -> npt.NDArray[np.float64]:
    return np.asarray(rig.R.T @ rig.t, dtype=np.float64)


def parallax_error_px(
    rig: Rig,
    xy: npt.ArrayLike,
    depth_m: float | npt.ArrayLike,
    *,
    out_size_wh: tuple[int, int] = OUTPUT_SIZE_WH,
) -> npt.NDArray[np.float64]:
    """The registration error at output pixels ``xy`` for points at depth ``depth_m``.

    Args:
        rig: the rig.
        xy: (N, 2) output-grid pixels (x = column), undistorted RGB view.
        depth_m: depth(s) along the RGB optical axis, metres; scalar or (N,).
        out_size_wh: the output grid (see :func:`output_camera`).

    Returns:
        (N,) float64 error in output pixels.
    """
    cam = output_camera(rig, out_size_wh)
    tp = _rotated_offset(rig, out_size_wh)
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    z = np.broadcast_to(np.asarray(depth_m, dtype=np.float64), (len(pts),))
    u = (pts[:, 0] - cam.cx) / cam.fx
    v = (pts[:, 1] - cam.cy) / cam.fy
    X, Y = u * z, v * z
    ex = cam.fx * (X * tp[2] - z * tp[0]) / (z * (z + tp[2]))
    ey = cam.fy * (Y * tp[2] - z * tp[1]) / (z * (z + tp[2]))
    return np.asarray(np.hypot(ex, ey), dtype=np.float64)


def _rotated_offset(rig: Rig, out_size_wh: tuple[int, int]) -> npt.NDArray[np.float64]:
    w, h = rig.rgb.size_wh
    tp = _thermal_offset_rgb(rig)
    if (w > h) != (out_size_wh[0] > out_size_wh[1]) and w != h:
        _, Q = rig.rgb.rotated(1)
        tp = Q @ tp
    return tp


def _max_numerator(rig: Rig, out_size_wh: tuple[int, int], step_px: int) -> tuple[float, float]:
    cam = output_camera(rig, out_size_wh)
    tp = _rotated_offset(rig, out_size_wh)
    w, h = out_size_wh
    # |.| is convex in (u, v), so its maximum over the image rectangle is at a corner; the grid
    # (with edges) is kept for robustness and costs little
    xs = np.unique(np.r_[np.arange(0, w, step_px), w - 1]).astype(np.float64)
    ys = np.unique(np.r_[np.arange(0, h, step_px), h - 1]).astype(np.float64)
    x, y = np.meshgrid(xs, ys)
    u = (x - cam.cx) / cam.fx
    v = (y - cam.cy) / cam.fy
    num = np.hypot(cam.fx * (u * tp[2] - tp[0]), cam.fy * (v * tp[2] - tp[1]))
    return float(num.max()), float(tp[2])


def parallax_bound_px(
    rig: Rig,
    min_depth_m: float = MIN_DEPTH_M,
    *,
    out_size_wh: tuple[int, int] = OUTPUT_SIZE_WH,
    step_px: int = 16,
) -> float:
    """The largest registration error over the output image for points at depth >= ``min_depth_m``.

    Returns ``inf`` when ``min_depth_m`` is not beyond the thermal camera's centre.

    Raises:
        ValueError: If ``min_depth_m`` is not > 0.
    """
    if not min_depth_m > 0:
        raise ValueError(f"min_depth_m must be > 0, got {min_depth_m}")
    num, tz = _max_numerator(rig, out_size_wh, step_px)
    if min_depth_m + tz <= 0:  # only for absurd rigs (|t| of metres): unbounded
        return math.inf
    return num / (min_depth_m + tz)


def parallax_bound_of_rays_px(
    rays: npt.NDArray[np.float64],
    therm_map_xy: npt.NDArray[np.float64],
    R: npt.NDArray[np.float64],
    t: npt.NDArray[np.float64],
    K_t: npt.NDArray[np.float64],
    dist_t: npt.NDArray[np.float64],
    out_K: npt.NDArray[np.float64],
    *,
    min_depth_m: float,
) -> float:
    """The numeric twin of :func:`parallax_bound_px` for registration maps (any rotation,
    distortion and plane depth): the largest error (output-grid px) for points at depth
    >= ``min_depth_m`` over the given output-pixel rays.

    Along a ray the thermal position moves monotonically with 1/Z, so the extremes are the
    nearest depth and infinity. The thermal-pixel error is converted to output pixels by the
    ratio of the focal lengths.

    Args:
        rays: (N, 3) float64 RGB-frame rays (z = 1) of output pixels.
        therm_map_xy: (N, 2) float64 thermal pixels the maps sample for those rays.
        R: (3, 3) thermal_from_rgb rotation.
        t: (3,) thermal_from_rgb translation, metres.
        K_t: (3, 3) thermal camera matrix at the thermal image's size.
        dist_t: Thermal distortion coefficients.
        out_K: (3, 3) camera matrix of the output grid (stored orientation).
        min_depth_m: Nearest scene depth, metres.

    Returns:
        The bound in output-grid pixels (0.0 for no rays).
    """
    worst = 0.0
    for depth in (min_depth_m, None):
        true_xy = project_points(thermal_points(rays, R, t, depth), K_t, dist_t)
        err = float(np.max(np.hypot(*(true_xy - therm_map_xy).T))) if len(rays) else 0.0
        worst = max(worst, err)
    scale = math.sqrt(out_K[0, 0] * out_K[1, 1]) / math.sqrt(K_t[0, 0] * K_t[1, 1])
    return worst * scale


def parallax_depth_m(
    rig: Rig,
    tol_px: float = 5.0,
    *,
    out_size_wh: tuple[int, int] = OUTPUT_SIZE_WH,
    step_px: int = 16,
) -> float:
    """The depth beyond which the error stays under ``tol_px`` everywhere on the output image.

    Returns 0.0 for a rig without baseline.

    Raises:
        ValueError: If ``tol_px`` is not > 0.
    """
    if not tol_px > 0:
        raise ValueError(f"tol_px must be > 0, got {tol_px}")
    num, tz = _max_numerator(rig, out_size_wh, step_px)
    return max(0.0, num / tol_px - tz)


@dataclass(frozen=True, kw_only=True)
class ParallaxTable:
    """The parallax bound at a few depths, and the depth where it drops below a tolerance.

    Attributes:
        depths_m: depths along the RGB optical axis, metres.
        bound_px: the bound at each depth, output pixels.
        tol_px: the tolerance.
        depth_below_tol_m: depth beyond which the bound stays under ``tol_px``.
        out_size_wh: the output grid the bound refers to.
        baseline_m: the rig's baseline.
    """

    depths_m: tuple[float, ...]
    bound_px: tuple[float, ...] = field(metadata=field_options(round_to=4))
    tol_px: float
    depth_below_tol_m: float = field(metadata=field_options(round_to=4))
    out_size_wh: tuple[int, int] = field(metadata=field_options(key="out_size"))
    baseline_m: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (the rig file's ``parallax`` field), with the formula for readers."""
        return {**to_jsonable(self), "formula": PARALLAX_FORMULA}


def parallax_table(
    rig: Rig,
    *,
    depths_m: Sequence[float] = DEFAULT_DEPTHS_M,
    tol_px: float = 5.0,
    out_size_wh: tuple[int, int] = OUTPUT_SIZE_WH,
) -> ParallaxTable:
    """The parallax bound at ``depths_m`` and the depth where it drops below ``tol_px``."""
    return ParallaxTable(
        depths_m=tuple(float(d) for d in depths_m),
        bound_px=tuple(parallax_bound_px(rig, d, out_size_wh=out_size_wh) for d in depths_m),
        tol_px=float(tol_px),
        depth_below_tol_m=parallax_depth_m(rig, tol_px, out_size_wh=out_size_wh),
        out_size_wh=(int(out_size_wh[0]), int(out_size_wh[1])),
        baseline_m=rig.baseline_m,
    )
