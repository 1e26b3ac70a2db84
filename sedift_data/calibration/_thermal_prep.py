"""Pre-processing that makes a board detectable: 8 bit, high-pass, stretch, inversion, upsampling.

Heated boards seen by a 160x120 microbolometer are blurry, low in contrast, sit on a background
with strong gradients, and come in either polarity (black squares warmer or colder). The
detectors are tried on a sequence of variants; each variant carries the scale it was resampled
by so that points map back to the input image (pixel-centre convention:
``x = (x' + 0.5) / s - 0.5``).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Variant", "to_gray_u8", "variants"]


@dataclass(frozen=True)
class Variant:
    """One pre-processed image: ``name``, (H', W') uint8 ``image``, resampling ``scale``."""

    name: str
    image: npt.NDArray[np.uint8]
    scale: float = 1.0

    def to_input_xy(self, xy: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Map (N, 2) points of this variant back to the input image."""
        if self.scale == 1.0:
            return xy
        return np.asarray((xy + 0.5) / self.scale - 0.5, dtype=np.float64)


def _stretch(
    img: npt.NDArray[np.floating], lo_pct: float = 0.5, hi_pct: float = 99.5
) -> npt.NDArray[np.uint8]:
    finite = img[np.isfinite(img)]
    if finite.size == 0:
        return np.zeros(img.shape, np.uint8)
    lo, hi = np.percentile(finite, [lo_pct, hi_pct])
    if not hi > lo:
        hi = lo + 1.0
    out = (np.nan_to_num(img, nan=float(lo)) - lo) * (255.0 / (hi - lo))
    return np.clip(out, 0, 255).astype(np.uint8)


def to_gray_u8(image: npt.NDArray[np.generic]) -> npt.NDArray[np.uint8]:
    """Any image (uint8/uint16/float, gray or RGB) -> (H, W) uint8 for detection.

    uint8 images are kept as they are (so 8-bit inputs give exactly OpenCV's sample results);
    uint16 counts and float temperatures are contrast-stretched (0.5-99.5 percentiles).
    """
    import cv2

    img = np.asarray(image)
    if img.ndim == 3:
        if img.shape[2] == 1:
            img = img[:, :, 0]
        else:
            img = cv2.cvtColor(np.ascontiguousarray(img[:, :, :3]), cv2.COLOR_RGB2GRAY)
    if img.ndim != 2:
        raise ValueError(f"expected an (H, W) or (H, W, C) image, got shape {img.shape}")
    if img.dtype == np.uint8:
        return np.ascontiguousarray(img)
    return _stretch(img.astype(np.float32))


def _highpass(gray: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    """Remove the slowly varying background (sigma = 1/16 of the image), then stretch."""
    import cv2

    f = gray.astype(np.float32)
    sigma = max(gray.shape) / 16.0
    return _stretch(f - cv2.GaussianBlur(f, (0, 0), sigma), 1.0, 99.0)


def variants(
    image: npt.NDArray[np.generic], *, thermal: bool, min_side_px: int = 400
) -> Iterator[Variant]:
    """The pre-processed images to try, best first.

    Args:
        image: the input image (any dtype, gray or RGB).
        thermal: thermal images get the whole sequence (plain, inverted, high-pass, inverted
            high-pass, upsampled); visible images get plain and stretched.
        min_side_px: images whose short side is below this are also tried upsampled.

    Yields:
        :class:`Variant` objects (lazily, so a found board stops the work).
    """
    import cv2

    gray = to_gray_u8(image)
    yield Variant("plain", gray)
    if not thermal:
        yield Variant("stretch", _stretch(gray.astype(np.float32)))
        return
    yield Variant("inverted", 255 - gray)
    hp = _highpass(gray)
    yield Variant("highpass", hp)
    yield Variant("highpass-inverted", 255 - hp)
    if min(gray.shape) < min_side_px:
        scale = float(2 ** int(np.ceil(np.log2(min_side_px / min(gray.shape)))))
        up = cv2.resize(gray, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        yield Variant(f"upsampled-x{scale:g}", up, scale)
        yield Variant(f"highpass-upsampled-x{scale:g}", _highpass(up), scale)
