"""``evaluate(config)``: the paper's evaluation of one checkpoint on one dataset split.

For every image of the split: the network's prediction (computed at the size the network was
trained at, evaluated on a grid of at least 240x320, :func:`evaluation_size`), its L1 against
the real target (masked by ``valid``), and, per detector, the matches against the real target
of the prediction and of three baselines: the input image itself ("no prediction", the direct
intermodal match), the input inverted ("inverted gray": white-hot thermal often looks like a
negative of the gray image) and the real target lightly blurred (the "ceiling": what a
near-perfect prediction gets). Matches are pooled over the split into one ROC per detector and
method. See ``docs/evaluation.md`` for the precise definitions.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.errors import DatasetError
from sedift_data.serde import from_mapping, to_jsonable
from sedift_model.evaluate.items import EvalItem, evaluate_items
from sedift_model.evaluate.matching import MatchingConfig
from sedift_model.evaluate.report import EvaluationReport, write_report_json
from sedift_model.evaluate.tables import TABLES_NAME, write_tables_md

__all__ = ["EvaluationConfig", "evaluate", "evaluation_size"]

logger = logging.getLogger(__name__)

#: Smallest evaluation grid by default: at 120x160 a 5 px radius covers so much of the image
#: that wrong matches land "correct" by chance.
MIN_EVAL_HW = (240, 320)


@dataclass(frozen=True, kw_only=True)
class EvaluationConfig:
    """Options of ``sedift evaluate``.

    Attributes:
        checkpoint: ``RUN/best.pt`` (or any checkpoint written by ``sedift train``).
        data: Dataset folder (``sedift-data build-dataset`` output).
        out: Report folder (report.json, tables.md, roc_*.png, examples.png); None = no files.
        split: Split to evaluate.
        matching: The feature-matching protocol options.
        baseline: Also match the baselines against the target: the input image directly ("no
            prediction"), the input inverted ("inverted") and the target blurred ("ceiling").
        ceiling_sigma_px: Gaussian sigma (pixels of the evaluation grid) of the ceiling's blur.
        size: ``(H, W)`` grid to evaluate on; None = :func:`evaluation_size` (the training size,
            enlarged to at least 240 rows, never beyond the stored grid).
        stretch: Map each image to 8 bits by its own 1st..99th percentile over valid pixels
            before detection (True), or linearly from [-1, 1] (False).
        n_examples: Example triptychs in examples.png (0 = none).
        max_images: Evaluate at most this many images (evenly spaced), None = all.
        batch_size: Images per forward pass.
        device: ``"cpu"``, ``"cuda"``, ``"cuda:N"`` or ``"auto"``.
        label: Row title in the tables; None = from the checkpoint ("Augmented, L1").
    """

    checkpoint: Path
    data: Path
    out: Path | None = None
    split: str = "test"
    matching: MatchingConfig = field(default_factory=MatchingConfig)
    baseline: bool = True
    ceiling_sigma_px: float = 1.0
    size: tuple[int, int] | None = None
    stretch: bool = True
    n_examples: int = 4
    max_images: int | None = None
    batch_size: int = 8
    device: str = "cpu"
    label: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "checkpoint", Path(self.checkpoint))
        object.__setattr__(self, "data", Path(self.data))
        if self.out is not None:
            object.__setattr__(self, "out", Path(self.out))
        if not self.split:
            raise ValueError("split must name a split, e.g. 'test'")
        if self.n_examples < 0:
            raise ValueError(f"n_examples must be >= 0, got {self.n_examples}")
        if self.max_images is not None and self.max_images < 1:
            raise ValueError(f"max_images must be >= 1 or None, got {self.max_images}")
        if self.batch_size < 1:
            raise ValueError(f"batch_size must be >= 1, got {self.batch_size}")
        if not self.ceiling_sigma_px > 0:
            raise ValueError(f"ceiling_sigma_px must be > 0, got {self.ceiling_sigma_px}")
        if self.size is not None:
            size = tuple(int(v) for v in self.size)
            if len(size) != 2 or min(size) < 1:
                raise ValueError(f"size must be (H, W) with positive values, got {self.size}")
            object.__setattr__(self, "size", size)
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ValueError(f"device must be auto, cpu, cuda or cuda:N, got {self.device!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe dict (round trip with :meth:`from_dict`)."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> EvaluationConfig:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: For unknown keys, wrongly typed or invalid values.
        """
        return from_mapping(cls, d)


def evaluation_size(train_hw: tuple[int, int] | None, stored_hw: tuple[int, int],
                    *, min_hw: tuple[int, int] = MIN_EVAL_HW) -> tuple[int, int]:
    """The default evaluation grid: the training size, scaled up (aspect kept) to at least
    ``min_hw[0]`` rows, but never beyond the stored grid.

    >>> evaluation_size((120, 160), (480, 640))
    (240, 320)
    >>> evaluation_size((240, 320), (480, 640)), evaluation_size(None, (480, 640))
    ((240, 320), (480, 640))
    >>> evaluation_size((96, 128), (200, 260))
    (200, 260)
    """
    if train_hw is None:
        return stored_hw
    h, w = train_hw
    if h < min_hw[0]:
        h, w = min_hw[0], round(w * min_hw[0] / h)
    if h > stored_hw[0] or w > stored_hw[1]:
        return stored_hw
    return h, w


def _label(arch: str, loss: str) -> str:
    return f"{arch.capitalize()}, {'L1+cGAN' if loss == 'l1+cgan' else 'L1'}"


def _resolve_device(name: str) -> str:
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return name


def evaluate(config: EvaluationConfig, *, progress: bool | None = None) -> EvaluationReport:
    """Evaluate a checkpoint on a dataset split the way the paper does.

    Args:
        config: What to evaluate and where to write the report.
        progress: A tqdm bar over the images on stderr: None = only when stderr is a
            terminal, True = always, False = never (:mod:`sedift_data.progress`).

    Returns:
        The report; when ``config.out`` is set, report.json, tables.md, roc_<feature>.png and
        examples.png are written there (``report.files`` lists them).

    Raises:
        CheckpointError: If the checkpoint cannot be loaded.
        InputNotFoundError, ShardSchemaError: If the dataset cannot be opened.
        DatasetError: If the split holds no image.
    """
    import torch

    from sedift_data import open_dataset
    from sedift_model.checkpoint import load_checkpoint
    from sedift_model.data import SediftDataset, dataset_thermal_unit, require_weather
    from sedift_model.evaluate.plots import Example, plot_examples, plot_roc

    start = time.perf_counter()
    device = _resolve_device(config.device)
    net, info = load_checkpoint(config.checkpoint, device=device)
    norm = info.normalisation
    thermal_target = norm.direction == "rgb2thermal"
    full = open_dataset(config.data)
    try:
        ds = full.select(split=config.split)
    except ValueError as err:  # an unknown split name
        raise DatasetError(str(err), path=config.data) from err
    if len(ds) == 0:
        splits = sorted({str(s) for s in full.meta["split"]})
        raise DatasetError(
            f"split {config.split!r} holds no image (splits here: {', '.join(splits)})",
            path=config.data,
        )
    positions = np.arange(len(ds))
    if config.max_images is not None and config.max_images < len(ds):
        positions = np.unique(np.linspace(0, len(ds) - 1, config.max_images).round().astype(int))
    eval_hw = config.size or evaluation_size(info.size, (int(ds.height), int(ds.width)))
    tds = SediftDataset(ds, norm, size=info.size, augment=False, cache=False)
    eds = tds if tuple(eval_hw) == tuple(info.size or (ds.height, ds.width)) else SediftDataset(
        ds, norm, size=eval_hw, augment=False, cache=False)
    ids = [str(v) for v in ds.meta["image_id"]] if "image_id" in ds.meta else None
    n_ex = min(config.n_examples, len(positions))
    example_pos = set(
        int(positions[k]) for k in np.linspace(0, len(positions) - 1, n_ex).round().astype(int)
    ) if n_ex else set()
    examples: list[Example] = []
    augmented = info.arch == "augmented"
    if augmented:
        require_weather(ds, path=config.data)
    if thermal_target and dataset_thermal_unit(ds) != norm.thermal_unit:
        raise DatasetError(
            f"the network was trained on thermal in {norm.thermal_unit} but this dataset holds "
            f"{dataset_thermal_unit(ds)}; evaluate on data of the training unit",
            path=config.data,
        )
    # L1 in the target's unit: °C for celsius shards, gray levels / counts otherwise (the
    # report labels it by the unit; a °C figure of intensity data would be invented)
    scale_c = norm.unit_to_target_scale if thermal_target else None

    def items() -> Any:
        from tqdm import tqdm

        from sedift_data import tqdm_disable

        bar = tqdm(total=len(positions), desc="evaluate", unit="img",
                   disable=tqdm_disable(progress))
        try:
            for b in range(0, len(positions), config.batch_size):
                chunk = [int(i) for i in positions[b : b + config.batch_size]]
                batch = [tds[i] for i in chunk]
                x = torch.stack([s["input"] for s in batch]).to(device)
                w = torch.stack([s["weather"] for s in batch]).to(device) if augmented else None
                with torch.inference_mode():
                    pred = net(x, w).float().cpu().numpy()[:, 0]
                for k, i in enumerate(chunk):
                    raw = norm.output_unit(pred[k], batch[k]["mask"][0].numpy() > 0.5)
                    s = eds[i] if eds is not tds else batch[k]
                    index = int(s["index"])
                    yield EvalItem(
                        image_id=ids[index] if ids else str(index),
                        category=str(s["category"]),
                        input_unit=norm.input_to_unit(s["input"][0].numpy()),
                        prediction=_to_grid(raw, eval_hw),
                        target=s["target"][0].numpy(),
                        valid=s["mask"][0].numpy() > 0.5,
                        unit_to_c=scale_c,
                        index=index,
                    )
                    bar.update(1)
        finally:
            bar.close()

    def keep_example(item: EvalItem, l1: float) -> None:
        if item.index in example_pos:
            examples.append(
                _example(item, l1, norm=norm, sample=ds[item.index], thermal=thermal_target)
            )

    res = evaluate_items(
        items(),
        matching=config.matching,
        thermal_target=thermal_target,
        baseline=config.baseline,
        ceiling_sigma_px=config.ceiling_sigma_px,
        stretch=config.stretch,
        on_item=keep_example,
    )
    loss = info.config.loss if info.config is not None else "l1"
    report = EvaluationReport(
        label=config.label or _label(info.arch, loss),
        arch=info.arch,
        loss="L1+cGAN" if loss == "l1+cgan" else "L1",
        direction=norm.direction,
        checkpoint=str(config.checkpoint),
        data=str(config.data),
        split=config.split,
        n_images=len(positions),
        l1=res.l1,
        matching=res.matching,
        config={**config.to_dict(), "train_size": list(info.size) if info.size else None,
                "size": list(eval_hw), "epoch": info.epoch, "thermal_unit": norm.thermal_unit},
    )
    if config.out is not None:
        out = config.out
        out.mkdir(parents=True, exist_ok=True)
        files: dict[str, str] = {"report": "report.json", "tables": TABLES_NAME}
        for f, per in report.matching.items():
            if all(r.unavailable for r in per.values()):
                continue
            name = f"roc_{f}.png"
            plot_roc(per, out / name, title=f"{f.upper()}, {report.label}, {norm.direction}")
            files[f"roc_{f}"] = name
        if examples:
            plot_examples(examples, out / "examples.png",
                          title=f"{report.label}, {norm.direction}: input, prediction, truth")
            files["examples"] = "examples.png"
        report = dataclasses.replace(report, files=files,
                                     elapsed_s=round(time.perf_counter() - start, 3))
        write_tables_md([report], out / TABLES_NAME)
        write_report_json(report, out)
    else:
        report = dataclasses.replace(report, elapsed_s=round(time.perf_counter() - start, 3))
    return report


def _to_grid(image: npt.NDArray[np.floating[Any]], size_hw: tuple[int, int]
             ) -> npt.NDArray[np.floating[Any]]:
    """A prediction (H, W) resized to the evaluation grid (bilinear; unchanged if equal)."""
    import cv2

    if image.shape == tuple(size_hw):
        return image
    return np.asarray(cv2.resize(image, (size_hw[1], size_hw[0]),
                                 interpolation=cv2.INTER_LINEAR), np.float32)


def _example(item: EvalItem, l1: float, *, norm: Any, sample: Any, thermal: bool) -> Any:
    import cv2

    from sedift_model.evaluate.plots import Example

    h, w = item.prediction.shape
    if thermal:
        rgb = np.asarray(sample.rgb)
        input_image = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        prediction = norm.from_unit(item.prediction)
        truth = norm.from_unit(item.target)
    else:
        # thermal input shown in °C, the gray prediction and truth in [0, 1]
        lo, hi = norm.input_lo, norm.input_hi
        input_image = np.where(item.valid, (item.input_unit + 1.0) / 2.0 * (hi - lo) + lo, np.nan)
        prediction = (item.prediction + 1.0) / 2.0
        truth = (item.target + 1.0) / 2.0
    l1_text = "\u2013" if not math.isfinite(l1) else f"{l1:.3f}"
    return Example(
        title=f"{item.image_id} ({item.category})\nL1 {l1_text}",
        input_image=input_image,
        prediction=prediction,
        truth=truth,
        thermal_target=thermal,
        valid=item.valid,
        unit_label=norm.target_unit_label,
    )

