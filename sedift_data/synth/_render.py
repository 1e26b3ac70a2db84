"""Ray casting of a scene into both cameras of the true rig, visible shading, thermal field.

Every pixel of each camera is a ray through its (distorted) pixel centre; the nearest quad it
hits gives the depth, the material and the surface coordinates (u, v). Both cameras cast rays
against the same 3-D geometry from their own centres, so near objects show the true parallax.
Work is limited per quad to the pixel box its projection can cover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


import numpy as np
import numpy.typing as npt

from sedift_data.synth._rig_truth import UPSAMPLE, PinholeCamera, TrueRig
from sedift_data.synth._scene import BoardSpec, Quad, Scene
from sedift_data.synth._texture import sample_tile, texture_tile, value_noise
from sedift_data.synth._thermal import MATERIALS

__all__ = ["Hits", "RigRenderer", "ThermalRender", "cast_points", "point_temperature"]

F32 = npt.NDArray[np.float32]
F64 = npt.NDArray[np.float64]
I16 = npt.NDArray[np.int16]

THERMAL_PSF_SIGMA_NATIVE_PX = 0.5  # Gaussian sensor/optics blur, in native 160x120 pixels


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


@dataclass(frozen=True, kw_only=True, eq=False)
class ThermalRender:
    """A thermal rendering.

    Attributes:
        native_clean: (h, w) float32 °C at the native sensor size, pixel-integrated and
            blurred, without noise.
        native: ``native_clean`` plus sensor noise.
        stored_clean: ``native_clean`` upsampled 4x (bilinear, half-pixel centres).
        stored: ``native`` upsampled 4x: what a FLIR One Pro file stores.
        material: (4h, 4w) int8 material id at the stored grid (point samples).
        truth_stored: (4h, 4w) float32 °C point-sampled true surface temperature.
    """

    native_clean: F32
    native: F32
    stored_clean: F32
    stored: F32
    material: npt.NDArray[np.int8]
    truth_stored: F32


def _noise_pattern(shape: tuple[int, ...], rng: np.random.Generator) -> npt.NDArray[np.int16]:
    """Sensor noise for the visible image (about 1.2 grey levels): a cached random field cut at
    a random offset (drawing 4.7 M normals per image would dominate the render time)."""
    key = shape
    field = _NOISE_FIELDS.get(key)
    if field is None:
        big = (shape[0] + 64, shape[1] + 64, *shape[2:])
        field = np.rint(np.random.default_rng(99).normal(0.0, 1.2, big)).astype(np.int16)
        _NOISE_FIELDS[key] = field
    oy, ox = (int(x) for x in rng.integers(0, 64, 2))
    return field[oy : oy + shape[0], ox : ox + shape[1]]


_NOISE_FIELDS: dict[tuple[int, ...], npt.NDArray[np.int16]] = {}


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
        self.windows = np.array([x.windows if x.windows is not None else (0.0,) * 7 + (-1.0,)
                                 for x in q], dtype=np.float32).reshape(-1, 8)

    def materials_at(self, q: npt.NDArray[np.int64], u: F32, v: F32) -> tuple[
            npt.NDArray[np.int8], F32, F32]:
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


def _pixel_box(quad: Quad, camera: PinholeCamera, R: F64, t: F64) -> tuple[int, int, int, int] | None:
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
    bx = np.concatenate([x0 + (x1 - x0) * s, np.full_like(s, x1), x1 - (x1 - x0) * s,
                         np.full_like(s, x0)])
    by = np.concatenate([np.full_like(s, y0), y0 + (y1 - y0) * s, np.full_like(s, y1),
                         y1 - (y1 - y0) * s])
    xy = camera.project(np.stack([bx, by, np.ones_like(bx)], axis=1))
    w, h = camera.size_wh
    px0 = max(0, math.floor(xy[:, 0].min()) - 3)
    px1 = min(w, math.ceil(xy[:, 0].max()) + 4)
    py0 = max(0, math.floor(xy[:, 1].min()) - 3)
    py1 = min(h, math.ceil(xy[:, 1].max()) + 4)
    if px0 >= px1 or py0 >= py1:
        return None
    return py0, py1, px0, px1


def _cast_block(dx: F32, dy: F32, centre: F64, e1: F64, e2: F64, normal: F64,
                half_u: float, half_v: float, k: int,
                best: F32, qidx: I16, ub: F32, vb: F32) -> None:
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
    return [(R @ q.centre + t, R @ q.e1, R @ q.e2, R @ q.normal, q.half_u, q.half_v)
            for q in scene.quads]


def cast_points(scene: Scene, xy_normalized: npt.ArrayLike, *, R: F64 | None = None,
                t: F64 | None = None) -> Hits:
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


class RigRenderer:
    """Renders scenes into both cameras of a :class:`TrueRig` (rays computed once).

    Args:
        rig: The true rig.
    """

    def __init__(self, rig: TrueRig) -> None:
        self.rig = rig
        self.rgb_rays = rig.rgb.pixel_rays()
        th = rig.thermal_stored.pixel_rays()
        self.thermal_rays_cam = th
        # a thermal ray d_th in the rgb frame is R^T d_th (for direction-dependent sky)
        self.thermal_rays = (th.reshape(-1, 3) @ rig.R.astype(np.float32)).reshape(th.shape)
        self._planes = {
            "rgb": (np.ascontiguousarray(self.rgb_rays[..., 0]),
                    np.ascontiguousarray(self.rgb_rays[..., 1])),
            "thermal": (np.ascontiguousarray(th[..., 0]), np.ascontiguousarray(th[..., 1])),
        }

    def cast_rgb(self, scene: Scene) -> Hits:
        """Cast every rgb pixel (depth = rgb camera z)."""
        return self._cast_image(scene, self.rig.rgb, self._planes["rgb"], np.eye(3), np.zeros(3))

    def cast_thermal(self, scene: Scene) -> Hits:
        """Cast every pixel of the stored (4x) thermal grid (depth = thermal camera z)."""
        return self._cast_image(scene, self.rig.thermal_stored, self._planes["thermal"],
                                self.rig.R, self.rig.t)

    @staticmethod
    def _cast_image(scene: Scene, camera: PinholeCamera, planes: tuple[F32, F32],
                    R: F64, t: F64) -> Hits:
        dx, dy = planes
        h, w = dx.shape
        best = np.full((h, w), np.inf, dtype=np.float32)
        qidx = np.full((h, w), -1, dtype=np.int16)
        ub = np.zeros((h, w), np.float32)
        vb = np.zeros((h, w), np.float32)
        for k, (quad, geo) in enumerate(zip(scene.quads, _scene_in_camera(scene, R, t),
                                            strict=True)):
            box = _pixel_box(quad, camera, R, t)
            if box is None:
                continue
            y0, y1, x0, x1 = box
            win = (slice(y0, y1), slice(x0, x1))
            _cast_block(dx[win], dy[win], *geo, k, best[win], qidx[win], ub[win], vb[win])
        return Hits(depth=best, quad=qidx, u=ub, v=vb)

    # ------------------------------------------------------------------ visible
    def render_visible(self, scene: Scene, *, exposure: float, cloudiness: float,
                       rng: np.random.Generator, board: BoardSpec | None = None,
                       hits: Hits | None = None) -> npt.NDArray[np.uint8]:
        """The visible image (H, W, 3) uint8 RGB of the rgb camera."""
        import cv2

        hits = self.cast_rgb(scene) if hits is None else hits
        img = shade_visible(scene, hits, self.rgb_rays, exposure=exposure,
                            cloudiness=cloudiness, board=board)
        img8 = np.empty(img.shape, dtype=np.uint8)
        np.multiply(img, np.float32(255.0), out=img)
        np.clip(img, 0.0, 255.0, out=img)
        np.copyto(img8, img, casting="unsafe")
        img8 = cv2.GaussianBlur(img8, (0, 0), 0.6)
        return cv2.add(img8, _noise_pattern(img8.shape, rng), dtype=cv2.CV_8U)

    # ------------------------------------------------------------------ thermal
    def render_thermal(self, scene: Scene, terms: dict[str, tuple[float, float]], *,
                       air_c: float, noise_k: float, rng: np.random.Generator | None,
                       board: BoardSpec | None = None, hits: Hits | None = None,
                       ) -> ThermalRender:
        """The thermal field: point samples on the 4x grid, integrated, blurred, noisy.

        Args:
            scene: The scene.
            terms: ``{material: (base_c, solar_c)}`` from the thermal model.
            air_c: Air temperature now (°C), for the sky and the board.
            noise_k: Standard deviation of the per-native-pixel sensor noise (kelvin).
            rng: Noise source (may be None when ``noise_k`` is 0).
            board: The board spec for board scenes.
            hits: A precomputed thermal cast of ``scene``.
        """
        import cv2

        hits = self.cast_thermal(scene) if hits is None else hits
        truth = surface_temperature(scene, hits, self.thermal_rays, terms, air_c=air_c,
                                    board=board)
        qt = quad_table(scene)
        material = np.zeros(hits.quad.shape, dtype=np.int8)
        hit = hits.quad >= 0
        material[hit] = qt.materials_at(hits.quad[hit].astype(np.int64), hits.u[hit],
                                        hits.v[hit])[0]
        hs, ws = truth.shape
        f = UPSAMPLE
        native = truth.reshape(hs // f, f, ws // f, f).mean(axis=(1, 3), dtype=np.float64)
        native_clean = cv2.GaussianBlur(native.astype(np.float32), (0, 0),
                                        THERMAL_PSF_SIGMA_NATIVE_PX,
                                        borderType=cv2.BORDER_REPLICATE)
        if noise_k > 0:
            if rng is None:
                raise ValueError("rng is required when noise_k > 0")
            noisy = native_clean + rng.normal(0.0, noise_k, native_clean.shape).astype(np.float32)
        else:
            noisy = native_clean.copy()
        up = (ws, hs)
        return ThermalRender(
            native_clean=native_clean,
            native=noisy,
            stored_clean=cv2.resize(native_clean, up, interpolation=cv2.INTER_LINEAR),
            stored=cv2.resize(noisy, up, interpolation=cv2.INTER_LINEAR),
            material=material.astype(np.int8),
            truth_stored=truth,
        )


# ---------------------------------------------------------------------- shading functions
_TEXTURES = {  # material -> (tile seed, spectral slope, texel size in metres, contrast)
    "facade": (1, 1.2, 0.01, 0.10),
    "glass": (5, 1.8, 0.03, 0.12),
    "asphalt": (2, 0.6, 0.008, 0.16),
    "vegetation": (3, 1.0, 0.012, 0.38),
    "car": (4, 1.6, 0.02, 0.03),
    "board": (6, 1.0, 0.004, 0.02),
}
_TILE = 512


def _atlas() -> tuple[F32, F32, F32, F32]:
    """All material tiles side by side (each padded by its own wrap-around border), and per
    material id: the atlas x origin, the texel size and the contrast."""
    cached = _ATLAS.get("atlas")
    if cached is None:
        n_ids = max(m.id for m in MATERIALS.values()) + 1
        atlas = np.zeros((_TILE + 2, (_TILE + 2) * n_ids), dtype=np.float32)
        x0 = np.zeros(n_ids, np.float32)
        texel = np.ones(n_ids, np.float32)
        contrast = np.zeros(n_ids, np.float32)
        for name, (seed, beta, tex_m, con) in _TEXTURES.items():
            mid = MATERIALS[name].id
            tile = texture_tile(name, seed=seed, beta=beta)
            padded = np.pad(tile, 1, mode="wrap")
            atlas[:, mid * (_TILE + 2) : (mid + 1) * (_TILE + 2)] = padded
            x0[mid] = mid * (_TILE + 2) + 1
            texel[mid] = tex_m
            contrast[mid] = con
        cached = (atlas, x0, texel, contrast)
        _ATLAS["atlas"] = cached
    return cached


_ATLAS: dict[str, tuple[F32, F32, F32, F32]] = {}


_SKY_STEP = 4  # the sky is smooth: shade it on every 4th pixel and upsample


def _sky_fields(rays: F32) -> tuple[F32, F32]:
    """Horizon mix and cloud noise on a coarse grid of a ray image (cached per ray image)."""
    key = (rays.shape, float(rays[0, 0, 0]), float(rays[-1, -1, 1]))
    cached = _SKY.get(key)
    if cached is None:
        coarse = rays[_SKY_STEP // 2 :: _SKY_STEP, _SKY_STEP // 2 :: _SKY_STEP]
        d = coarse / np.linalg.norm(coarse, axis=-1, keepdims=True)
        up = np.clip(-d[..., 1], 0.0, 1.0)  # y down: -y is up
        mix = np.exp(-up * 5.0).astype(np.float32)
        tile = texture_tile("clouds", seed=7, beta=1.6, min_period_px=3.0)
        n = sample_tile(tile, np.ascontiguousarray(d[..., 0]).ravel(),
                        np.ascontiguousarray(d[..., 1]).ravel(), 0.004, np.float32(0.0),
                        np.float32(0.0)).reshape(mix.shape)
        cached = (mix, n)
        _SKY.clear()  # one rig per process
        _SKY[key] = cached
    return cached


_SKY: dict[tuple[object, ...], tuple[F32, F32]] = {}


def _sky_colour(scene: Scene, rays: F32, cloudiness: float) -> F32:
    """(H, W, 3) sky colour of a ray image: zenith-to-horizon gradient and clouds."""
    import cv2

    mix, n = _sky_fields(rays)
    shift = int(float(scene.sky_colour[0]) * 997.0) % 23
    n = np.roll(n, shift, axis=1)
    horizon = np.array([0.82, 0.86, 0.92], dtype=np.float32)
    zen = scene.sky_colour.astype(np.float32)
    clouds = np.clip(np.float32(0.45) * n + np.float32(1.6 * cloudiness - 0.9), 0.0, 1.0)
    a = (1 - mix) * (1 - clouds)
    b = mix * (1 - clouds)
    out = a[..., None] * zen
    out += b[..., None] * horizon
    out += (np.float32(0.9) * clouds)[..., None]
    h, w = rays.shape[:2]
    return cv2.resize(out, (w, h), interpolation=cv2.INTER_LINEAR)


def shade_visible(scene: Scene, hits: Hits, rays: F32, *, exposure: float, cloudiness: float,
                  board: BoardSpec | None = None) -> F32:
    """Linear-ish RGB in [0, 1], (H, W, 3) float32, before blur and noise."""
    import cv2

    qt = quad_table(scene)
    h, w = hits.quad.shape
    sky = hits.quad < 0
    if qt.n == 0 or np.all(sky):
        return _sky_colour(scene, rays, cloudiness)
    q = np.maximum(hits.quad, 0).astype(np.intp)
    u, v = hits.u, hits.v
    mat8, du, dv = qt.materials_at(q.ravel(), u.ravel(), v.ravel())
    mat = mat8.reshape(h, w).astype(np.intp)
    atlas, x0, texel, contrast = _atlas()
    size = np.float32(_TILE)
    inv = np.float32(1.0) / texel
    inv_m = np.take(inv, mat)
    mx = u * inv_m
    mx += np.take(qt.tex[:, 0], q)
    mx -= size * np.floor(mx / size)
    mx += np.take(x0, mat)
    my = v * inv_m
    my += np.take(qt.tex[:, 1], q)
    my -= size * np.floor(my / size)
    my += np.float32(1.0)
    noise = cv2.remap(atlas, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    lum = np.take(contrast, mat) * noise
    lum += np.float32(1.0)
    col = np.take(qt.colour, q, axis=0)  # (H, W, 3)
    lum_f, col_f, mat_f = lum.reshape(-1), col.reshape(-1, 3), mat.reshape(-1)
    q_f, v_f = q.reshape(-1), v.reshape(-1)
    sky_f = sky.reshape(-1)
    sel = np.flatnonzero((mat_f == MATERIALS["glass"].id) & ~sky_f)
    if len(sel):
        a, b = du[sel], dv[sel]
        w_half = qt.windows[q_f[sel], 4] / 2
        h_half = qt.windows[q_f[sel], 5] / 2
        frame = (np.abs(a) > w_half - 0.07) | (np.abs(b) > h_half - 0.07) | (np.abs(a) < 0.03)
        tint = (0.9 + 0.2 * (qt.tex[q_f[sel], 0] % 1.0))[:, None]
        glass = np.array([0.16, 0.21, 0.28], dtype=np.float32) * tint
        glass[frame] = np.array([0.85, 0.85, 0.82], dtype=np.float32)
        col_f[sel] = glass
        lum_f[sel] += np.where(frame, 0.0, 0.6 * (0.5 - 0.5 * b / np.maximum(h_half, 1e-3)))
    sel = np.flatnonzero((mat_f == MATERIALS["car"].id) & ~sky_f)
    if len(sel):
        rel = v_f[sel] / qt.half_v[q_f[sel]]
        lum_f[sel] += 0.4 * np.exp(-(((rel + 0.2) / 0.12) ** 2))
        vertical = np.abs(qt.e2[q_f[sel], 1]) > 0.9
        col_f[sel[vertical & (rel < -0.25)]] = np.array([0.12, 0.14, 0.17], dtype=np.float32)
        col_f[sel[vertical & (rel > 0.6)]] = np.array([0.05, 0.05, 0.05], dtype=np.float32)
    if board is not None:
        sel = np.flatnonzero((mat_f == MATERIALS["board"].id) & ~sky_f)
        black, _ = _board_squares(hits.u.reshape(-1)[sel], v_f[sel], board)
        col_f[sel] = np.where(black[:, None], np.float32(0.06), np.float32(0.92))
    lum *= np.take(qt.brightness, q)
    lum *= np.float32(exposure)
    out = col * lum[..., None]
    if np.any(sky):
        cv2.copyTo(_sky_colour(scene, rays, cloudiness), sky.view(np.uint8), out)
    return out


def _board_squares(u: F32, v: F32, board: BoardSpec) -> tuple[npt.NDArray[np.bool_],
                                                            npt.NDArray[np.bool_]]:
    cols, rows = board.inner_corners
    s = board.square_m
    a = np.floor(u / s + (cols + 1) / 2)
    b = np.floor(v / s + (rows + 1) / 2)
    inside = (a >= 0) & (a <= cols) & (b >= 0) & (b <= rows)
    black = inside & ((a + b) % 2 == 0)
    return black, inside


def point_temperature(scene: Scene, quad: npt.ArrayLike, u: npt.ArrayLike, v: npt.ArrayLike,
                      terms: dict[str, tuple[float, float]], *, air_c: float,
                      board: BoardSpec | None = None) -> F32:
    """True surface temperature (°C) at surface points ``(quad, u, v)`` (quad >= 0)."""
    qt = quad_table(scene)
    q = np.asarray(quad, dtype=np.int64)
    us = np.asarray(u, dtype=np.float32)
    vs = np.asarray(v, dtype=np.float32)
    ox, oy = qt.tex[q, 0], qt.tex[q, 1]
    mat, _, _ = qt.materials_at(q, us, vs)
    base = np.zeros(len(q), dtype=np.float32)
    solar = np.zeros(len(q), dtype=np.float32)
    for name, m in MATERIALS.items():
        sel = mat == m.id
        if name in terms:
            base[sel], solar[sel] = terms[name]
    tex = value_noise(us, vs, 1.8, ox + 31, oy)
    out = base + qt.offset[q] + solar * qt.sun[q] * (1 + 0.3 * tex) + 0.25 * value_noise(
        us, vs, 4.0, oy, ox + 17)
    is_board = mat == MATERIALS["board"].id
    if board is not None and np.any(is_board):
        black, _ = _board_squares(us[is_board], vs[is_board], board)
        out[is_board] = air_c + board.heat_k + board.contrast_k * black
    return out.astype(np.float32)


def surface_temperature(scene: Scene, hits: Hits, rays: F32,
                        terms: dict[str, tuple[float, float]], *, air_c: float,
                        board: BoardSpec | None = None) -> F32:
    """True surface temperature (°C) of every ray of a cast, float32 of the cast's shape."""
    out = np.empty(hits.quad.shape, dtype=np.float32)
    sky = hits.quad < 0
    if np.any(sky):
        d = rays[sky]
        up = np.clip(-d[:, 1] / np.linalg.norm(d, axis=1), 0.0, 1.0)
        sky_c = terms.get("sky", (air_c - 30.0, 0.0))[0]
        # near the horizon the sky's apparent temperature approaches the air's
        out[sky] = sky_c + (air_c - sky_c) * np.exp(-up / 0.15)
    hit = ~sky
    out[hit] = point_temperature(scene, hits.quad[hit], hits.u[hit], hits.v[hit], terms,
                                 air_c=air_c, board=board)
    return out


