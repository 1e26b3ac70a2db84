"""The work units of a build, run by the executor's workers (or by the driver with one worker).

* :func:`scan_chunk`: a few captures' metadata (time, position, sha256) for the accept phase;
* :func:`build_capture`: one capture -> its encoded sample (read, register, check, mask,
  compress with the shard's codec) or a reject. Its result is all the driver needs to store
  the sample; the task writes nothing, so running it twice (a retry) is harmless.

A worker keeps one :class:`~sedift_data.registration.Registrar` per rig and options (maps are
computed once per image size) and holds one capture at a time.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from sedift_data.assemble.discover import CaptureRef
from sedift_data.assemble.plan import BuildSetup, Item, Scan, time_source_column
from sedift_data.capture import Capture, read_capture
from sedift_data.errors import CaptureFormatError, RigFileError, SediftError
from sedift_data.registration import RegisteredPair, Registrar
from sedift_data.rig import Rig
from sedift_data.shards.codecs import codec_filters
from sedift_data.shards.encode import EncodedSample, encode_sample

__all__ = ["CaptureTask", "SampleResult", "build_capture", "scan_chunk"]

_REGISTRARS: dict[str, Registrar] = {}


@dataclass(frozen=True, kw_only=True)
class CaptureTask:
    """One capture to build, with what every task shares.

    Attributes:
        setup: The build's shared options.
        item: The capture.
        index: Its row in its shard (named in errors).
        shard: Its shard's name (named in errors).
    """

    setup: BuildSetup
    item: Item
    index: int
    shard: str


@dataclass(frozen=True, kw_only=True)
class SampleResult:
    """What became of one planned sample: an encoded sample, or a reject
    (source, reason, detail)."""

    sample: EncodedSample | None = None
    reject: tuple[str, str, str] | None = None


def scan_chunk(refs: Sequence[CaptureRef]) -> list[Scan]:
    """Read each capture's metadata (FLIR files: no pixel decoded at all; a damaged image is
    found when the capture is built); errors become ``Scan.error``."""
    out = []
    for ref in refs:
        path = Path(ref.path)
        if path.is_symlink() and not path.exists():
            detail = f"{ref.source}: symbolic link to {os.readlink(path)}, which does not exist"
            out.append(Scan(ref=ref, error=detail, error_reason="dangling-link"))
            continue
        try:
            cap = read_capture(ref.path, decode_visible=False, decode_thermal=False)
        except (SediftError, OSError) as err:
            out.append(Scan(ref=ref, error=str(err)))
            continue
        out.append(
            Scan(
                ref=ref,
                sha256=cap.sha256,
                time_utc=cap.time_utc,
                time_local=cap.time_local,
                time_source=cap.time_source,
                position=cap.position,
            )
        )
    return out


def _registrar(setup: BuildSetup) -> Registrar:
    key = setup.cache_key()
    registrar = _REGISTRARS.get(key)
    if registrar is None:
        if len(_REGISTRARS) > 4:
            _REGISTRARS.clear()
        registrar = Registrar(
            Rig.from_dict(setup.rig),
            out_hw=setup.out_hw,
            plane_depth_m=setup.plane_depth_m,
            min_depth_m=setup.min_depth_m,
        )
        _REGISTRARS[key] = registrar
    return registrar


def _min_visible_wh(setup: BuildSetup) -> tuple[int, int] | None:
    """The grid's (w, h) when a reduced visible decode is allowed (it must still cover it)."""
    return (setup.out_hw[1], setup.out_hw[0]) if setup.reduced_visible else None


def meta_row(item: Item, cap: Capture, pair: RegisteredPair) -> dict[str, Any]:
    """The shard's meta row of one built capture (schema columns, then the build's extras).

    The one place where the item's typed time and position become column scalars.
    """
    p = cap.params
    position = item.position
    return {
        "image_id": item.sha256[:16],
        "source": item.source,
        "sha256": item.sha256,
        "time_utc": item.time_utc,
        "time_source": time_source_column(item.time_source, item.zone_source),
        "lat": position.lat,
        "lon": position.lon,
        "category": item.category,
        "split": item.split,
        "camera_model": cap.camera.model if cap.camera is not None else "",
        "camera_serial": cap.camera.serial if cap.camera is not None else "",
        "emissivity": None if p is None else float(p.emissivity),
        "object_distance_m": None if p is None else float(p.object_distance_m),
        "reflected_temp_c": None if p is None else float(p.reflected_temp_c),
        "atmospheric_temp_c": None if p is None else float(p.atmospheric_temp_c),
        "relative_humidity": None if p is None else float(p.relative_humidity),
        "parallax_bound_px": float(pair.parallax_px),
        "weather_provider": item.weather_provider,
        # extra columns (beyond the schema's required ones)
        "alt_m": math.nan if position.alt_m is None else position.alt_m,
        "position_source": item.position_source,
        "weather_cell": item.weather_cell,
        "weather_model": item.weather_model,
        "min_depth_m": float(pair.min_depth_m),
        "plane_depth_m": math.nan if pair.plane_depth_m is None else float(pair.plane_depth_m),
        "rotation": pair.rotation,
        "valid_fraction": float(pair.valid_fraction),
    }


def build_capture(task: CaptureTask) -> SampleResult:
    """Read, register and encode one capture (a pure function of ``task``).

    Returns:
        The encoded sample, or the reject (``unreadable``, ``changed``, ``registration``).
    """
    item, setup = task.item, task.setup
    try:
        cap = read_capture(item.path, visible_min_size_wh=_min_visible_wh(setup))
    except (SediftError, OSError) as err:
        return SampleResult(reject=(item.source, "unreadable", str(err)))
    if cap.sha256 != item.sha256:
        return SampleResult(reject=(item.source, "changed", "sha256 differs from the scan; rerun"))
    try:
        pair = _registrar(setup).register(cap)
    except (CaptureFormatError, RigFileError) as err:
        return SampleResult(reject=(item.source, "registration", str(err)))
    sample = encode_sample(
        rgb=pair.rgb,
        thermal=pair.thermal,
        raw=pair.raw,
        valid=pair.valid,
        weather=item.weather,
        weather_interpolated=item.weather_interpolated,
        meta=meta_row(item, cap, pair),
        filters=codec_filters(setup.compression),
        height=setup.out_hw[0],
        width=setup.out_hw[1],
        index=task.index,
        path=task.shard,
    )
    return SampleResult(sample=sample)
