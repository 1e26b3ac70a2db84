"""Frozen configuration dataclasses of the model package (style.md section 6).

A config *builds* modules; modules never read a config. Every config round-trips through
``to_dict``/``from_dict`` (JSON-safe values), and the resolved training config is saved with
every run (``RUN/config.json``) and inside every checkpoint.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from sedift_data.serde import from_mapping, to_jsonable
from sedift_model.choices import ARCHS, HEADS, Arch, Head
from sedift_model.normalisation import Normalisation, compute_normalisation

__all__ = [
    "DEFAULT_TARGET_RANGE",
    "THERMAL_RANGE_BY_UNIT",
    "NetworkConfig",
    "TrainConfig",
]

Direction = Literal["rgb2thermal", "thermal2rgb"]
LossName = Literal["l1", "l1+cgan"]
NormaliseMode = Literal["auto", "fixed", "per-image"]
Monitor = Literal["l1", "sift"]

#: Fixed target ranges mapped to [-1, 1]: thermal in °C, gray in 8-bit levels. Fixed (not
#: fitted), so that a prediction converts back to °C the same way for every dataset.
DEFAULT_TARGET_RANGE: dict[str, tuple[float, float]] = {
    "rgb2thermal": (-20.0, 60.0),
    "thermal2rgb": (0.0, 255.0),
}
#: The thermal range per recorded unit (shards' ``thermal_unit``): °C, or the 0..255 display
#: intensity of 8-bit (AGC) thermal images from pre-aligned datasets.
THERMAL_RANGE_BY_UNIT: dict[str, tuple[float, float]] = {
    "celsius": (-20.0, 60.0),
    "intensity": (0.0, 255.0),
}

#: Fields that define the model or the data it sees; ``--resume`` refuses to change them.
RESUME_FIXED_FIELDS = (
    "direction",
    "arch",
    "loss",
    "width",
    "dropout",
    "skip_dropout",
    "head",
    "size",
    "target_range",
    "normalise",
    "seed",
)


@dataclass(frozen=True, kw_only=True)
class NetworkConfig:
    """What builds a :class:`sedift_model.network.SediftUNet`.

    Attributes:
        arch: ``"regular"`` or ``"augmented"`` (72-hour temperature history fused in).
        width: Channel multiplier (1.0 = the paper's network).
        dropout: Dropout on the coding and after each decoder stage.
        skip_dropout: Dropout on the skip connections.
        negative_slope: Leaky ReLU slope.
        head: ``"direct"`` (the paper's 1x1 conv and tanh) or ``"affine"`` (a smooth gain and
            offset applied to the input image: the prediction keeps the input's edges).
    """

    arch: Arch = "regular"
    width: float = 1.0
    dropout: float = 0.1
    skip_dropout: float = 0.5
    negative_slope: float = 0.2
    head: Head = "direct"

    def __post_init__(self) -> None:
        if self.head not in HEADS:
            raise ValueError(f"head must be 'direct' or 'affine', got {self.head!r}")
        if self.arch not in ARCHS:
            raise ValueError(f"arch must be 'regular' or 'augmented', got {self.arch!r}")
        if not (self.width > 0 and math.isfinite(self.width)):
            raise ValueError(f"width must be > 0, got {self.width}")
        for name in ("dropout", "skip_dropout"):
            rate = getattr(self, name)
            if not 0.0 <= rate < 1.0:
                raise ValueError(f"{name} must be in [0, 1), got {rate}")

    def build(self) -> Any:
        """Build the network (an ``nn.Module``; imports torch)."""
        from sedift_model.network import build_network

        return build_network(
            self.arch,
            width=self.width,
            dropout=self.dropout,
            skip_dropout=self.skip_dropout,
            negative_slope=self.negative_slope,
            head=self.head,
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> NetworkConfig:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: For unknown keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, data)


@dataclass(frozen=True, kw_only=True)
class TrainConfig:
    """Everything ``sedift train`` needs; saved as ``RUN/config.json``.

    Attributes:
        data: Dataset folder written by ``sedift-data build-dataset``.
        out: Run folder (metrics.csv, config.json, loss_curve.png, best.pt, last.pt).
        direction: ``"rgb2thermal"`` (predict °C from the gray RGB image) or
            ``"thermal2rgb"`` (predict the gray image from the thermal one).
        arch, width, dropout, skip_dropout, head: The network (see :class:`NetworkConfig`).
        loss: ``"l1"`` (beta = 0) or ``"l1+cgan"`` (adds the PatchGAN, weight ``beta``).
        alpha: Weight of the masked L1 term (paper: 100).
        beta: Weight of the cGAN term when ``loss="l1+cgan"`` (paper: 1).
        gamma: Weight of the masked gradient L1 term (:func:`sedift_model.losses.
            masked_gradient_l1`), which rewards sharp edges. Default 0, the paper's loss: at
            the training budget of a few hundred pairs (3,000 steps) it matched as well as
            gamma 100 on SIFT and better on ORB, on real frames of a seen scene and on unseen
            synthetic scenes (docs/model.md); 100 doubled the keypoints per image at short
            budgets, without more correct matches.
        disc_channels: Width of the discriminator's first conv (pix2pix: 64).
        normalise: ``"fixed"`` (the paper's: input mean-normalised over the training split,
            target mapped linearly from ``target_range``), ``"per-image"`` (input and target
            standardised per image, :class:`sedift_model.data.Normalisation`), or ``"auto"``:
            per image for 8-bit display (``intensity``) thermal, fixed for °C.
        monitor: What picks ``best.pt`` and drives early stopping: ``"l1"`` (the lowest
            validation L1, the paper's) or ``"sift"`` (the most correct SIFT matches of the
            validation predictions against their targets, the evaluation's protocol; ties go
            to the lower L1): a blurred prediction can have the lowest L1 and the fewest
            keypoints.
        epochs: Maximum number of epochs (paper: 200).
        patience: Stop when the monitored value has not improved for this many epochs (paper:
            10, on the validation L1); with ``monitor="sift"`` a new lowest validation L1 also
            counts as progress. 0 never stops early.
        patience_steps: The patience is never shorter than this many optimiser steps
            (:meth:`patience_epochs`): on a small training split an epoch is a handful of
            steps, and ten of them are too few to judge a network that starts learning after
            a few hundred (measured on the real samples: docs/model.md). 0 = epochs only.
        batch_size: Samples per optimiser step (per process under DDP).
        lr: Adam learning rate for the generator and the discriminator; None = the paper's
            1e-4 at width 1.0, ``min(1e-3, 1e-4 / width)`` for narrower networks (which learn
            far too slowly at 1e-4; measured on the tiny synthetic dataset).
        weight_decay: L2 regularisation coefficient (Adam's coupled weight decay).
        size: ``(H, W)`` to down-scale samples to (e.g. (96, 128) for CPU runs); None = as
            stored (480x640).
        target_range: ``(lo, hi)`` of the target mapped linearly to [-1, 1] (°C or intensity
            for thermal, gray levels for RGB); None = from the dataset's thermal unit
            (:meth:`target_range_for`: -20..60 °C, 0..255 intensity, 0..255 gray).
        augment: Random joint rotation/shift/scale/flip of training samples.
        workers: DataLoader worker processes (0 = load in the training process).
        threads: Torch CPU threads for this process (``torch.set_num_threads``); 0 keeps
            torch's default (all cores). On a busy machine 1 can be many times faster.
        cache: Keep decoded, down-scaled samples in memory (True/False); None = only when
            they fit in 512 MiB.
        device: ``"auto"`` (CUDA if available), ``"cpu"``, ``"cuda"`` or ``"cuda:N"``.
        amp: Mixed precision (float16 autocast + gradient scaling); CUDA only.
        seed: Seeds weights, shuffling, augmentation and dropout (deterministic on CPU).
        vgg16: Local torchvision-format VGG16 state dict for the encoder (``--vgg-weights``;
            a narrower network takes each layer's leading filters, :mod:`sedift_model.vgg`).
        resume: Continue the run in ``out`` from ``out/last.pt``.
        val_split: Split used for validation and early stopping.
        norm_samples: Training samples read to estimate the input mean and weather stats.
    """

    data: Path
    out: Path
    direction: Direction = "rgb2thermal"
    arch: Arch = "regular"
    loss: LossName = "l1"
    alpha: float = 100.0
    beta: float = 1.0
    gamma: float = 0.0
    disc_channels: int = 64
    normalise: NormaliseMode = "auto"
    monitor: Monitor = "sift"
    epochs: int = 200
    patience: int = 10
    patience_steps: int = 1000
    batch_size: int = 4
    lr: float | None = None
    weight_decay: float = 1e-5
    width: float = 1.0
    dropout: float = 0.1
    skip_dropout: float = 0.5
    head: Head = "direct"
    size: tuple[int, int] | None = None
    target_range: tuple[float, float] | None = None
    augment: bool = True
    workers: int = 0
    threads: int = 0
    cache: bool | None = None
    device: str = "auto"
    amp: bool = False
    seed: int = 0
    vgg16: Path | None = None
    resume: bool = False
    val_split: str = "val"
    norm_samples: int = field(default=256)

    def __post_init__(self) -> None:
        object.__setattr__(self, "data", Path(self.data))
        object.__setattr__(self, "out", Path(self.out))
        if self.vgg16 is not None:
            object.__setattr__(self, "vgg16", Path(self.vgg16))
        if self.size is not None:
            object.__setattr__(self, "size", tuple(int(v) for v in self.size))
        if self.direction not in DEFAULT_TARGET_RANGE:
            raise ValueError(
                f"direction must be 'rgb2thermal' or 'thermal2rgb', got {self.direction!r}"
            )
        if self.lr is None:
            width = self.width if self.width > 0 else 1.0
            object.__setattr__(self, "lr", min(1e-3, 1e-4 / min(width, 1.0)))
        if self.target_range is not None:
            object.__setattr__(self, "target_range", tuple(float(v) for v in self.target_range))
        self._validate()

    def _validate(self) -> None:
        if self.loss not in ("l1", "l1+cgan"):
            raise ValueError(f"loss must be 'l1' or 'l1+cgan', got {self.loss!r}")
        self.network_config()  # validates arch, width, dropout rates
        for name in ("epochs", "batch_size"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("patience", "patience_steps", "workers", "threads", "norm_samples"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.monitor not in ("l1", "sift"):
            raise ValueError(f"monitor must be 'l1' or 'sift', got {self.monitor!r}")
        if self.normalise not in ("auto", "fixed", "per-image"):
            raise ValueError(
                f"normalise must be auto, fixed or per-image, got {self.normalise!r}")
        if self.disc_channels < 1:
            raise ValueError(f"disc_channels must be >= 1, got {self.disc_channels}")
        for name in ("lr", "weight_decay", "alpha", "beta", "gamma"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a finite number >= 0, got {value}")
        if self.size is not None and (len(self.size) != 2 or min(self.size) < 1):
            raise ValueError(f"size must be (H, W) with positive values, got {self.size}")
        if self.target_range is not None:
            if len(self.target_range) != 2:
                raise ValueError(f"target_range must be (lo, hi), got {self.target_range}")
            lo, hi = self.target_range
            if not (math.isfinite(lo) and math.isfinite(hi) and hi > lo):
                raise ValueError(f"target_range must be (lo, hi) with hi > lo, got {(lo, hi)}")
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ValueError(f"device must be auto, cpu, cuda or cuda:N, got {self.device!r}")
        if self.vgg16 is not None and self.width > 1.0:
            raise ValueError(f"vgg16 weights need a width <= 1, got {self.width}")
        if not self.val_split:
            raise ValueError("val_split must name a split, e.g. 'val'")

    def target_range_for(self, thermal_unit: str = "celsius") -> tuple[float, float]:
        """The target range this run uses on a dataset whose thermal unit is ``thermal_unit``.

        ``target_range`` when set; else -20..60 °C or 0..255 intensity for a thermal target
        (``rgb2thermal``), 0..255 gray levels for ``thermal2rgb``. (For ``counts`` the range
        comes from the data: :func:`sedift_model.normalisation.compute_normalisation` takes the
        training samples' 1st..99th percentile; the °C default is returned, unused.)
        """
        if self.target_range is not None:
            return (float(self.target_range[0]), float(self.target_range[1]))
        if self.direction == "thermal2rgb":
            return DEFAULT_TARGET_RANGE["thermal2rgb"]
        return THERMAL_RANGE_BY_UNIT.get(thermal_unit, THERMAL_RANGE_BY_UNIT["celsius"])

    def patience_epochs(self, steps_per_epoch: int) -> int:
        """Epochs without progress after which the run stops, for an epoch of
        ``steps_per_epoch`` optimiser steps: ``patience``, or more when ``patience_steps``
        asks for more, ``ceil(patience_steps / steps_per_epoch)``; 0 when ``patience`` is 0
        (never stop early).

        >>> cfg = TrainConfig(data="d", out="o", patience=10, patience_steps=1000)
        >>> cfg.patience_epochs(250), cfg.patience_epochs(63), cfg.patience_epochs(8)
        (10, 16, 125)
        """
        if self.patience == 0:
            return 0
        steps = max(int(steps_per_epoch), 1)
        return max(self.patience, -(-self.patience_steps // steps))

    def per_image_for(self, thermal_unit: str = "celsius") -> bool:
        """Whether this run standardises per image on a dataset of ``thermal_unit``."""
        if self.normalise == "auto":
            return thermal_unit == "intensity"
        return self.normalise == "per-image"

    def fit_normalisation(self, train_view: Any, thermal_unit: str) -> Normalisation:
        """The :class:`~sedift_model.normalisation.Normalisation` this run fits on its
        training samples (``train_view``, a ``sedift_data`` Dataset) of ``thermal_unit``: the
        target range and per-image rule of this config, ``norm_samples`` samples read."""
        return compute_normalisation(
            train_view,
            direction=self.direction,
            target_range=self.target_range_for(thermal_unit),
            n_samples=self.norm_samples,
            thermal_unit=thermal_unit,
            per_image=self.per_image_for(thermal_unit),
        )

    def network_config(self) -> NetworkConfig:
        """The :class:`NetworkConfig` this run trains."""
        return NetworkConfig(
            arch=self.arch, width=self.width, dropout=self.dropout,
            skip_dropout=self.skip_dropout, head=self.head,
        )

    @property
    def uses_gan(self) -> bool:
        """True when the cGAN term (and so the discriminator) is part of the loss."""
        return self.loss == "l1+cgan"

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (paths as strings, tuples as lists)."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> TrainConfig:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: For unknown keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, data)

    def replace(self, **changes: Any) -> TrainConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
