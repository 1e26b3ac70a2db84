"""One synthetic capture: scene or board view, rendered into both cameras, with its truth.

The functions here are pure (arrays in, arrays + JSON-ready truth out); writing files is the
session's job. ``render_scene_thermal`` is the public entry point for tests and experiments that
compare the thermal appearance of one scene under different weather histories.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.synth._render import (
    RigRenderer,
    ThermalRender,
    cast_points,
    point_temperature,
    quad_table,
)
from sedift_data.synth._rig_truth import TrueRig
from sedift_data.synth._scene import BoardSpec, Scene, make_board_scene
from sedift_data.synth._thermal import MATERIAL_BY_ID, material_terms, solar_irradiance

__all__ = [
    "RenderedCapture",
    "render_board_view",
    "render_scene_capture",
    "render_scene_thermal",
    "sample_bilinear",
]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
Layout = Literal["flir", "paired"]

logger = logging.getLogger(__name__)

MIN_POINTS = 24
_CELL_ORDER = (4, 0, 8, 2, 6, 1, 7, 3, 5)  # centre, corners, then edges
BOARD_DISTANCE_M = (0.5, 1.6)
BOARD_TILT_DEG = (15.0, 40.0)
FAR_M = 10.0
SMOOTH_TOL_K = 0.05  # a sample point's blurred noise-free value is within this of its truth


@dataclass(frozen=True, kw_only=True, eq=False)
class RenderedCapture:
    """A rendered capture before encoding.

    Attributes:
        visible: (1440, 1080, 3) uint8 RGB.
        thermal: The thermal rendering (temperatures, °C).
        truth: JSON-ready truth for this capture (points, depth range, board corners, ...).
    """

    visible: npt.NDArray[np.uint8]
    thermal: ThermalRender
    truth: dict[str, Any]


def sample_bilinear(image: npt.ArrayLike, xy: npt.ArrayLike) -> F64:
    """Bilinear samples of a (H, W) image at (N, 2) pixel ``xy`` (pixel-centre convention).

    Points must lie inside ``[0, W-1] x [0, H-1]``.
    """
    img = np.asarray(image, dtype=np.float64)
    pts = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    h, w = img.shape
    x = np.clip(pts[:, 0], 0, w - 1)
    y = np.clip(pts[:, 1], 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2)
    fx, fy = x - x0, y - y0
    top = img[y0, x0] * (1 - fx) + img[y0, x0 + 1] * fx
    bot = img[y0 + 1, x0] * (1 - fx) + img[y0 + 1, x0 + 1] * fx
    return np.asarray(top * (1 - fy) + bot * fy, dtype=np.float64)


def render_scene_thermal(
    scene: Scene,
    rig: TrueRig,
    history_c: npt.ArrayLike,
    *,
    time_utc: datetime,
    lat: float,
    lon: float,
    clearness: float,
    noise_k: float = 0.0,
    seed: int = 0,
    renderer: RigRenderer | None = None,
) -> ThermalRender:
    """Render a scene's thermal field for a given 72-hour air-temperature history.

    Args:
        scene: From :func:`sedift_data.synth.make_scene`.
        rig: The true rig (the thermal camera renders).
        history_c: (72,) hourly air temperature, °C, oldest first (the 72 hours before the
            capture hour).
        time_utc: Capture time (aware UTC): the solar term.
        lat: Latitude (degrees).
        lon: Longitude (degrees, east positive).
        clearness: Sky clearness 0..1.
        noise_k: Sensor noise standard deviation per native pixel (kelvin).
        seed: Seed of the noise.
        renderer: A renderer of ``rig`` to reuse (its rays are computed once).

    Returns:
        The :class:`~sedift_data.synth._render.ThermalRender` (stored grid 640 x 480).

    Raises:
        ValueError: If the history is not 72 finite values.
    """
    r = RigRenderer(rig) if renderer is None else renderer
    hist = np.asarray(history_c, dtype=np.float64)
    terms = material_terms(hist, time_utc=time_utc, lat=lat, lon=lon, clearness=clearness)
    return r.render_thermal(
        scene, terms, air_c=float(hist[-1]), noise_k=noise_k, rng=np.random.default_rng(seed)
    )


def _exposure(sun: float) -> float:
    return 0.62 + 0.45 * math.sqrt(max(sun, 0.0))


def render_scene_capture(
    renderer: RigRenderer,
    scene: Scene,
    history_c: npt.ArrayLike,
    *,
    time_utc: datetime,
    lat: float,
    lon: float,
    clearness: float,
    noise_k: float,
    layout: Layout,
    rng: np.random.Generator,
) -> RenderedCapture:
    """Render a scene capture and pick its truth sample points.

    Returns:
        The capture; ``truth`` holds ``depth_range_m``, ``air_temp_c``, ``material_temp_c``
        (fully sunlit base per material) and ``points`` (see docs/synth.md).
    """
    hist = np.asarray(history_c, dtype=np.float64)
    terms = material_terms(hist, time_utc=time_utc, lat=lat, lon=lon, clearness=clearness)
    sun = solar_irradiance(time_utc, lat, lon, clearness)
    rgb_hits = renderer.cast_rgb(scene)
    visible = renderer.render_visible(
        scene, exposure=_exposure(sun), cloudiness=1 - clearness, rng=rng, hits=rgb_hits
    )
    air = float(hist[-1])
    thermal = renderer.render_thermal(scene, terms, air_c=air, noise_k=noise_k, rng=rng)
    finite = rgb_hits.depth[np.isfinite(rgb_hits.depth)]
    points = _sample_points(renderer.rig, scene, thermal, terms, air_c=air, layout=layout, rng=rng)
    truth = {
        "depth_range_m": [round(float(finite.min()), 3), round(float(finite.max()), 3)],
        "sky_fraction": round(float(1.0 - finite.size / rgb_hits.depth.size), 4),
        "air_temp_c": round(air, 3),
        "material_temp_c": {k: round(b + s, 3) for k, (b, s) in terms.items() if k != "board"},
        "points": points,
    }
    return RenderedCapture(visible=visible, thermal=thermal, truth=truth)


def _sample_points(
    rig: TrueRig,
    scene: Scene,
    thermal: ThermalRender,
    terms: dict[str, tuple[float, float]],
    *,
    air_c: float,
    layout: Layout,
    rng: np.random.Generator,
) -> list[dict[str, Any]]:
    """Scene points seen by both cameras, in smooth thermal regions, several beyond 10 m."""
    cam_th = rig.thermal_stored if layout == "flir" else rig.thermal_native
    clean = thermal.stored_clean if layout == "flir" else thermal.native_clean
    margin = 2.0 if layout == "flir" else 0.5
    w, h = rig.rgb.size_wh
    tw, th_ = cam_th.size_wh
    far_pts: list[dict[str, Any]] = []
    near_pts: list[dict[str, Any]] = []
    for round_ in range(20):
        xy = np.stack([rng.uniform(0, w - 1, 600), rng.uniform(0, h - 1, 600)], axis=1)
        n = rig.rgb.undistort_normalized(xy)
        hits = cast_points(scene, n)
        ok = hits.quad >= 0
        z = hits.depth.astype(np.float64)
        xyz = np.stack([n[:, 0] * z, n[:, 1] * z, z], axis=1)
        x_th = rig.rgb_to_thermal_frame(np.where(ok[:, None], xyz, 1.0))
        txy = cam_th.project(x_th)
        ok &= (txy[:, 0] >= margin) & (txy[:, 0] <= tw - 1 - margin)
        ok &= (txy[:, 1] >= margin) & (txy[:, 1] <= th_ - 1 - margin)
        back = cast_points(scene, x_th[:, :2] / x_th[:, 2:], R=rig.R, t=rig.t)
        ok &= np.abs(back.depth - x_th[:, 2]) < 1e-3 * x_th[:, 2] + 1e-4
        idx = np.nonzero(ok)[0]
        if len(idx) == 0:
            continue
        temp = point_temperature(
            scene, hits.quad[idx], hits.u[idx], hits.v[idx], terms, air_c=air_c
        )
        smooth = np.abs(sample_bilinear(clean, txy[idx]) - temp) < SMOOTH_TOL_K
        mats = quad_table(scene).materials_at(
            hits.quad[idx].astype(np.int64), hits.u[idx], hits.v[idx]
        )[0]
        # the stored point (micrometres) is the truth; its pixels are its exact projections
        xyz_r = np.round(xyz[idx], 6)
        xy_r = rig.rgb.project(xyz_r)
        txy_r = cam_th.project(rig.rgb_to_thermal_frame(xyz_r))
        for j in np.nonzero(smooth)[0]:
            i = idx[j]
            rec = {
                "xyz_m": [float(c) for c in xyz_r[j]],
                "rgb_xy": [round(float(c), 6) for c in xy_r[j]],
                "thermal_xy": [round(float(c), 6) for c in txy_r[j]],
                "depth_m": float(xyz_r[j, 2]),
                "temp_c": round(float(temp[j]), 4),
                "material": MATERIAL_BY_ID[int(mats[j])].name,
            }
            (far_pts if z[i] > FAR_M else near_pts).append(rec)
        total = len(far_pts) + len(near_pts)
        if (len(far_pts) >= 12 and total >= 32) or (round_ >= 5 and total >= MIN_POINTS):
            break
    if len(far_pts) + len(near_pts) < MIN_POINTS:
        logger.warning(
            "only %d truth points found in a %s scene", len(far_pts) + len(near_pts), scene.category
        )
    chosen = far_pts[:12]
    chosen += near_pts[: 32 - len(chosen)]
    chosen += far_pts[12 : 12 + max(0, 32 - len(chosen))]
    return chosen


def board_pose(
    rig: TrueRig,
    board: BoardSpec,
    rng: np.random.Generator,
    *,
    index: int,
    distance_m: tuple[float, float] = BOARD_DISTANCE_M,
    tilt_deg: tuple[float, float] = BOARD_TILT_DEG,
) -> tuple[Scene, F64, F64, float, float]:
    """A board pose for view ``index`` that keeps the whole board inside both images.

    The board centre is aimed at cell ``index mod 9`` of a 3x3 grid over the thermal image
    (centre first, then corners, then edges), so a handful of views covers the frame.

    Returns:
        ``(scene, R_board, t_board, distance_m, tilt_rad)``.
    """
    cols, rows = board.inner_corners
    s = board.square_m
    pad = (1 + board.margin_squares) * s
    outline = np.array(
        [
            [-pad, -pad, 0],
            [(cols - 1) * s + pad, -pad, 0],
            [(cols - 1) * s + pad, (rows - 1) * s + pad, 0],
            [-pad, (rows - 1) * s + pad, 0],
        ]
    )
    # stratify the board centre over a 3x3 grid of the thermal image (view k -> cell k mod 9)
    # so that a handful of views already covers the corners, where distortion shows most
    tw, th_h = rig.thermal_stored.size_wh
    cell = _CELL_ORDER[index % 9]
    for attempt in range(2000):
        jitter = 1.0 if attempt < 1500 else 0.0  # fall back to the cell centre
        gx = (cell % 3 + 0.5 + jitter * float(rng.uniform(-0.5, 0.5))) / 3
        gy = (cell // 3 + 0.5 + jitter * float(rng.uniform(-0.5, 0.5))) / 3
        # cells at the border aim the board centre further out (it still has to fit)
        px = np.array([[gx, gy]]) * (tw - 1, th_h - 1)
        n = rig.thermal_stored.undistort_normalized(px)[0]
        d_rgb = rig.R.T @ np.array([n[0], n[1], 1.0])
        distance = float(rng.uniform(*distance_m))
        tilt = math.radians(float(rng.uniform(*tilt_deg)))
        direction = (float(d_rgb[0] / d_rgb[2]), float(d_rgb[1] / d_rgb[2]))
        scene, R_b, t_b = make_board_scene(
            rng, board, distance_m=distance, tilt_rad=tilt, direction=direction
        )
        corners = outline @ R_b.T + t_b
        if np.any(corners[:, 2] <= 0.1):
            continue
        if _inside(rig.rgb.project(corners), rig.rgb.size_wh, 20.0) and _inside(
            rig.thermal_stored.project(rig.rgb_to_thermal_frame(corners)),
            rig.thermal_stored.size_wh,
            4.0,
        ):
            break
    else:  # pragma: no cover - the sampler always finds a pose for this rig
        raise RuntimeError("no board pose fits both images")
    return scene, R_b, t_b, distance, tilt


def render_board_view(
    renderer: RigRenderer,
    board: BoardSpec,
    *,
    air_c: float,
    noise_k: float,
    layout: Layout,
    rng: np.random.Generator,
    index: int = 0,
) -> RenderedCapture:
    """A heated-board view at 0.5-1.6 m, tilted 15-40 degrees, fully inside both images.

    The board centre of view ``index`` lies in cell ``index mod 9`` of a 3x3 grid over the
    thermal image (in a per-session shuffled order), so views cover the whole frame.

    Returns:
        The capture; ``truth`` holds the board pose (``X_rgb = R_board @ X_board + t_board``),
        its distance and tilt, and the inner corners' pixel positions in both images.
    """
    rig = renderer.rig
    cam_th = rig.thermal_stored if layout == "flir" else rig.thermal_native
    obj = board.object_points()
    scene, R_b, t_b, distance, tilt = board_pose(rig, board, rng, index=index)
    visible = renderer.render_visible(
        scene, exposure=float(rng.uniform(0.85, 1.05)), cloudiness=0.0, rng=rng, board=board
    )
    terms = {
        "facade": (air_c + float(rng.normal(0.0, 0.3)), 0.0),
        "board": (air_c, 0.0),
        "sky": (air_c, 0.0),
    }
    thermal = renderer.render_thermal(
        scene, terms, air_c=air_c, noise_k=noise_k, rng=rng, board=board
    )
    X = obj @ R_b.T + t_b
    truth = {
        "distance_m": round(distance, 4),
        "tilt_deg": round(math.degrees(tilt), 3),
        "air_temp_c": round(air_c, 3),
        "R_board": R_b.tolist(),
        "t_board": t_b.tolist(),
        "corners_rgb_xy": np.round(rig.rgb.project(X), 4).tolist(),
        "corners_thermal_xy": np.round(cam_th.project(rig.rgb_to_thermal_frame(X)), 4).tolist(),
    }
    return RenderedCapture(visible=visible, thermal=thermal, truth=truth)


def _inside(xy: F64, size_wh: tuple[int, int], margin: float) -> bool:
    w, h = size_wh
    return bool(
        np.all(
            (xy[:, 0] >= margin)
            & (xy[:, 0] <= w - 1 - margin)
            & (xy[:, 1] >= margin)
            & (xy[:, 1] <= h - 1 - margin)
        )
    )
