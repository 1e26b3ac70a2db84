"""``predict(config)``: apply a trained network to captures, plain images or a dataset split.

Inputs (``PredictConfig.inputs``, mixed freely):

- **FLIR captures** (radiometric JPEG/FFF files, or a folder of them, or a paired-layout
  folder): each is read with ``sedift_data.read_capture`` and registered with the rig
  (``sedift_data.registration.register_capture``), so the real other modality is known and
  shown as ground truth. Its weather history (augmented networks) comes from the capture's
  time and position through the weather client, unless a time/position or a history is given.
- **Plain images**: an RGB ``.png``/``.jpg`` (``rgb2thermal``), or a float32 °C ``.tif(f)``
  (``thermal2rgb``); the weather history comes from ``weather_c`` or from
  ``time_utc``/``lat``/``lon`` through the weather client (its store, offline if asked).
- **A dataset folder** (``sedift-data build-dataset`` output): the samples of ``split``, with
  their stored weather histories and ground truth.

Outputs per image ``NAME`` in ``out``: ``NAME.tiff`` float32 in target units (°C, intensity or
counts for thermal, gray levels 0..255 for RGB), ``NAME.png`` (°C thermal: 16-bit centi-kelvin,
round((°C + 273.15) * 100); counts: 16-bit as they are; gray and 8-bit intensity thermal:
8-bit levels, rounded and clipped to 0..255), ``NAME_side.png`` (input, prediction, ground
truth when known), and
one ``predictions.csv`` listing every input with its outputs, L1 (when the truth is known) or the
reason it failed (per-input failures are recorded, the run carries on).
"""

from __future__ import annotations

import dataclasses
import logging
import pathlib
from typing import Any

import numpy as np

from sedift_model.predict.config import PredictConfig, Predicted, PredictResult
from sedift_model.predict.inputs import ResolvedInput, iter_inputs
from sedift_model.predict.outputs import CSV_NAME, atomic_imwrite, resize, side_by_side, write_csv

__all__ = ["predict"]

logger = logging.getLogger(__name__)


def predict(config: PredictConfig) -> PredictResult:
    """Predict the other modality for every input and write the images.

    Args:
        config: Inputs, checkpoint and output folder.

    Returns:
        One :class:`Predicted` per input (failures included), and the CSV listing them.

    Raises:
        CheckpointError: If the checkpoint cannot be loaded.
        InputNotFoundError: If an input path does not exist.
        RigFileError: If the rig cannot be read (FLIR inputs).
        DatasetError, ShardSchemaError: If a dataset input cannot be read.
    """
    import torch

    from sedift_model.checkpoint import load_checkpoint

    device = config.device
    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    net, info = load_checkpoint(config.checkpoint, device=device)
    norm = info.normalisation
    thermal_target = norm.direction == "rgb2thermal"
    augmented = info.arch == "augmented"
    out = config.out
    out.mkdir(parents=True, exist_ok=True)
    items: list[Predicted] = []
    used: set[str] = set()
    for item in iter_inputs(config, norm.direction, augmented):
        if isinstance(item, Predicted):
            logger.warning("%s: %s", item.source, item.failure)
            items.append(item)
            continue
        name = item.name
        k = 1
        while name in used:
            k += 1
            name = f"{item.name}-{k}"
        used.add(name)
        items.append(_predict_one(dataclasses.replace(item, name=name), net=net, norm=norm,
                                  size=info.size, device=device, augmented=augmented,
                                  thermal_target=thermal_target, out=out,
                                  side=config.side_by_side))
    csv_path = write_csv(out / CSV_NAME, items)
    return PredictResult(items=tuple(items), csv_path=csv_path, direction=norm.direction,
                         arch=info.arch)


def _predict_one(item: ResolvedInput, *, net: Any, norm: Any, size: tuple[int, int] | None,
                 device: str, augmented: bool, thermal_target: bool, out: pathlib.Path,
                 side: bool) -> Predicted:
    import torch

    from sedift_model.evaluate.l1 import masked_l1

    full_hw = item.valid.shape
    hw: tuple[int, int] = (int(size[0]), int(size[1])) if size is not None else (
        int(full_hw[0]), int(full_hw[1]))
    x = norm.input_image(item)
    x = resize(x, hw)
    valid = resize(item.valid, hw, mask=True)
    w = None
    if augmented:
        w = torch.from_numpy(norm.weather_vector(item.weather))[None].to(device)
    with torch.inference_mode():
        pred_unit = net(torch.from_numpy(np.ascontiguousarray(x))[None, None].to(device), w)
    pred_unit = norm.output_unit(pred_unit.float().cpu().numpy()[0, 0], valid)
    pred = norm.from_unit(pred_unit)  # °C or gray levels
    l1 = l1_c = None
    truth = None
    if item.has_truth:
        target_unit, mask = norm.target_image(item)
        target_unit = resize(target_unit * mask, hw)
        weight = resize(mask.astype(np.float32), hw)
        mask = weight >= 0.5
        target_unit = np.where(mask, target_unit / np.maximum(weight, 1e-6), np.nan)
        l1 = masked_l1(pred_unit, target_unit, mask)
        # a °C figure only for °C data: intensity / counts are not temperatures
        l1_c = l1 * norm.unit_to_target_scale if thermal_target and (
            norm.thermal_unit == "celsius") else None
        truth = norm.from_unit(np.nan_to_num(target_unit))
        truth = np.where(mask, truth, np.nan)
        valid = mask
    outputs: dict[str, pathlib.Path] = {}
    outputs["tiff"] = atomic_imwrite(out / f"{item.name}.tiff", pred.astype(np.float32))
    png: np.ndarray
    if thermal_target and norm.thermal_unit == "celsius":
        png = np.clip(np.rint((pred.astype(np.float64) + 273.15) * 100.0), 0, 65535)
        png = png.astype(np.uint16)
    elif thermal_target and norm.thermal_unit == "counts":
        png = np.clip(np.rint(pred.astype(np.float64)), 0, 65535).astype(np.uint16)
    else:  # gray levels, or 8-bit display intensity: an 8-bit image, as the data's own
        png = np.clip(np.rint(pred.astype(np.float64)), 0, 255).astype(np.uint8)
    outputs["png"] = atomic_imwrite(out / f"{item.name}.png", png)
    if side:
        outputs["side"] = side_by_side(item, pred, truth, valid, hw, thermal_target, norm,
                                        out / f"{item.name}_side.png", l1)
    return Predicted(name=item.name, source=item.source, kind=item.kind, outputs=outputs,
                     l1=l1, l1_c=l1_c, weather_source=item.weather_source)
