"""Resolve ``sedift predict`` inputs (FLIR captures, plain images, dataset splits) into
samples the network's normalisation takes, or into recorded failures.

A per-input problem (an unreadable file, a missing weather history, ...) becomes a failed
:class:`~sedift_model.predict.config.Predicted` and the run carries on; a problem that affects
every input (a missing path, an unreadable rig) raises.
"""

from __future__ import annotations

import datetime as dt
import logging
import pathlib
import re
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data import InputNotFoundError, RigFileError, SediftError
from sedift_model.predict.config import PredictConfig, Predicted

__all__ = ["InputFailed", "ResolvedInput", "iter_inputs", "safe_name"]

logger = logging.getLogger(__name__)

_PLAIN_RGB = {".png", ".jpg", ".jpeg", ".bmp"}
_PLAIN_THERMAL = {".tif", ".tiff"}
_FLIR = {".jpg", ".jpeg", ".fff"}


@dataclass(frozen=True, kw_only=True)
class ResolvedInput:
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


class InputFailed(Exception):
    """A per-input failure (recorded as a failed :class:`Predicted`, never escapes
    ``predict``)."""


def safe_name(text: str) -> str:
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
        raise InputFailed(
            "the augmented network needs a 72-hour weather history: give --weather-csv, or "
            "--time with --lat/--lon (the input has "
            f"{'no time' if t is None else 'no position'})"
        )
    try:
        lat, lon = pos
        if lat is None or lon is None:
            raise InputFailed("a position needs both --lat and --lon")
        history = client().history(t.astimezone(dt.UTC), float(lat), float(lon))
    except SediftError as err:
        raise InputFailed(f"weather history unavailable: {err}") from err
    source = "time/position" if (cfg.time_utc or cfg.lat is not None) else own
    return np.asarray(history.temp_c, np.float32), source


def iter_inputs(
    cfg: PredictConfig, direction: str, augmented: bool
) -> Iterator[ResolvedInput | Predicted]:
    """Every input as an :class:`ResolvedInput`, or a failed :class:`Predicted`."""
    from sedift_data import find_captures

    clients: list[Any] = []

    def client() -> Any:
        if not clients:
            from sedift_data import WeatherClient, WeatherConfig

            clients.append(WeatherClient(cfg.weather or WeatherConfig()))
        return clients[0]

    rigs: list[Any] = []

    def rig() -> Any:
        if not rigs:
            from sedift_data import read_rig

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
                yield Predicted(name=safe_name(path.name), source=str(path), kind="capture",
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


def _capture_time(capture: Any) -> dt.datetime | None:
    """The capture's instant by the project's one rule (a naive local time gets the zone at
    its position; no zone is guessed), or None."""
    from sedift_data import CaptureTimeError, resolve_capture_time

    try:
        return resolve_capture_time(capture.time_utc, capture.time_local, capture.position)[0]
    except CaptureTimeError:
        return None


def _capture_input(cfg: PredictConfig, path: pathlib.Path, name: str, direction: str,
                   augmented: bool, client: Any, rig: Any, *,
                   plain_fallback: bool = False) -> ResolvedInput | Predicted:
    from sedift_data import FlirFormatError, read_capture, register_capture

    try:
        capture = read_capture(path)
    except FlirFormatError as err:
        if plain_fallback:  # a JPEG without FLIR records: a plain RGB image
            logger.debug("%s is no FLIR file (%s); reading it as a plain image", path, err)
            return _plain_input(cfg, path, direction, augmented, client)
        return Predicted(name=safe_name(name), source=str(path), kind="capture",
                         failure=str(err))
    except SediftError as err:
        return Predicted(name=safe_name(name), source=str(path), kind="capture",
                         failure=str(err))
    try:
        pair = register_capture(capture, rig())
        position = (capture.position.lat, capture.position.lon) if capture.position else None
        weather, source = _weather_for(cfg, client, _capture_time(capture), position,
                                       needed=augmented, own="capture")
    except (SediftError, InputFailed) as err:
        if isinstance(err, RigFileError):  # the rig is wrong for every input: stop
            raise
        return Predicted(name=safe_name(name), source=str(path), kind="capture",
                         failure=str(err))
    return ResolvedInput(name=safe_name(name), source=str(path), kind="capture", rgb=pair.rgb,
                  thermal=pair.thermal, valid=pair.valid, weather=weather,
                  weather_source=source, has_truth=True)


def _plain_input(cfg: PredictConfig, path: pathlib.Path, direction: str, augmented: bool,
                 client: Any) -> ResolvedInput | Predicted:
    import cv2

    name = safe_name(path.stem)
    suffix = path.suffix.lower()
    try:
        if direction == "rgb2thermal":
            if suffix not in _PLAIN_RGB:
                kinds = ", ".join(sorted(_PLAIN_RGB))
                raise InputFailed(
                    f"an rgb2thermal network takes an RGB image ({kinds}), got {suffix}"
                )
            bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputFailed("not a readable image")
            rgb: npt.NDArray[np.uint8] | None = np.ascontiguousarray(bgr[..., ::-1])
            h, w = bgr.shape[:2]
            thermal: npt.NDArray[np.float32] | None = None
        else:
            if suffix not in _PLAIN_THERMAL:
                raise InputFailed(f"a thermal2rgb network takes a float32 °C TIFF, got {suffix}")
            img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if img is None or img.ndim != 2 or img.dtype != np.float32:
                raise InputFailed("expected a single-channel float32 TIFF of °C")
            thermal = np.asarray(img, np.float32)
            rgb = None
            h, w = img.shape
        weather, source = _weather_for(cfg, client, None, None, needed=augmented, own="given")
    except InputFailed as err:
        return Predicted(name=name, source=str(path), kind="image", failure=str(err))
    valid = np.ones((h, w), bool) if thermal is None else np.isfinite(thermal)
    return ResolvedInput(name=name, source=str(path), kind="image", rgb=rgb, thermal=thermal,
                  valid=valid, weather=weather, weather_source=source, has_truth=False)


def _dataset_inputs(cfg: PredictConfig, path: pathlib.Path) -> Iterator[ResolvedInput]:
    from sedift_data import DatasetError, open_dataset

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
        yield ResolvedInput(name=safe_name(image_id), source=f"{path}/{cfg.split}#{int(i)}",
                     kind="dataset", rgb=s.rgb, thermal=s.thermal, valid=s.valid,
                     weather=weather, weather_source="given" if cfg.weather_c else "dataset",
                     has_truth=True)
