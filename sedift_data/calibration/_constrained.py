"""Stereo pose with a fixed baseline / t_z = 0, optionally refining the thermal camera.

The RGB camera is held fixed. OpenCV's stereoCalibrate can neither hold parts of t fixed nor
refine one camera only, so this fits R, the free part of t, every board pose (in the RGB
frame) and optionally the thermal intrinsics by least squares on the reprojection errors of
both cameras. t is parametrised as ``b * (cos(el) cos(az), cos(el) sin(az), sin(el))``: ``b``
is fixed for a measured baseline, ``el = 0`` for t_z = 0.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from sedift_data.calibration.solve import CameraSolution

Array = npt.NDArray[np.float64]


def _t_from(params: Array, baseline_m: float | None, tz_zero: bool) -> Array:
    if baseline_m is None and tz_zero:
        return np.array([params[0], params[1], 0.0])
    if baseline_m is None:
        return params[:3].copy()
    az = params[0]
    el = 0.0 if tz_zero else params[1]
    return baseline_m * np.array(
        [math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)]
    )


def _t_params(t: Array, baseline_m: float | None, tz_zero: bool) -> Array:
    if baseline_m is None and tz_zero:
        return np.array([t[0], t[1]])
    if baseline_m is None:
        return t.copy()
    az = math.atan2(t[1], t[0])
    el = math.atan2(t[2], math.hypot(t[0], t[1]))
    return np.array([az]) if tz_zero else np.array([az, el])


def solve_constrained(
    obj: list[npt.NDArray[np.float32]],
    p_rgb: list[npt.NDArray[np.float32]],
    p_th: list[npt.NDArray[np.float32]],
    rgb: CameraSolution,
    thermal: CameraSolution,
    names: list[str],
    R0: Array,
    t0: Array,
    *,
    baseline_m: float | None,
    tz_zero: bool,
    refine_thermal: bool = False,
    fix_k3: bool = True,
) -> tuple[Array, Array, float, dict[str, float], Array, Array, dict[str, Array | float]]:
    """Fit R, the (constrained) t and the board poses, and optionally the thermal intrinsics.

    With ``refine_thermal`` the thermal camera's K and distortion (k3 too unless ``fix_k3``)
    are fitted as well, the RGB camera staying fixed: the well-resolved visible camera anchors
    the poorly-resolved thermal one through the common board poses.

    Returns:
        ``(R, t, rms_px, per_view_rms_px, K_thermal, dist_thermal, std)`` where ``std`` holds
        the standard deviations of the fit (from its Jacobian): ``rotation_deg``, ``t_m`` (3,)
        and, when refined, ``thermal`` (fx, fy, cx, cy).
    """
    import cv2
    from scipy.optimize import least_squares

    if baseline_m is not None and not baseline_m > 0:
        raise ValueError(f"baseline_m must be > 0, got {baseline_m}")
    K1, d1, K2, d2 = rgb.camera.K, rgb.camera.dist, thermal.camera.K, thermal.camera.dist
    rvec0, _ = cv2.Rodrigues(np.asarray(R0, dtype=np.float64))
    tp0 = _t_params(np.asarray(t0, dtype=np.float64).ravel(), baseline_m, tz_zero)
    n_t = 3 + len(tp0)
    n_dist = (4 if fix_k3 else 5) if refine_thermal else 0
    intr0 = (
        np.r_[K2[0, 0], K2[1, 1], K2[0, 2], K2[1, 2], d2[:n_dist]]
        if refine_thermal
        else np.zeros(0)
    )
    n_rig = n_t + len(intr0)
    poses = np.concatenate([np.r_[rgb.rvecs[n], rgb.tvecs[n]] for n in names])
    x0 = np.r_[rvec0.ravel(), tp0, intr0, poses]
    sizes = [len(o) for o in obj]

    def thermal_model(x: Array) -> tuple[Array, Array]:
        if not refine_thermal:
            return K2, d2
        fx, fy, cx, cy = x[n_t : n_t + 4]
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
        d = d2.copy()
        d[:n_dist] = x[n_t + 4 : n_rig]
        return K, d

    def residuals(x: Array) -> Array:
        rvec, t = x[:3], _t_from(x[3:n_t], baseline_m, tz_zero)
        K2x, d2x = thermal_model(x)
        out = []
        for i, o in enumerate(obj):
            rv, tv = x[n_rig + 6 * i : n_rig + 6 * i + 3], x[n_rig + 6 * i + 3 : n_rig + 6 * i + 6]
            a, _ = cv2.projectPoints(o, rv, tv, K1, d1)
            rv_th, tv_th = cv2.composeRT(rv, tv, rvec, t)[:2]
            b, _ = cv2.projectPoints(o, rv_th, tv_th, K2x, d2x)
            out.append((a.reshape(-1, 2) - p_rgb[i].reshape(-1, 2)).ravel())
            out.append((b.reshape(-1, 2) - p_th[i].reshape(-1, 2)).ravel())
        return np.concatenate(out)

    # a dense Levenberg-Marquardt fit: a few hundred parameters at most, starting next to the
    # optimum (OpenCV's unconstrained solution)
    fit = least_squares(residuals, x0, method="lm", x_scale="jac")
    R, _ = cv2.Rodrigues(fit.x[:3])
    t = _t_from(fit.x[3:n_t], baseline_m, tz_zero)
    K_th, d_th = thermal_model(fit.x)
    res = fit.fun
    per_view, row = {}, 0
    for n, m in zip(names, sizes, strict=True):
        per_view[n] = float(
            np.sqrt(np.mean(np.square(res[row : row + 4 * m]).reshape(-1, 2).sum(axis=1)))
        )
        row += 4 * m
    rms = float(np.sqrt(np.mean(np.square(res).reshape(-1, 2).sum(axis=1))))
    std = _fit_std(fit.jac, res, len(fit.x))
    # propagate the t parametrisation (angles / fixed length) to the std of t itself
    eps = 1e-7
    tp = fit.x[3:n_t]
    J_t = np.stack(
        [(_t_from(tp + eps * e, baseline_m, tz_zero) - t) / eps for e in np.eye(len(tp))], axis=1
    )
    cov_tp = std["cov"][3:n_t, 3:n_t]
    out_std: dict[str, Array | float] = {
        "rotation_deg": float(np.degrees(np.sqrt(np.trace(std["cov"][:3, :3])))),
        "t_m": np.sqrt(np.clip(np.diag(J_t @ cov_tp @ J_t.T), 0, None)),
    }
    if refine_thermal:
        out_std["thermal"] = np.sqrt(np.clip(np.diag(std["cov"])[n_t : n_t + 4], 0, None))
    return np.asarray(R, dtype=np.float64), t, rms, per_view, K_th, d_th, out_std


def _fit_std(jac: Array, res: Array, n_params: int) -> dict[str, Array]:
    """Covariance of a least-squares fit: inv(J^T J) * residual variance."""
    dof = max(1, len(res) - n_params)
    sigma2 = float(res @ res) / dof
    cov = np.linalg.pinv(jac.T @ jac) * sigma2
    return {"cov": cov}
