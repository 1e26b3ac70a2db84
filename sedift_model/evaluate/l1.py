"""The paper's per-pixel L1 table: mean absolute error per category, masked by the valid mask.

Units: the network's, where both images are scaled to [-1, 1] (the paper's table), and, for a
thermal target, also degrees Celsius. Each image contributes the mean of |prediction - truth|
over its valid pixels; a category's figure is the mean over its images (each image weighs the
same, whatever its valid area), and "all" is the mean over every image of the split.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.serde import field_options, from_mapping, to_jsonable

__all__ = ["CATEGORIES", "CATEGORY_TITLES", "L1Accumulator", "L1Table", "masked_l1"]

#: Dataset categories in the paper's column order, then "all".
CATEGORIES: tuple[str, ...] = ("object", "urban", "nature", "all")
#: Column titles of the paper's table (urban scenes are its "Buildings").
CATEGORY_TITLES: dict[str, str] = {
    "object": "Objects",
    "urban": "Buildings",
    "nature": "Nature",
    "all": "All",
}
_NAN_AS_NULL = field_options(nan_as_null=True)  # a category without images: null in JSON


def masked_l1(
    prediction: npt.ArrayLike, truth: npt.ArrayLike, valid: npt.ArrayLike | None = None
) -> float:
    """Mean absolute difference over the valid pixels.

    Args:
        prediction: (H, W) or (H, W, C) floats.
        truth: Same shape as ``prediction``; NaN pixels count as invalid.
        valid: Optional (H, W) bool mask (True = use the pixel).

    Returns:
        The mean, or NaN when no pixel is valid.

    Raises:
        ValueError: If the shapes differ.
    """
    p = np.asarray(prediction, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if p.shape != t.shape:
        raise ValueError(f"prediction {p.shape} and truth {t.shape} differ in shape")
    ok = np.isfinite(p) & np.isfinite(t)
    if valid is not None:
        v = np.asarray(valid, dtype=bool)
        if v.shape != p.shape[:2]:
            raise ValueError(f"valid {v.shape} does not match the images {p.shape}")
        ok &= v if p.ndim == 2 else v[..., None]
    if not ok.any():
        return float("nan")
    return float(np.abs(p - t)[ok].mean())


@dataclass(frozen=True, kw_only=True)
class L1Table:
    """L1 per category.

    Attributes:
        l1: category -> mean L1 in [-1, 1] units (NaN when the category has no image).
        l1_c: category -> mean L1 in °C, or None when the target is not thermal.
        n_images: category -> number of images.
    """

    l1: dict[str, float] = field(metadata=_NAN_AS_NULL)
    l1_c: dict[str, float] | None = field(metadata=_NAN_AS_NULL)
    n_images: dict[str, int]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (NaN as None)."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> L1Table:
        """Inverse of :meth:`to_dict`.

        A table without ``l1_c`` reads as one without °C figures.

        Raises:
            ValueError: For unknown or missing keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, {"l1_c": None, **d})


@dataclass
class L1Accumulator:
    """Collects per-image L1 values and averages them per category.

    Args:
        thermal: Whether the target is thermal (°C figures are then required per image).
    """

    thermal: bool
    _norm: dict[str, list[float]] = field(default_factory=dict)
    _celsius: dict[str, list[float]] = field(default_factory=dict)

    def add(self, category: str, *, l1: float, l1_c: float | None = None) -> None:
        """Record one image.

        Args:
            category: ``"object"``, ``"urban"`` or ``"nature"`` (others are kept as given).
            l1: The image's L1 in [-1, 1] units (NaN: no valid pixel, ignored).
            l1_c: The image's L1 in °C (thermal targets).

        Raises:
            ValueError: If a thermal target gets no °C figure or ``category`` is "all".
        """
        if category == "all":
            raise ValueError("'all' is computed, not a sample category")
        if self.thermal and l1_c is None:
            raise ValueError("a thermal target needs l1_c (°C) for every image")
        if not np.isfinite(l1):
            return
        self._norm.setdefault(category, []).append(float(l1))
        if self.thermal and l1_c is not None:
            self._celsius.setdefault(category, []).append(float(l1_c))

    def table(self) -> L1Table:
        """The table: one entry per category of ``CATEGORIES`` (plus any other seen)."""
        cats = [c for c in CATEGORIES if c != "all"]
        cats += sorted(set(self._norm) - set(cats))

        def means(values: dict[str, list[float]]) -> dict[str, float]:
            out = {c: float(np.mean(values[c])) if values.get(c) else float("nan") for c in cats}
            pooled = [v for c in cats for v in values.get(c, [])]
            out["all"] = float(np.mean(pooled)) if pooled else float("nan")
            return out

        n = {c: len(self._norm.get(c, [])) for c in cats}
        n["all"] = sum(n.values())
        return L1Table(
            l1=means(self._norm),
            l1_c=means(self._celsius) if self.thermal else None,
            n_images=n,
        )
