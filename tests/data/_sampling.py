"""Bilinear sampling of an image at sub-pixel positions, for the registration checks."""

from __future__ import annotations

import cv2
import numpy as np


def sample_bilinear(image: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Bilinear samples of a float (H, W) image at (N, 2) positions (x = column, pixel-centre
    convention); NaN outside the image. Returns (N,) float64."""
    mx = xy[:, 0].astype(np.float32).reshape(1, -1)
    my = xy[:, 1].astype(np.float32).reshape(1, -1)
    out = cv2.remap(
        image.astype(np.float32),
        mx,
        my,
        cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=np.nan,
    )
    return out.reshape(-1).astype(np.float64)
