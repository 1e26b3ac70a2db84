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

Outputs per image ``NAME`` in ``out``: ``NAME.tiff`` float32 in target units (°C for thermal,
gray levels 0..255 for RGB), ``NAME.png`` 16-bit (thermal: centi-kelvin, round((°C + 273.15) *
100); gray: gray * 257), ``NAME_side.png`` (input, prediction, ground truth when known), and one
``predictions.csv`` listing every input with its outputs, L1 (when the truth is known) or the
reason it failed (per-input failures are recorded, the run carries on).
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as dt
import io
import logging
import pathlib
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.atomic import atomic_path, atomic_write_text
from sedift_data.errors import InputNotFoundError, RigFileError, SediftError

__all__ = ["PredictConfig", "PredictResult", "Predicted", "predict"]

logger = logging.getLogger(__name__)

_PLAIN_RGB = {".png", ".jpg", ".jpeg", ".bmp"}
_PLAIN_THERMAL = {".tif", ".tiff"}
_FLIR = {".jpg", ".jpeg", ".fff"}
CSV_NAME = "predictions.csv"


@dataclass(frozen=True, kw_only=True)
class PredictConfig:
    """Options of ``sedift predict``.

    Attributes:
        checkpoint: ``RUN/best.pt``.
        inputs: Files and folders (see the module docstring).
        out: Output folder.
        split: Split of a dataset input.
        rig: Rig file or name for FLIR captures (default: the nominal ``flir-one-pro``).
        time_utc: Capture time for plain images (and to override captures'), aware.
        lat: Latitude for the weather lookup, signed degrees.
        lon: Longitude, signed degrees.
        weather_c: An explicit 72-hour history (°C, oldest first) for every input.
        weather: ``sedift_data.weather.WeatherConfig`` for time/position lookups (None: the
            default config, which may go online unless ``offline`` is set in it).
        max_images: At most this many images per dataset input.
        side_by_side: Write ``NAME_side.png``.
        device: ``"cpu"``, ``"cuda"``, ``"cuda:N"`` or ``"auto"``.
    """

    checkpoint: pathlib.Path
    inputs: tuple[pathlib.Path, ...]
    out: pathlib.Path
    split: str = "test"
    rig: str | None = None
    time_utc: dt.datetime | None = None
    lat: float | None = None
    lon: float | None = None
    weather_c: tuple[float, ...] | None = None
    weather: Any = None
    max_images: int | None = None
    side_by_side: bool = True
    device: str = "cpu"

    def __post_init__(self) -> None:
        object.__setattr__(self, "checkpoint", pathlib.Path(self.checkpoint))
        object.__setattr__(self, "out", pathlib.Path(self.out))
        object.__setattr__(self, "inputs", tuple(pathlib.Path(p) for p in self.inputs))
        if not self.inputs:
            raise ValueError("give at least one input")
        if self.time_utc is not None and self.time_utc.utcoffset() is None:
            raise ValueError("time_utc must be timezone-aware (e.g. 2024-06-01T12:00Z)")
        if (self.lat is None) != (self.lon is None):
            raise ValueError("give both lat and lon, or neither")
        if self.lat is not None and not -90 <= self.lat <= 90:
            raise ValueError(f"lat must be in [-90, 90], got {self.lat}")
        if self.lon is not None and not -180 <= self.lon <= 180:
            raise ValueError(f"lon must be in [-180, 180], got {self.lon}")
        if self.weather_c is not None:
            w = tuple(float(v) for v in self.weather_c)
            if len(w) != 72:
                raise ValueError(f"weather_c needs 72 hourly values, got {len(w)}")
            object.__setattr__(self, "weather_c", w)
        if self.max_images is not None and self.max_images < 1:
            raise ValueError(f"max_images must be >= 1, got {self.max_images}")
        if not (self.device in ("auto", "cpu", "cuda") or self.device.startswith("cuda:")):
            raise ValueError(f"device must be auto, cpu, cuda or cuda:N, got {self.device!r}")


@dataclass(frozen=True, kw_only=True)
class Predicted:
    """One input's outcome.

    Attributes:
        name: Output base name.
        source: The input (file, or ``dataset/split#index``).
        kind: ``"capture"``, ``"image"`` or ``"dataset"``.
        outputs: Output kind (``tiff``, ``png``, ``side``) -> path.
        l1: L1 against the ground truth in [-1, 1] units, when known.
        l1_c: The same in °C (thermal target), when known.
        weather_source: Where the history came from (``given``, ``time/position``,
            ``capture``, ``dataset``, ``unused``).
        failure: Why this input produced nothing, or None.
    """

    name: str
    source: str
    kind: str
    outputs: dict[str, pathlib.Path] = field(default_factory=dict)
    l1: float | None = None
    l1_c: float | None = None
    weather_source: str = "unused"
    failure: str | None = None

    @property
    def ok(self) -> bool:
        """True when the prediction was written."""
        return self.failure is None


@dataclass(frozen=True, kw_only=True)
class PredictResult:
    """All outcomes, in input order, plus the CSV listing them."""

    items: tuple[Predicted, ...]
    csv_path: pathlib.Path
    direction: str
    arch: str

    @property
    def n_ok(self) -> int:
        """Inputs predicted."""
        return sum(1 for i in self.items if i.ok)


@dataclass(frozen=True, kw_only=True)
class _Input:
    """A normalisable sample (duck-types ``sedift_data.Sample`` for ``Normalisation``)."""

    name: str
    source: str
    kind: str
    rgb: npt.NDArray[np.uint8] | None
    thermal: npt.NDArray[np.float32] | None
    valid: npt.NDArray[np.bool_]
    weather: npt.NDArray[np.float32] | None
    weather_source: str
    has_truth: bool


class _Failed(Exception):
    """A per-input failure (recorded, never escapes :func:`predict`)."""


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "image"


def _is_dataset(path: pathlib.Path) -> bool:
    return path.is_dir() and (
        (path / "manifest.json").is_file() or any(path.glob("*/*.h5"))
    )


def _weather_for(
    cfg: PredictConfig,
    client: Any,
    time_utc: dt.datetime | None,
    position: tuple[float, float] | None,
    *,
    needed: bool,
    own: str,
) -> tuple[npt.NDArray[np.float32] | None, str]:
    if not needed:
        return None, "unused"
    if cfg.weather_c is not None:
        return np.asarray(cfg.weather_c, np.float32), "given"
    t = cfg.time_utc or time_utc
    pos = (cfg.lat, cfg.lon) if cfg.lat is not None else position
    if t is None or pos is None:
        raise _Failed(
            "the augmented network needs a 72-hour weather history: give --weather-csv, or "
            "--time with --lat/--lon (the input has "
            f"{'no time' if t is None else 'no position'})"
        )
    try:
        history = client().history(t.astimezone(dt.UTC), float(pos[0]), float(pos[1]))
    except SediftError as err:
        raise _Failed(f"weather history unavailable: {err}") from err
    source = "time/position" if (cfg.time_utc or cfg.lat is not None) else own
    return np.asarray(history.temp_c, np.float32), source


def _iter_inputs(
    cfg: PredictConfig, direction: str, augmented: bool
) -> Iterator[_Input | Predicted]:
    """Every input as an :class:`_Input`, or a failed :class:`Predicted`."""
    from sedift_data.capture import find_captures

    clients: list[Any] = []

    def client() -> Any:
        if not clients:
            from sedift_data.weather import WeatherClient, WeatherConfig

            clients.append(WeatherClient(cfg.weather or WeatherConfig()))
        return clients[0]

    rigs: list[Any] = []

    def rig() -> Any:
        if not rigs:
            from sedift_data.rig import read_rig

            rigs.append(read_rig(cfg.rig or "flir-one-pro"))
        return rigs[0]

    for path in cfg.inputs:
        if not path.exists():
            raise InputNotFoundError("no such input file or folder", path=path)
        if _is_dataset(path):
            yield from _dataset_inputs(cfg, path)
        elif path.is_dir():
            candidates = find_captures(path)
            if not candidates:
                yield Predicted(name=_safe_name(path.name), source=str(path), kind="capture",
                                failure="no capture (FLIR file or paired layout) in the folder")
            for cand in candidates:
                yield _capture_input(cfg, cand.path, cand.name, direction, augmented, client,
                                     rig)
        else:
            suffix = path.suffix.lower()
            if suffix in _FLIR:
                yield _capture_input(cfg, path, path.stem, direction, augmented, client, rig,
                                     plain_fallback=suffix != ".fff")
            else:
                yield _plain_input(cfg, path, direction, augmented, client)
    for c in clients:
        c.close()


def _capture_input(cfg: PredictConfig, path: pathlib.Path, name: str, direction: str,
                   augmented: bool, client: Any, rig: Any, *,
                   plain_fallback: bool = False) -> _Input | Predicted:
    from sedift_data.capture import read_capture
    from sedift_data.errors import FlirFormatError
    from sedift_data.registration import register_capture

    try:
        capture = read_capture(path)
    except FlirFormatError as err:
        if plain_fallback:  # a JPEG without FLIR records: a plain RGB image
            logger.debug("%s is no FLIR file (%s); reading it as a plain image", path, err)
            return _plain_input(cfg, path, direction, augmented, client)
        return Predicted(name=_safe_name(name), source=str(path), kind="capture",
                         failure=str(err))
    except SediftError as err:
        return Predicted(name=_safe_name(name), source=str(path), kind="capture",
                         failure=str(err))
    try:
        pair = register_capture(capture, rig())
        position = (capture.position.lat, capture.position.lon) if capture.position else None
        weather, source = _weather_for(cfg, client, capture.time_utc, position,
                                       needed=augmented, own="capture")
    except (SediftError, _Failed) as err:
        if isinstance(err, RigFileError):  # the rig is wrong for every input: stop
            raise
        return Predicted(name=_safe_name(name), source=str(path), kind="capture",
                         failure=str(err))
    return _Input(name=_safe_name(name), source=str(path), kind="capture", rgb=pair.rgb,
                  thermal=pair.thermal, valid=pair.valid, weather=weather,
                  weather_source=source, has_truth=True)


def _plain_input(cfg: PredictConfig, path: pathlib.Path, direction: str, augmented: bool,
                 client: Any) -> _Input | Predicted:
    import cv2

    name = _safe_name(path.stem)
    suffix = path.suffix.lower()
    try:
        if direction == "rgb2thermal":
            if suffix not in _PLAIN_RGB:
                kinds = ", ".join(sorted(_PLAIN_RGB))
                raise _Failed(f"an rgb2thermal network takes an RGB image ({kinds}), got {suffix}")
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise _Failed("not a readable image")
            rgb = np.ascontiguousarray(bgr[..., ::-1])
            h, w = rgb.shape[:2]
            thermal = None
        else:
            if suffix not in _PLAIN_THERMAL:
                raise _Failed(f"a thermal2rgb network takes a float32 °C TIFF, got {suffix}")
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None or img.ndim != 2 or img.dtype != np.float32:
                raise _Failed("expected a single-channel float32 TIFF of °C")
            thermal = img
            rgb = None
            h, w = img.shape
        weather, source = _weather_for(cfg, client, None, None, needed=augmented, own="given")
    except _Failed as err:
        return Predicted(name=name, source=str(path), kind="image", failure=str(err))
    valid = np.ones((h, w), bool) if thermal is None else np.isfinite(thermal)
    return _Input(name=name, source=str(path), kind="image", rgb=rgb, thermal=thermal,
                  valid=valid, weather=weather, weather_source=source, has_truth=False)


def _dataset_inputs(cfg: PredictConfig, path: pathlib.Path) -> Iterator[_Input]:
    from sedift_data import open_dataset
    from sedift_data.errors import DatasetError

    try:
        ds = open_dataset(path).select(split=cfg.split)
    except ValueError as err:
        raise DatasetError(str(err), path=path) from err
    positions = np.arange(len(ds))
    if cfg.max_images is not None and cfg.max_images < len(ds):
        positions = np.unique(np.linspace(0, len(ds) - 1, cfg.max_images).round().astype(int))
    for i in positions:
        s = ds[int(i)]
        image_id = str(s.meta.get("image_id", f"{cfg.split}-{int(i):05d}"))
        weather = np.asarray(cfg.weather_c, np.float32) if cfg.weather_c else s.weather
        yield _Input(name=_safe_name(image_id), source=f"{path}/{cfg.split}#{int(i)}",
                     kind="dataset", rgb=s.rgb, thermal=s.thermal, valid=s.valid,
                     weather=weather, weather_source="given" if cfg.weather_c else "dataset",
                     has_truth=True)


def _resize(a: npt.NDArray[Any], hw: tuple[int, int], *, mask: bool = False) -> npt.NDArray[Any]:
    import cv2

    if a.shape[:2] == hw:
        return a
    if mask:
        return cv2.resize(a.astype(np.float32), hw[::-1], interpolation=cv2.INTER_AREA) >= 0.5
    interp = cv2.INTER_AREA if hw[0] <= a.shape[0] else cv2.INTER_LINEAR
    return cv2.resize(a, hw[::-1], interpolation=interp)


def _atomic_imwrite(path: pathlib.Path, image: npt.NDArray[Any]) -> pathlib.Path:
    import cv2

    with atomic_path(path, suffix=path.suffix) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"OpenCV could not write {path}")
    return path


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
    for item in _iter_inputs(config, norm.direction, augmented):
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
    csv_path = _write_csv(out / CSV_NAME, items)
    return PredictResult(items=tuple(items), csv_path=csv_path, direction=norm.direction,
                         arch=info.arch)


def _predict_one(item: _Input, *, net: Any, norm: Any, size: tuple[int, int] | None,
                 device: str, augmented: bool, thermal_target: bool, out: pathlib.Path,
                 side: bool) -> Predicted:
    import torch

    from sedift_model.evaluate.l1 import masked_l1

    full_hw = item.valid.shape
    hw = tuple(size) if size is not None else full_hw
    x = norm.input_image(item)
    x = _resize(x, hw)  # type: ignore[arg-type]
    valid = _resize(item.valid, hw, mask=True)  # type: ignore[arg-type]
    w = None
    if augmented:
        w = torch.from_numpy(norm.weather_vector(item.weather))[None].to(device)
    with torch.inference_mode():
        pred_unit = net(torch.from_numpy(np.ascontiguousarray(x))[None, None].to(device), w)
    pred_unit = pred_unit.float().cpu().numpy()[0, 0]
    pred = norm.from_unit(pred_unit)  # °C or gray levels
    l1 = l1_c = None
    truth = None
    if item.has_truth:
        target_unit, mask = norm.target_image(item)
        target_unit = _resize(target_unit * mask, hw)
        weight = _resize(mask.astype(np.float32), hw)
        mask = weight >= 0.5
        target_unit = np.where(mask, target_unit / np.maximum(weight, 1e-6), np.nan)
        l1 = masked_l1(pred_unit, target_unit, mask)
        l1_c = l1 * norm.unit_to_target_scale if thermal_target else None
        truth = norm.from_unit(np.nan_to_num(target_unit))
        truth = np.where(mask, truth, np.nan)
        valid = mask
    outputs: dict[str, pathlib.Path] = {}
    outputs["tiff"] = _atomic_imwrite(out / f"{item.name}.tiff", pred.astype(np.float32))
    if thermal_target:
        png = np.clip(np.rint((pred.astype(np.float64) + 273.15) * 100.0), 0, 65535)
    else:
        png = np.clip(np.rint(pred.astype(np.float64) * 257.0), 0, 65535)
    outputs["png"] = _atomic_imwrite(out / f"{item.name}.png", png.astype(np.uint16))
    if side:
        outputs["side"] = _side_by_side(item, pred, truth, valid, hw, thermal_target, norm,
                                        out / f"{item.name}_side.png", l1)
    return Predicted(name=item.name, source=item.source, kind=item.kind, outputs=outputs,
                     l1=l1, l1_c=l1_c, weather_source=item.weather_source)


def _side_by_side(item: _Input, pred: Any, truth: Any, valid: Any, hw: Any, thermal: bool,
                  norm: Any, path: pathlib.Path, l1: float | None) -> pathlib.Path:
    from sedift_model.evaluate.plots import Example, plot_examples

    if thermal:
        input_image = _resize(item.rgb, hw)  # type: ignore[arg-type]
        p, t = pred, truth
    else:
        shown = _resize(np.nan_to_num(item.thermal), hw)  # type: ignore[arg-type]
        input_image = np.where(_resize(item.valid, hw, mask=True), shown, np.nan)
        p = pred / 255.0
        t = None if truth is None else truth / 255.0
    title = item.name if l1 is None else f"{item.name}\nL1 {l1:.3f}"
    ex = Example(title=title, input_image=input_image, prediction=p, truth=t,
                 thermal_target=thermal, valid=valid if truth is not None else None)
    return plot_examples([ex], path)


def _write_csv(path: pathlib.Path, items: Sequence[Predicted]) -> pathlib.Path:
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["name", "source", "kind", "tiff", "png", "side", "l1", "l1_c",
                     "weather_source", "failure"])
    for i in items:
        writer.writerow([
            i.name, i.source, i.kind,
            *(str(i.outputs[k].name) if k in i.outputs else "" for k in ("tiff", "png", "side")),
            "" if i.l1 is None else f"{i.l1:.6f}", "" if i.l1_c is None else f"{i.l1_c:.4f}",
            i.weather_source, i.failure or "",
        ])
    return atomic_write_text(path, buf.getvalue())
