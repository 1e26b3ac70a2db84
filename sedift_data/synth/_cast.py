"""Ray casting of the synthetic scenes: one ray per pixel, the nearest quad wins.

Every pixel of a camera is a ray through its (distorted) pixel centre; the nearest quad it hits
gives the depth, the quad and the surface coordinates (u, v). The work is limited per quad to
the pixel box its projection can cover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sedift_data.synth._rig_truth import PinholeCamera
from sedift_data.synth._scene import Quad, Scene
from sedift_data.synth._thermal import MATERIALS

__all__ = ["Hits", "cast_image", "cast_points", "quad_table"]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I16 = npt.NDArray[np.int16]


@dataclass(frozen=True, kw_only=True, eq=False)
class Hits:
    """Per-ray result of a cast.

    Attributes:
        depth: float32 ray parameter for rays with z = 1 in the casting camera, i.e. the depth
            (camera z, metres); ``inf`` where the ray sees the sky.
        quad: int16 index of the quad hit, -1 for the sky.
        u: float32 surface coordinate along the quad's e1 (m).
        v: float32 surface coordinate along the quad's e2 (m).
    """

    depth: F32
    quad: I16
    u: F32
    v: F32


def quad_table(scene: Scene) -> _QuadTable:
    """The scene's quads as arrays (built once per scene)."""
    qt = scene.cache.get("quad_table")
    if not isinstance(qt, _QuadTable):
        qt = _QuadTable(scene)
        scene.cache["quad_table"] = qt
    return qt


class _QuadTable:
    """The quads of a scene as arrays (for vectorised lookups)."""

    def __init__(self, scene: Scene) -> None:
        q = scene.quads
        self.n = len(q)
        self.centre = np.array([x.centre for x in q]).reshape(-1, 3)
        self.e1 = np.array([x.e1 for x in q]).reshape(-1, 3)
        self.e2 = np.array([x.e2 for x in q]).reshape(-1, 3)
        self.normal = np.array([x.normal for x in q]).reshape(-1, 3)
        self.half_u = np.array([x.half_u for x in q], dtype=np.float32)
        self.half_v = np.array([x.half_v for x in q], dtype=np.float32)
        self.material = np.array([MATERIALS[x.material].id for x in q], dtype=np.int8)
        self.colour = np.array([x.colour for x in q], dtype=np.float32).reshape(-1, 3)
        self.brightness = np.array([x.brightness for x in q], dtype=np.float32)
        self.sun = np.array([x.sun_factor for x in q], dtype=np.float32)
        self.offset = np.array([x.temp_offset_k for x in q], dtype=np.float32)
        self.tex = np.array([x.tex_offset for x in q], dtype=np.float32).reshape(-1, 2)
        self.windows = np.array(
            [x.windows if x.windows is not None else (0.0,) * 7 + (-1.0,) for x in q],
            dtype=np.float32,
        ).reshape(-1, 8)

    def materials_at(
        self, q: npt.NDArray[np.int64], u: F32, v: F32
    ) -> tuple[npt.NDArray[np.int8], F32, F32]:
        """Material id at surface points, with window-local coordinates (du, dv) for glass."""
        mat = np.take(self.material, q)
        du = np.zeros(len(q), np.float32)
        dv = np.zeros(len(q), np.float32)
        for k in np.flatnonzero(self.windows[:, 7] > 0):
            u0, v0, su, sv, ww, wh, nc, nr = (float(x) for x in self.windows[k])
            sel = np.flatnonzero(q == k)
            if len(sel) == 0:
                continue
            uu, vv = u[sel], v[sel]
            a = uu - (u0 + np.clip(np.rint((uu - u0) / su), 0, nc - 1) * su)
            b = vv - (v0 + np.clip(np.rint((vv - v0) / sv), 0, nr - 1) * sv)
            inside = (np.abs(a) <= ww / 2) & (np.abs(b) <= wh / 2)
            idx = sel[inside]
            mat[idx] = MATERIALS["glass"].id
            du[idx] = a[inside]
            dv[idx] = b[inside]
        return mat, du, dv


def _clip_polygon_z(poly: F64, z_min: float) -> F64:
    """Clip a convex polygon (N, 3) to ``z >= z_min`` (Sutherland-Hodgman, one plane)."""
    out: list[F64] = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        a_in, b_in = a[2] >= z_min, b[2] >= z_min
        if a_in:
            out.append(a)
        if a_in != b_in:
            s = (z_min - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


def _pixel_box(
    quad: Quad, camera: PinholeCamera, R: F64, t: F64
) -> tuple[int, int, int, int] | None:
    """``(y0, y1, x0, x1)`` pixel box that contains the projection of ``quad``, or None."""
    corners = quad.corners() @ R.T + t
    poly = _clip_polygon_z(corners, 0.05)
    if len(poly) < 3:
        return None
    xn, yn = poly[:, 0] / poly[:, 2], poly[:, 1] / poly[:, 2]
    ex0, ex1, ey0, ey1 = camera.normalized_extent()
    m = 0.03
    x0, x1 = max(xn.min(), ex0 - m), min(xn.max(), ex1 + m)
    y0, y1 = max(yn.min(), ey0 - m), min(yn.max(), ey1 + m)
    if x0 >= x1 or y0 >= y1:
        return None
    s = np.linspace(0.0, 1.0, 33)
    bx = np.concatenate(
        [x0 + (x1 - x0) * s, np.full_like(s, x1), x1 - (x1 - x0) * s, np.full_like(s, x0)]
    )
    by = np.concatenate(
        [np.full_like(s, y0), y0 + (y1 - y0) * s, np.full_like(s, y1), y1 - (y1 - y0) * s]
    )
    xy = camera.project(np.stack([bx, by, np.ones_like(bx)], axis=1))
    w, h = camera.size_wh
    px0 = max(0, math.floor(xy[:, 0].min()) - 3)
    px1 = min(w, math.ceil(xy[:, 0].max()) + 4)
    py0 = max(0, math.floor(xy[:, 1].min()) - 3)
    py1 = min(h, math.ceil(xy[:, 1].max()) + 4)
    if px0 >= px1 or py0 >= py1:
        return None
    return py0, py1, px0, px1


def _cast_block(
    dx: F32,
    dy: F32,
    centre: F64,
    e1: F64,
    e2: F64,
    normal: F64,
    half_u: float,
    half_v: float,
    k: int,
    best: F32,
    qidx: I16,
    ub: F32,
    vb: F32,
) -> None:
    """Intersect rays ``(dx, dy, 1)`` from the origin with one quad; update hits in place.

    All arrays are views of the same shape (a pixel box); the quad is in the casting camera's
    frame. ``t`` is then the depth (camera z).
    """
    f32 = np.float32
    num = f32(normal @ centre)
    dn = dx * f32(normal[0])
    dn += dy * f32(normal[1])
    dn += f32(normal[2])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = np.divide(num, dn, out=dn)
    hit = t > f32(1e-4)
    hit &= t < best
    if not hit.any():
        return
    # u = (t d - c) . e1,  v = (t d - c) . e2
    u = dx * f32(e1[0])
    u += dy * f32(e1[1])
    u += f32(e1[2])
    u *= t
    u -= f32(centre @ e1)
    hit &= np.abs(u) <= f32(half_u)
    v = dx * f32(e2[0])
    v += dy * f32(e2[1])
    v += f32(e2[2])
    v *= t
    v -= f32(centre @ e2)
    hit &= np.abs(v) <= f32(half_v)
    np.copyto(best, t, where=hit)
    np.copyto(qidx, np.int16(k), where=hit)
    np.copyto(ub, u, where=hit)
    np.copyto(vb, v, where=hit)


def _scene_in_camera(scene: Scene, R: F64, t: F64) -> list[tuple[F64, F64, F64, F64, float, float]]:
    """Every quad's centre, e1, e2, normal in a camera frame ``X_cam = R X_rgb + t``."""
    return [
        (R @ q.centre + t, R @ q.e1, R @ q.e2, R @ q.normal, q.half_u, q.half_v)
        for q in scene.quads
    ]


def cast_points(
    scene: Scene, xy_normalized: npt.ArrayLike, *, R: F64 | None = None, t: F64 | None = None
) -> Hits:
    """Cast the rays of undistorted normalized points (N, 2) of a camera ``X_cam = R X + t``.

    ``R``/``t`` default to the rgb camera (identity). No culling: for small sets of rays.
    """
    xy = np.asarray(xy_normalized, dtype=np.float32).reshape(-1, 2)
    R = np.eye(3) if R is None else R
    t = np.zeros(3) if t is None else t
    n = len(xy)
    dx, dy = np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1])
    best = np.full(n, np.inf, dtype=np.float32)
    qidx = np.full(n, -1, dtype=np.int16)
    ub, vb = np.zeros(n, np.float32), np.zeros(n, np.float32)
    for k, (c, e1, e2, nrm, hu, hv) in enumerate(_scene_in_camera(scene, R, t)):
        _cast_block(dx, dy, c, e1, e2, nrm, hu, hv, k, best, qidx, ub, vb)
    return Hits(depth=best, quad=qidx, u=ub, v=vb)


def cast_image(
    scene: Scene, camera: PinholeCamera, planes: tuple[F32, F32], R: F64, t: F64
) -> Hits:
    """Cast every pixel of a camera ``X_cam = R @ X_rgb + t``.

    Args:
        scene: The scene (rgb frame).
        camera: The casting camera (for the per-quad pixel boxes).
        planes: ``(x/z, y/z)`` of every pixel's undistorted ray, two (H, W) float32 arrays.
        R: (3, 3) rotation of the camera from the rgb frame.
        t: (3,) translation (metres).

    Returns:
        The (H, W) hits; depth is the camera's z.
    """
    dx, dy = planes
    h, w = dx.shape
    best = np.full((h, w), np.inf, dtype=np.float32)
    qidx = np.full((h, w), -1, dtype=np.int16)
    ub = np.zeros((h, w), np.float32)
    vb = np.zeros((h, w), np.float32)
    for k, (quad, geo) in enumerate(zip(scene.quads, _scene_in_camera(scene, R, t), strict=True)):
        box = _pixel_box(quad, camera, R, t)
        if box is None:
            continue
        y0, y1, x0, x1 = box
        win = (slice(y0, y1), slice(x0, x1))
        _cast_block(dx[win], dy[win], *geo, k, best[win], qidx[win], ub[win], vb[win])
    return Hits(depth=best, quad=qidx, u=ub, v=vb)
