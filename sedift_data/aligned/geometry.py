"""Bring a pre-aligned pair onto the output grid: homography, border crop, resize policy.

Order of operations, per pair:

1. ``rgb_from_thermal`` (optional, 3x3, thermal pixel xy -> RGB pixel xy): the thermal image
   (bilinear), its raw values (nearest) and its valid mask (nearest) are warped into the RGB
   image's frame; thermal pixels no thermal pixel maps to are not valid.
2. The two images must now share a size; otherwise the pair is rejected (``size-mismatch``)
   unless ``on_size_mismatch="resize"``, which takes each image to the grid on its own.
3. ``crop_border_px`` pixels are cut from every edge of both images.
4. Each image goes to the grid ``size_hw`` by the policy ``resize``:

   * ``fit``: scaled by ``min(H/h, W/w)`` (whole image kept), centred, padded; padding is
     not valid (and black in ``rgb``);
   * ``crop``: scaled by ``max(H/h, W/w)`` (grid filled), centred crop;
   * ``stretch``: scaled to exactly ``(H, W)`` (aspect not kept).

   The scaled size is ``round(h * s) x round(w * s)``; the offsets of the centring are
   ``(H - h') // 2`` and ``(W - w') // 2`` (negative for crop). Images are resampled with
   ``cv2.INTER_AREA`` when shrinking, ``cv2.INTER_LINEAR`` when enlarging, and copied when the
   size does not change (the identity: pixels equal to the file's); ``raw`` uses
   ``cv2.INTER_NEAREST``; a thermal pixel is valid when its whole footprint was valid.
"""

from __future__ import annotations

import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt

from sedift_data.defaults import OUT_HW
from sedift_data.serde import to_jsonable

__all__ = [
    "RESIZE_POLICIES",
    "Geometry",
    "GeometryResult",
    "SizeMismatch",
    "apply_geometry",
    "read_homography",
]

RESIZE_POLICIES = ("fit", "crop", "stretch")
ResizePolicy = Literal["fit", "crop", "stretch"]


class SizeMismatch(ValueError):
    """The two images of a pair differ in size and no rule says how to reconcile them."""


@dataclass(frozen=True, kw_only=True)
class Geometry:
    """How pairs go onto the output grid (see the module docstring).

    Attributes:
        size_hw: Output (H, W) in pixels.
        resize: ``fit``, ``crop`` or ``stretch``.
        crop_border_px: Pixels cut from every edge of both images before resizing.
        rgb_from_thermal: Optional 3x3 homography (row-major nested tuples), thermal xy -> RGB xy,
            in the files' pixel coordinates.
        on_size_mismatch: ``reject`` or ``resize`` (each image to the grid on its own).
    """

    size_hw: tuple[int, int] = OUT_HW
    resize: ResizePolicy = "fit"
    crop_border_px: int = 0
    rgb_from_thermal: tuple[tuple[float, float, float], ...] | None = None
    on_size_mismatch: Literal["reject", "resize"] = "reject"

    def __post_init__(self) -> None:
        if len(self.size_hw) != 2 or min(self.size_hw) < 1:
            raise ValueError(f"size_hw must be (H, W) >= 1, got {self.size_hw}")
        object.__setattr__(self, "size_hw", (int(self.size_hw[0]), int(self.size_hw[1])))
        if self.resize not in RESIZE_POLICIES:
            raise ValueError(f"resize must be one of {RESIZE_POLICIES}, got {self.resize!r}")
        if int(self.crop_border_px) < 0:
            raise ValueError(f"crop_border_px must be >= 0, got {self.crop_border_px}")
        object.__setattr__(self, "crop_border_px", int(self.crop_border_px))
        if self.on_size_mismatch not in ("reject", "resize"):
            raise ValueError(f"on_size_mismatch must be reject or resize: {self.on_size_mismatch}")
        if self.rgb_from_thermal is not None:
            h = np.asarray(self.rgb_from_thermal, dtype=np.float64)
            if h.shape != (3, 3) or not np.all(np.isfinite(h)) or abs(np.linalg.det(h)) < 1e-12:
                raise ValueError("rgb_from_thermal must be an invertible, finite 3x3 matrix")
            object.__setattr__(
                self, "rgb_from_thermal", tuple(tuple(float(v) for v in row) for row in h)
            )

    def to_dict(self) -> dict[str, object]:
        """JSON-ready dict (recorded in the manifest and the shards' ``registration`` attr)."""
        return to_jsonable(self)


@dataclass(frozen=True, kw_only=True)
class GeometryResult:
    """A pair on the output grid.

    Attributes:
        rgb: uint8 (H, W, 3).
        thermal: float32 (H, W), NaN where not valid.
        raw: uint16 (H, W), 0 where not valid.
        valid: bool (H, W).
        applied: What was done, e.g. ``homography+crop_border(4)+fit 1024x1280->480x600``.
    """

    rgb: npt.NDArray[np.uint8]
    thermal: npt.NDArray[np.float32]
    raw: npt.NDArray[np.uint16]
    valid: npt.NDArray[np.bool_]
    applied: str


def read_homography(path: str | os.PathLike[str]) -> tuple[tuple[float, float, float], ...]:
    """Read a 3x3 thermal -> RGB homography: a JSON list of rows, a JSON object with
    ``rgb_from_thermal`` (or ``homography``), or whitespace-separated text (``numpy.loadtxt``).

    Raises:
        InputNotFoundError: The file does not exist.
        DatasetError: It does not hold a 3x3 matrix.
    """
    import json

    from sedift_data.errors import DatasetError, InputNotFoundError

    p = Path(path)
    if not p.is_file():
        raise InputNotFoundError("homography file not found", path=p)
    text = p.read_text(encoding="utf-8")
    try:
        data = json.loads(text)
        if isinstance(data, dict):
            data = data.get("rgb_from_thermal", data.get("homography"))
        h = np.asarray(data, dtype=np.float64)
    except (ValueError, TypeError):
        try:
            h = np.loadtxt(io.StringIO(text), dtype=np.float64)
        except ValueError as err:
            raise DatasetError(f"not a 3x3 matrix ({err})", path=p) from None
    if h.shape != (3, 3):
        raise DatasetError(f"expected a 3x3 matrix, got shape {h.shape}", path=p)
    return tuple((float(r[0]), float(r[1]), float(r[2])) for r in h)


def _interp(src_hw: tuple[int, int], dst_hw: tuple[int, int]) -> int:
    import cv2

    return cv2.INTER_AREA if dst_hw[0] * dst_hw[1] < src_hw[0] * src_hw[1] else cv2.INTER_LINEAR


def _scaled_size(hw: tuple[int, int], size_hw: tuple[int, int], policy: str) -> tuple[int, int]:
    h, w = hw
    big_h, big_w = size_hw
    if policy == "stretch":
        return big_h, big_w
    s = min(big_h / h, big_w / w) if policy == "fit" else max(big_h / h, big_w / w)
    return max(1, round(h * s)), max(1, round(w * s))


def _resize(image: np.ndarray, hw: tuple[int, int], interp: int) -> np.ndarray:
    import cv2

    if image.shape[:2] == hw:
        return image.copy()
    out = cv2.resize(image, (hw[1], hw[0]), interpolation=interp)
    return out.reshape((*hw, *image.shape[2:]))


def _place(image: np.ndarray, size_hw: tuple[int, int], fill: float | int) -> np.ndarray:
    """Centre ``image`` on a grid of ``size_hw`` (pad with ``fill`` or crop)."""
    big_h, big_w = size_hw
    h, w = image.shape[:2]
    out = np.full((big_h, big_w, *image.shape[2:]), fill, dtype=image.dtype)
    top, left = (big_h - h) // 2, (big_w - w) // 2
    ys, xs = max(0, -top), max(0, -left)
    yd, xd = max(0, top), max(0, left)
    hh, ww = min(h - ys, big_h - yd), min(w - xs, big_w - xd)
    out[yd : yd + hh, xd : xd + ww] = image[ys : ys + hh, xs : xs + ww]
    return out


def _to_grid(
    image: np.ndarray, geometry: Geometry, *, nearest: bool = False, fill: float | int = 0
) -> np.ndarray:
    import cv2

    hw = _scaled_size(image.shape[:2], geometry.size_hw, geometry.resize)
    interp = cv2.INTER_NEAREST if nearest else _interp(image.shape[:2], hw)
    return _place(_resize(image, hw, interp), geometry.size_hw, fill)


def _crop(image: np.ndarray, px: int) -> np.ndarray:
    return image[px : image.shape[0] - px, px : image.shape[1] - px] if px else image


def apply_geometry(
    rgb: npt.NDArray[np.uint8],
    thermal: npt.NDArray[np.float32],
    raw: npt.NDArray[np.uint16],
    geometry: Geometry,
) -> GeometryResult:
    """Put one pair on the output grid (see the module docstring).

    Args:
        rgb: uint8 (h, w, 3) RGB, in its file's frame.
        thermal: float32 (h_t, w_t) thermal values (any unit).
        raw: uint16 (h_t, w_t) the file's integer values.
        geometry: The options.

    Returns:
        A :class:`GeometryResult`.

    Raises:
        SizeMismatch: The sizes differ after the homography and ``on_size_mismatch`` is
            ``reject``; or the border crop leaves nothing.
    """
    import cv2

    steps = []
    valid: np.ndarray = np.ones(thermal.shape, np.uint8)
    thermal_a: np.ndarray = thermal
    raw_a: np.ndarray = raw
    rgb_a: np.ndarray = rgb
    if geometry.rgb_from_thermal is not None:
        h = np.asarray(geometry.rgb_from_thermal, np.float64)
        dsize = (rgb.shape[1], rgb.shape[0])
        thermal_a = cv2.warpPerspective(thermal, h, dsize, flags=cv2.INTER_LINEAR,
                                        borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        raw_a = cv2.warpPerspective(raw, h, dsize, flags=cv2.INTER_NEAREST,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        valid = cv2.warpPerspective(valid, h, dsize, flags=cv2.INTER_NEAREST,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        steps.append("homography")
    rgb_hw, th_hw = rgb_a.shape[:2], thermal_a.shape[:2]
    if rgb_hw != th_hw:
        if geometry.on_size_mismatch == "reject":
            raise SizeMismatch(
                f"RGB is {rgb_hw[1]}x{rgb_hw[0]} (WxH) but thermal is {th_hw[1]}x{th_hw[0]}; "
                "give --on-size-mismatch resize (each image to the grid) or --homography"
            )
        steps.append(f"size-mismatch-resized(thermal {th_hw[0]}x{th_hw[1]})")
    px = int(geometry.crop_border_px)
    if px:
        if min(*rgb_hw, *th_hw) <= 2 * px:
            raise SizeMismatch(f"--crop-border {px} leaves nothing of a {rgb_hw} / {th_hw} pair")
        rgb_a, thermal_a, raw_a, valid = (_crop(a, px) for a in (rgb_a, thermal_a, raw_a, valid))
        steps.append(f"crop_border({px})")
    src_hw = rgb_a.shape[:2]
    thermal_a = np.where(valid > 0, thermal_a, 0).astype(np.float32)
    rgb_out = _to_grid(rgb_a, geometry)
    rgb_seen = _to_grid(np.ones(rgb_a.shape[:2], np.float32), geometry, nearest=True)
    th_out = _to_grid(thermal_a, geometry)
    raw_out = _to_grid(raw_a, geometry, nearest=True)
    th_seen = _to_grid(valid.astype(np.float32), geometry)
    valid_out = (th_seen >= 1.0 - 1e-6) & (rgb_seen > 0)
    if not valid.all():
        # a resampled value next to an invalid pixel mixes in its 0: keep only whole footprints
        valid_out &= _to_grid(valid, geometry, nearest=True) > 0
    th_out = np.where(valid_out, th_out, np.nan).astype(np.float32)
    raw_out = np.where(valid_out, raw_out, 0).astype(np.uint16)
    if src_hw == geometry.size_hw and rgb_a.shape[:2] == thermal_a.shape[:2]:
        steps.append("identity")
    else:
        steps.append(f"{geometry.resize} {src_hw[0]}x{src_hw[1]}->{geometry.size_hw[0]}x"
                     f"{geometry.size_hw[1]}")
    return GeometryResult(rgb=np.ascontiguousarray(rgb_out, dtype=np.uint8), thermal=th_out,
                          raw=raw_out, valid=valid_out, applied="+".join(steps))
