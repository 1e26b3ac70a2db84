"""How samples become network tensors and back: :class:`Normalisation`, saved in checkpoints.

Per sample (``rgb2thermal``; ``thermal2rgb`` swaps the roles):

- **input**: the RGB image converted to gray (ITU-R BT.601: 0.299 R + 0.587 G + 0.114 B),
  scaled to [0, 1], mean-normalised: ``(gray - input_mean) / input_scale`` with ``input_mean``
  the training split's mean gray level and ``input_scale`` 0.225 (ImageNet's standard deviation,
  the range VGG16 weights expect). A thermal input is first mapped from its fixed °C range to
  [0, 1]; its invalid pixels get the mean (0 after normalisation).
- **target**: thermal °C mapped linearly from the fixed ``target_range`` (default -20..60 °C) to
  [-1, 1] and clipped; a gray target maps 0..255 to [-1, 1]. Invalid pixels are 0 and masked.
- **thermal units** (the shards' ``thermal_unit``, schema v2): ``celsius`` as above;
  ``intensity`` (8-bit display images of imported pre-aligned sets) maps 0..255 to [-1, 1];
  ``counts`` (16-bit sensor counts) maps a robust range, the 1st..99th percentile of the
  training samples' valid counts, to [-1, 1]. The same ranges apply to a thermal input
  (``thermal2rgb``). L1 figures are then in that unit; °C figures are refused
  (:attr:`Normalisation.celsius_scale`).
- **mask**: the sample's ``valid`` mask (pixels the thermal camera saw), in both directions.
- **weather**: the 72-hour history, ``(temp_c - weather_mean_c) / weather_std_c`` (training
  split statistics); a missing hour (NaN) becomes 0.
- **per image** (``Normalisation.per_image``): input and target standardised over each
  image's own valid pixels instead, ``(v - mean) / std / PER_IMAGE_SPREAD`` (8-bit AGC thermal,
  whose offset and gain change per frame).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from sedift_data.errors import DatasetError
from sedift_data.serde import from_mapping, to_jsonable

__all__ = [
    "INPUT_SCALE",
    "PER_IMAGE_SPREAD",
    "THERMAL_UNIT_LABELS",
    "Normalisation",
    "compute_normalisation",
    "dataset_thermal_unit",
    "require_weather",
    "rgb_to_gray",
    "standardise",
]

_GRAY_WEIGHTS = np.array([0.299, 0.587, 0.114], dtype=np.float32)
#: ImageNet's per-channel std averaged: the input scale pretrained VGG16 weights expect.
INPUT_SCALE = 0.225
#: °C range mapped to [0, 1] when thermal is the input (``thermal2rgb``).
DEFAULT_THERMAL_INPUT_RANGE = (-20.0, 60.0)
#: How L1 figures in each thermal unit are labelled.
THERMAL_UNIT_LABELS = {"celsius": "°C", "counts": "counts", "intensity": "gray levels"}
#: Gray levels of an 8-bit display thermal image (``intensity``), mapped to [-1, 1].
INTENSITY_RANGE = (0.0, 255.0)
#: Percentiles of the training samples' valid counts mapped to [-1, 1] (``counts``).
COUNTS_PERCENTILES = (1.0, 99.0)


#: Standard deviations mapped to 1 by per-image standardisation (``Normalisation.per_image``).
PER_IMAGE_SPREAD = 3.0


def standardise(values: np.ndarray) -> np.ndarray:
    """``(v - mean) / std / PER_IMAGE_SPREAD`` over the finite values (NaN stays NaN); a flat
    image gives zeros. (H, W) float -> (H, W) float32."""
    v = np.asarray(values, np.float32)
    finite = v[np.isfinite(v)]
    if finite.size == 0:
        return np.zeros_like(v)
    std = float(finite.std())
    mean = float(finite.mean())
    if std < 1e-6:
        return np.where(np.isfinite(v), 0.0, np.nan).astype(np.float32)
    return ((v - mean) / (std * PER_IMAGE_SPREAD)).astype(np.float32)


def rgb_to_gray(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 RGB -> (H, W) float32 gray levels 0..255 (BT.601 weights)."""
    return np.asarray(rgb, dtype=np.float32) @ _GRAY_WEIGHTS


@dataclass(frozen=True, kw_only=True)
class Normalisation:
    """How raw samples become network tensors and back; saved in every checkpoint.

    Attributes:
        direction: ``"rgb2thermal"`` or ``"thermal2rgb"``.
        target_lo, target_hi: Target values mapped to -1 and +1 (°C, or gray levels).
        input_lo, input_hi: Input values mapped to 0 and 1 before mean normalisation (gray
            levels 0..255, or the thermal °C range).
        input_mean: Mean of the [0, 1] input over the training samples.
        input_scale: Divisor after subtracting the mean.
        weather_mean_c, weather_std_c: Statistics of the weather history (°C).
        per_image: Standardise input and target per image instead of the fixed mapping:
            ``(v - image mean) / image std / PER_IMAGE_SPREAD`` over the valid pixels (so +-3
            std map to +-1). For 8-bit AGC thermal, whose offset and gain change from image to
            image and cannot be predicted from the RGB image: the network learns structure,
            not the camera's gain. Outputs map back with the training split's statistics.
        target_mean, target_std: Mean and std of the training targets (target units), used by
            :meth:`from_unit` when ``per_image``.
        thermal_unit: The dataset's thermal unit (``celsius``, ``counts``, ``intensity``);
            checkpoints written before schema v2 load as ``celsius``.
    """

    direction: str
    target_lo: float
    target_hi: float
    input_lo: float
    input_hi: float
    input_mean: float
    input_scale: float = INPUT_SCALE
    weather_mean_c: float = 0.0
    weather_std_c: float = 1.0
    thermal_unit: str = "celsius"
    per_image: bool = False
    target_mean: float = 0.0
    target_std: float = 1.0

    def __post_init__(self) -> None:
        if self.thermal_unit not in THERMAL_UNIT_LABELS:
            raise ValueError(
                f"thermal_unit must be one of {sorted(THERMAL_UNIT_LABELS)}: {self.thermal_unit!r}"
            )
        if self.direction not in ("rgb2thermal", "thermal2rgb"):
            raise ValueError(f"direction must be rgb2thermal or thermal2rgb: {self.direction!r}")
        if not (self.target_hi > self.target_lo and self.input_hi > self.input_lo):
            raise ValueError("ranges must have hi > lo")
        if not (self.input_scale > 0 and self.weather_std_c > 0 and self.target_std > 0):
            raise ValueError("input_scale, weather_std_c and target_std must be > 0")

    # --- arrays (numpy, one image) -----------------------------------------------------------

    def input_image(self, sample: Any) -> np.ndarray:
        """(H, W) float32 network input of a ``sedift_data`` Sample (see module docstring)."""
        unit: np.ndarray
        if self.direction == "rgb2thermal":
            unit = rgb_to_gray(sample.rgb) / 255.0
        else:
            unit = (np.asarray(sample.thermal, np.float32) - self.input_lo) / (
                self.input_hi - self.input_lo
            )
            unit = np.where(np.asarray(sample.valid, bool), np.clip(unit, 0.0, 1.0), np.nan)
        if self.per_image:
            # unit variance, as the fixed mapping gives roughly (VGG16's input range)
            return np.nan_to_num(standardise(unit) * PER_IMAGE_SPREAD, nan=0.0).astype(
                np.float32)
        out = (unit - np.float32(self.input_mean)) / np.float32(self.input_scale)
        return np.nan_to_num(out, nan=0.0).astype(np.float32)

    def input_to_unit(self, network_input: np.ndarray) -> np.ndarray:
        """Inverse of :meth:`input_image`, in [-1, 1]: the input image in the same units as a
        prediction (gray 0..255, or thermal from its input range; per image: standardised
        like a target), clipped; float32."""
        x = np.asarray(network_input, np.float32)
        if self.per_image:
            return np.clip(x / PER_IMAGE_SPREAD, -1.0, 1.0).astype(np.float32)
        unit = x * self.input_scale + self.input_mean
        return (2.0 * np.clip(unit, 0.0, 1.0) - 1.0).astype(np.float32)

    def target_image(self, sample: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(target, mask)``: (H, W) float32 in [-1, 1] (0 where invalid), (H, W) bool."""
        mask = np.asarray(sample.valid, dtype=bool)
        if self.direction == "rgb2thermal":
            values = np.asarray(sample.thermal, dtype=np.float32)
            mask = mask & np.isfinite(values)
        else:
            values = rgb_to_gray(sample.rgb)
        if self.per_image:
            values = np.where(mask, values, np.nan)
            target = np.clip(standardise(values), -1.0, 1.0)
            return np.where(mask, np.nan_to_num(target), 0.0).astype(np.float32), mask
        target = self.to_unit(values)
        return np.where(mask, target, 0.0).astype(np.float32), mask

    def output_unit(self, raw: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
        """The network's raw output as the prediction, both (H, W) float in [-1, 1].

        Fixed mapping: the output as it is. Per image: standardised again over ``valid``
        pixels (:func:`standardise`), as every target was: 8-bit display thermal is stretched
        per frame by the camera's AGC, and a network trained on such targets predicts the
        layout but, being unsure, at a lower contrast (on the real samples about 40 % of the
        targets' spread), which a detector reads as a low-contrast image with few keypoints.
        """
        out = np.asarray(raw, np.float32)
        if not self.per_image:
            return out
        mask = np.ones(out.shape, bool) if valid is None else np.asarray(valid, bool)
        again = standardise(np.where(mask, out, np.nan))
        return np.where(mask, np.clip(np.nan_to_num(again), -1.0, 1.0), out).astype(np.float32)

    def to_unit(self, values: np.ndarray) -> np.ndarray:
        """Target units (°C or gray) -> [-1, 1], clipped."""
        span = self.target_hi - self.target_lo
        unit = 2.0 * (np.asarray(values, np.float32) - self.target_lo) / span - 1.0
        return np.clip(unit, -1.0, 1.0).astype(np.float32)

    def from_unit(self, unit: np.ndarray) -> np.ndarray:
        """Network output in [-1, 1] -> target units (°C or intensity for thermal, gray levels
        for RGB); per image: with the training split's mean and std, and gray levels
        (``intensity`` thermal, RGB gray) clipped to 0..255, the range of the 8-bit images
        they stand for (mean +- 3 std can leave it)."""
        if self.per_image:
            out = (np.asarray(unit, np.float32) * (PER_IMAGE_SPREAD * self.target_std)
                   + self.target_mean).astype(np.float32)
            if self.target_unit_key in ("intensity", "gray"):
                out = np.clip(out, *INTENSITY_RANGE).astype(np.float32)
            return out
        span = self.target_hi - self.target_lo
        return ((np.asarray(unit, np.float32) + 1.0) * 0.5 * span + self.target_lo).astype(
            np.float32
        )

    @property
    def unit_to_target_scale(self) -> float:
        """Multiply an L1 in [-1, 1] units by this to get it in target units (°C, counts or
        gray levels: :attr:`target_unit_label`); per image, the scale of the training split's
        average image."""
        if self.per_image:
            return PER_IMAGE_SPREAD * self.target_std
        return (self.target_hi - self.target_lo) / 2.0

    @property
    def target_unit_label(self) -> str:
        """What target values are in: ``°C``, ``counts`` or ``gray levels``."""
        if self.direction == "rgb2thermal":
            return THERMAL_UNIT_LABELS[self.thermal_unit]
        return "gray levels"

    @property
    def target_unit_key(self) -> str:
        """Short name of the target unit for metric keys: ``c``, ``counts``, ``intensity``
        (thermal targets) or ``gray`` (RGB targets)."""
        if self.direction != "rgb2thermal":
            return "gray"
        return "c" if self.thermal_unit == "celsius" else self.thermal_unit

    @property
    def celsius_scale(self) -> float:
        """Factor from [-1, 1] units to °C, for metrics that are temperatures.

        Raises:
            DatasetError: The thermal data are not temperatures (``intensity``: 8-bit display
                images with AGC; ``counts``: uncalibrated sensor counts), or the target is RGB.
        """
        if self.direction != "rgb2thermal":
            raise DatasetError("a °C metric needs a thermal target (direction rgb2thermal)")
        if self.thermal_unit != "celsius":
            raise DatasetError(
                f"a °C metric needs temperatures, but this dataset's thermal unit is "
                f"{self.thermal_unit!r} ("
                + ("8-bit display images with AGC applied" if self.thermal_unit == "intensity"
                   else "uncalibrated sensor counts")
                + f"); figures are reported in {THERMAL_UNIT_LABELS[self.thermal_unit]} instead "
                "(import 16-bit counts with --counts-to-celsius A,B to get °C)"
            )
        return self.unit_to_target_scale

    def weather_vector(self, weather_c: np.ndarray) -> np.ndarray:
        """(72,) °C -> (72,) float32 normalised, NaN -> 0."""
        out = (np.asarray(weather_c, np.float32) - self.weather_mean_c) / self.weather_std_c
        return np.nan_to_num(out, nan=0.0).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Normalisation:
        """Inverse of :meth:`to_dict` (a checkpoint written before ``thermal_unit`` existed
        reads as ``celsius``).

        Raises:
            ValueError: For unknown keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, data)


def dataset_thermal_unit(dataset: Any) -> str:
    """The thermal unit of a ``sedift_data`` Dataset (its meta column; v1 shards: celsius).

    Raises:
        DatasetError: The shards mix units.
    """
    meta = dataset.meta
    if "thermal_unit" not in meta or len(meta) == 0:
        return "celsius"
    units = sorted({str(u) for u in meta["thermal_unit"]})
    if len(units) != 1:
        raise DatasetError(f"the dataset mixes thermal units {units}; train on one unit")
    return units[0]


def require_weather(dataset: Any, *, path: Any = None) -> None:
    """Refuse a dataset without weather for the augmented network.

    Raises:
        DatasetError: No sample has a weather history (``weather_provider`` empty everywhere,
            as in imported pre-aligned datasets).
    """
    meta = dataset.meta
    if len(meta) and "weather_provider" in meta and not any(str(v) for v in
                                                             meta["weather_provider"]):
        raise DatasetError(
            "the augmented network needs each sample's 72-hour weather history, but this "
            "dataset has none (imported pre-aligned datasets carry no weather); train "
            "--arch regular, or build the dataset with build-dataset and a weather provider",
            path=path,
        )


def _counts_range(dataset: Any, positions: np.ndarray) -> tuple[float, float]:
    values = []
    for i in positions:
        sample = dataset[int(i)]
        valid = np.asarray(sample.valid, bool) & np.isfinite(sample.thermal)
        values.append(np.asarray(sample.thermal, np.float32)[valid][::7])
    finite = np.concatenate(values) if values else np.zeros(0, np.float32)
    if finite.size == 0:
        raise DatasetError("no valid thermal pixel in the training samples")
    lo, hi = (float(v) for v in np.percentile(finite, COUNTS_PERCENTILES))
    return (lo, hi) if hi > lo else (lo, lo + 1.0)


def compute_normalisation(
    dataset: Any,
    *,
    direction: str,
    target_range: tuple[float, float],
    n_samples: int = 256,
    thermal_unit: str | None = None,
    per_image: bool = False,
) -> Normalisation:
    """Estimate the input mean and weather statistics from (a subset of) training samples.

    Args:
        dataset: A ``sedift_data`` Dataset (the training selection).
        direction: ``"rgb2thermal"`` or ``"thermal2rgb"``.
        target_range: Fixed ``(lo, hi)`` of the target (°C for thermal, gray levels for RGB).
        n_samples: Read at most this many samples, evenly spaced.
        thermal_unit: The thermal unit; None = the dataset's (:func:`dataset_thermal_unit`).
            For ``intensity`` and ``counts`` the thermal range (target or input) comes from
            the unit (module docstring), not from ``target_range``.
        per_image: Standardise per image (see :class:`Normalisation`).

    Returns:
        The :class:`Normalisation`.

    Raises:
        DatasetError: If the dataset is empty.
    """
    if len(dataset) == 0:
        raise DatasetError("no training samples to compute the normalisation from")
    t_unit = thermal_unit or dataset_thermal_unit(dataset)
    count = max(1, min(n_samples, len(dataset)))
    positions = np.unique(np.linspace(0, len(dataset) - 1, count).round().astype(int))
    thermal_range: tuple[float, float] | None = None
    if t_unit == "intensity":
        thermal_range = INTENSITY_RANGE
    elif t_unit == "counts":
        thermal_range = _counts_range(dataset, positions)
    target_lo, target_hi = target_range
    if direction == "rgb2thermal":
        input_lo, input_hi = 0.0, 255.0
        if thermal_range is not None:
            target_lo, target_hi = thermal_range
    else:
        input_lo, input_hi = thermal_range or DEFAULT_THERMAL_INPUT_RANGE
    sums = 0.0
    pixels = 0
    weather = []
    target_sum, target_pixels, target_stds = 0.0, 0, []
    for i in positions:
        sample = dataset[int(i)]
        valid = np.asarray(sample.valid, bool) & np.isfinite(sample.thermal)
        gray = rgb_to_gray(sample.rgb)
        if direction == "rgb2thermal":
            unit = gray / 255.0
            target = np.asarray(sample.thermal, np.float64)[valid]
        else:
            unit = np.clip((sample.thermal[valid] - input_lo) / (input_hi - input_lo), 0, 1)
            target = gray[np.asarray(sample.valid, bool)].astype(np.float64)
        sums += float(np.sum(unit, dtype=np.float64))
        pixels += unit.size
        if target.size:
            target_sum += float(target.sum())
            target_pixels += target.size
            target_stds.append(float(target.std()))
        weather.append(np.asarray(sample.weather, np.float64))
    all_weather = np.concatenate(weather)
    finite = all_weather[np.isfinite(all_weather)]
    weather_mean = float(finite.mean()) if finite.size else 0.0
    weather_std = float(finite.std()) if finite.size else 1.0
    return Normalisation(
        direction=direction,
        target_lo=float(target_lo),
        target_hi=float(target_hi),
        input_lo=float(input_lo),
        input_hi=float(input_hi),
        input_mean=sums / pixels if pixels else 0.5,
        weather_mean_c=weather_mean,
        # a floor: a dataset from a single day must not blow the vector up
        weather_std_c=max(weather_std, 1.0),
        thermal_unit=t_unit,
        per_image=per_image,
        target_mean=target_sum / target_pixels if target_pixels else 0.0,
        target_std=max(float(np.mean(target_stds)) if target_stds else 1.0, 1e-3),
    )
