"""A pinhole camera with OpenCV distortion: intrinsics ``K``, ``dist`` and the image size.

Conventions (design.md section 4; the rig's module docstring says more): OpenCV's pixel-centre
convention (integer coordinates are pixel centres, the image spans ``[-0.5, w - 0.5]``), so
scaling an image of width ``w`` to ``w'`` (``s = w'/w``) maps ``x -> s * (x + 0.5) - 0.5``;
distortion is ``(k1, k2, p1, p2, k3)`` on normalised coordinates. Re-exported by
:mod:`sedift_data.rig`, which pairs two cameras into a rig.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.serde import field_options, from_mapping, to_jsonable

__all__ = ["Array", "Camera", "frozen_array"]

Array = npt.NDArray[np.float64]


def frozen_array(a: npt.ArrayLike, shape: tuple[int, ...], what: str) -> Array:
    """A read-only float64 copy of ``a`` with ``shape`` (reshaped when the size fits).

    Raises:
        ValueError: Wrong size or a non-finite value (``what`` names the quantity).
    """
    arr = np.array(a, dtype=np.float64)
    if arr.size == math.prod(shape):
        arr = arr.reshape(shape)
    if arr.shape != shape:
        raise ValueError(f"{what} must have shape {shape}, got {np.shape(a)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, kw_only=True, eq=False)
class Camera:
    """A pinhole camera with OpenCV distortion, for images of one size.

    Attributes:
        K: (3, 3) float64 intrinsics ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`` in pixels
            (pixel-centre convention: integer coordinates are pixel centres).
        dist: (5,) float64 distortion ``k1, k2, p1, p2, k3``.
        size_wh: image size ``(width, height)`` in pixels that ``K`` belongs to.
    """

    K: Array
    dist: Array = field(default_factory=lambda: np.zeros(5), metadata=field_options(required=True))
    size_wh: tuple[int, int] = field(metadata=field_options(key="size"))

    def __post_init__(self) -> None:
        K = frozen_array(self.K, (3, 3), "K")
        dist = np.array(self.dist, dtype=np.float64).ravel()
        if dist.size == 4:  # (k1, k2, p1, p2) without k3
            dist = np.append(dist, 0.0)
        dist = frozen_array(dist, (5,), "dist (k1, k2, p1, p2, k3)")
        if not (K[0, 0] > 0 and K[1, 1] > 0):
            raise ValueError(f"focal lengths must be > 0, got fx={K[0, 0]}, fy={K[1, 1]}")
        if not np.allclose(K[2], [0.0, 0.0, 1.0]) or K[1, 0] != 0.0:
            raise ValueError(
                f"K must be upper triangular with last row [0, 0, 1], got {K.tolist()}"
            )
        if len(self.size_wh) != 2:
            raise ValueError(f"size_wh must be (width, height), got {self.size_wh}")
        w, h = (int(v) for v in self.size_wh)
        if w <= 0 or h <= 0 or (w, h) != tuple(self.size_wh):
            raise ValueError(f"size_wh must be two positive integers, got {self.size_wh}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "dist", dist)
        object.__setattr__(self, "size_wh", (w, h))

    # -- convenience -----------------------------------------------------------------------
    @property
    def fx(self) -> float:
        """Focal length along x, pixels."""
        return float(self.K[0, 0])

    @property
    def fy(self) -> float:
        """Focal length along y, pixels."""
        return float(self.K[1, 1])

    @property
    def cx(self) -> float:
        """Principal point x, pixels (pixel-centre convention)."""
        return float(self.K[0, 2])

    @property
    def cy(self) -> float:
        """Principal point y, pixels (pixel-centre convention)."""
        return float(self.K[1, 2])

    @property
    def fov_deg(self) -> tuple[float, float]:
        """Horizontal and vertical field of view in degrees (pinhole, ignoring distortion)."""
        w, h = self.size_wh
        fov_x = math.degrees(
            math.atan((self.cx + 0.5) / self.fx) + math.atan((w - 0.5 - self.cx) / self.fx)
        )
        fov_y = math.degrees(
            math.atan((self.cy + 0.5) / self.fy) + math.atan((h - 0.5 - self.cy) / self.fy)
        )
        return fov_x, fov_y

    @classmethod
    def from_fov(
        cls,
        size_wh: tuple[int, int],
        fov_deg: float,
        *,
        axis: Literal["x", "y", "long", "short"] = "long",
        dist: npt.ArrayLike | None = None,
    ) -> Camera:
        """A centred camera with square pixels from a field of view.

        Args:
            size_wh: image ``(width, height)``.
            fov_deg: full field of view in degrees across ``axis``.
            axis: which image side ``fov_deg`` spans (``long`` = the longer side).
            dist: optional distortion (5,); zeros by default.

        Raises:
            ValueError: If the field of view is not in (0, 180).
        """
        if not 0.0 < fov_deg < 180.0:
            raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg}")
        w, h = size_wh
        side = {"x": w, "y": h, "long": max(w, h), "short": min(w, h)}[axis]
        f = (side / 2.0) / math.tan(math.radians(fov_deg) / 2.0)
        K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])
        dist_arr = np.zeros(5) if dist is None else np.asarray(dist, dtype=np.float64)
        return cls(K=K, dist=dist_arr, size_wh=(w, h))

    # -- geometry --------------------------------------------------------------------------
    def scaled(self, size_wh: tuple[int, int]) -> Camera:
        """The same camera for the image resized to ``size_wh`` (aspect may change).

        With ``sx = w'/w`` and ``sy = h'/h``, pixel coordinates map as
        ``x' = sx * (x + 0.5) - 0.5`` (pixel-centre convention), so
        ``K' = [[sx, 0, (sx - 1)/2], [0, sy, (sy - 1)/2], [0, 0, 1]] @ K``; distortion acts on
        normalised coordinates and is unchanged.
        """
        w, h = self.size_wh
        sx, sy = size_wh[0] / w, size_wh[1] / h
        S = np.array([[sx, 0.0, (sx - 1.0) / 2.0], [0.0, sy, (sy - 1.0) / 2.0], [0.0, 0.0, 1.0]])
        return Camera(K=S @ self.K, dist=self.dist, size_wh=(int(size_wh[0]), int(size_wh[1])))

    def rotated(self, quarter_turns: int) -> tuple[Camera, Array]:
        """The camera of the image rotated like ``np.rot90(image, quarter_turns)``.

        Returns:
            ``(camera, Q)``: the rotated camera and the (3, 3) rotation of its frame,
            ``X_new = Q @ X_old`` (a rotation about the optical axis).
        """
        cam, Q = self, np.eye(3)
        for _ in range(quarter_turns % 4):
            w, _h = cam.size_wh
            fx, fy, cx, cy, skew = cam.fx, cam.fy, cam.cx, cam.cy, float(cam.K[0, 1])
            if skew != 0.0:
                raise ValueError("rotating a camera with skew is not supported")
            # np.rot90 (counter-clockwise): new (x, y) = (y, w - 1 - x); frame X' = Y, Y' = -X
            K = np.array([[fy, 0.0, cy], [0.0, fx, w - 1 - cx], [0.0, 0.0, 1.0]])
            k1, k2, p1, p2, k3 = cam.dist
            cam = Camera(K=K, dist=np.array([k1, k2, -p2, p1, k3]), size_wh=(cam.size_wh[1], w))
            Q = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]) @ Q
        return cam, Q

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready ``{"K": 3x3, "dist": [5], "size": [w, h]}``."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Camera:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: On an unknown or missing key, or a bad shape/value
                (:class:`~sedift_data.serde.MappingError` names the key).
        """
        return from_mapping(cls, d)
