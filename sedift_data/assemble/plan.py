"""The plan of a build: what the driver and the workers exchange, and the shard plan itself.

The types here are the contract between the build process (the driver) and the workers that
scan and build captures (local processes or Dask workers on other machines): every one is a
frozen dataclass of plain values, so it pickles small and means the same on every machine.

:func:`plan_shards` is a pure function of the accepted captures and the options: per split and
category, captures sorted by sha256, ``shard_size`` per shard, named
``<split>/<category>-NNNNN.h5``, each with a build key (:func:`plan_key`) that changes when
anything that shapes the shard's bytes changes.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data import __version__
from sedift_data.assemble.discover import CATEGORIES, CaptureRef
from sedift_data.assemble.splits import SPLIT_NAMES
from sedift_data.metadata import Position, TimeSource, ZoneSource
from sedift_data.shards._schema import SCHEMA_VERSION

__all__ = [
    "DATASET_VERSION",
    "STATE_DIR",
    "BuildSetup",
    "Item",
    "PositionOrigin",
    "Scan",
    "ShardJob",
    "plan_key",
    "plan_shards",
    "time_source_column",
]

STATE_DIR = ".build"
"""Folder under the dataset that holds the per-shard state files and the build lock."""

DATASET_VERSION = 2
"""Version of the build recipe (what bytes a capture becomes), recorded in the manifest and in
every shard's build key. Bumped when the same captures and options give other shard bytes:

* 1: gzip per dataset through ``ShardWriter.add``, full-size visible decode;
* 2: per-capture work units (chunks compressed by the workers), the ``compression`` attribute,
  the visible JPEG decoded at reduced size where the output grid allows it.
"""

PositionOrigin = Literal["capture", "default"]
"""Where an accepted capture's position came from: the file (GPS), or ``default_position``."""


def time_source_column(time_source: TimeSource | None, zone_source: ZoneSource) -> str:
    """The shard's ``time_source`` column: the file's time source, and how its zone was found.

    >>> time_source_column("exif", "utc"), time_source_column("exif", "gps-position")
    ('exif', 'exif+gps-position')
    >>> time_source_column(None, "default-tz")
    'unknown+default-tz'
    """
    base = time_source or "unknown"
    return base if zone_source == "utc" else f"{base}+{zone_source}"


@dataclass(frozen=True, kw_only=True)
class Scan:
    """What the scan phase learns about one capture (no pixels).

    Attributes:
        ref: The capture found by discovery.
        sha256: Hex digest of the capture's bytes ("" when unreadable).
        time_utc: Aware UTC capture time, when the file gives one.
        time_local: Naive local time, when the file gives only that.
        time_source: Where the time came from (``flir-camerainfo``, ``exif``, ``csv``).
        position: The capture's GPS position, or None.
        error: Why the capture cannot be read, or None.
        error_reason: The reject reason when ``error`` is set (``unreadable``,
            ``dangling-link``).
    """

    ref: CaptureRef
    sha256: str = ""
    time_utc: datetime | None = None
    time_local: datetime | None = None
    time_source: TimeSource | None = None
    position: Position | None = None
    error: str | None = None
    error_reason: str = "unreadable"


@dataclass(frozen=True, kw_only=True)
class Item:
    """One accepted capture with everything a worker needs to build its sample.

    Time and position stay typed values here; :func:`~sedift_data.assemble.tasks.meta_row`
    turns them into the shard's columns (``time_source``, ``lat``, ``lon``, ``alt_m``).
    ``weather`` is float32 (72,) °C oldest first, ``weather_interpolated`` bool (72,): the
    driver looks the histories up, so workers need no weather store.

    Attributes:
        time_utc: The capture instant (aware, UTC).
        time_source: Where the file's time came from, or None when it does not say.
        zone_source: How the instant was found (:data:`~sedift_data.metadata.ZoneSource`).
        position: The position the weather was fetched for.
        position_source: Where it came from.
    """

    path: str
    source: str
    sha256: str
    split: str
    category: str
    time_utc: datetime
    time_source: TimeSource | None
    zone_source: ZoneSource
    position: Position
    position_source: PositionOrigin
    weather: npt.NDArray[np.float32]
    weather_interpolated: npt.NDArray[np.bool_]
    weather_provider: str
    weather_cell: str
    weather_model: str

    def key_parts(self) -> list[Any]:
        """JSON-ready values that identify this item's content (for the build key)."""
        return [
            self.sha256,
            self.source,
            self.split,
            self.category,
            self.time_utc.isoformat(),
            time_source_column(self.time_source, self.zone_source),
            repr(self.position.lat),
            repr(self.position.lon),
            repr(self.position.alt_m),
            self.position_source,
            self.weather_provider,
            self.weather_cell,
            self.weather_model,
            hashlib.sha256(
                self.weather.tobytes() + self.weather_interpolated.tobytes()
            ).hexdigest(),
        ]


@dataclass(frozen=True, kw_only=True)
class ShardJob:
    """One planned shard.

    Attributes:
        name: ``<split>/<category>-NNNNN.h5``, relative to the dataset folder.
        split: ``train``, ``val`` or ``test``.
        category: ``urban``, ``nature`` or ``object``.
        items: The captures in row order.
        key: The build key (:func:`plan_key`).
    """

    name: str
    split: str
    category: str
    items: tuple[Item, ...]
    key: str


@dataclass(frozen=True, kw_only=True)
class BuildSetup:
    """What every capture task shares: the rig and the options that shape a sample.

    Attributes:
        rig: The rig as its dict (``Rig.to_dict()``).
        out_hw: (H, W) of the output grid in pixels.
        plane_depth_m: Register on this plane (m), or None for the infinite homography.
        min_depth_m: Minimum scene depth (m) for the parallax bound.
        compression: Codec name (:data:`sedift_data.shards.codecs.CODECS`).
        reduced_visible: Decode the visible JPEG at the largest power-of-two reduction that
            still covers ``out_hw`` (see :func:`sedift_data.assemble.tasks.visible_reduction`).
    """

    rig: dict[str, Any]
    out_hw: tuple[int, int]
    plane_depth_m: float | None
    min_depth_m: float
    compression: str = "gzip"
    reduced_visible: bool = True

    def cache_key(self) -> str:
        """A digest of the setup, for per-worker caches (one Registrar per setup)."""
        text = json.dumps(
            [self.rig, list(self.out_hw), self.plane_depth_m, self.min_depth_m],
            sort_keys=True,
            default=str,
        )
        return hashlib.sha256(text.encode()).hexdigest()


def plan_key(setup: BuildSetup, items: Sequence[Item]) -> str:
    """The build key of a shard: a sha256 over the recipe, the setup and its items.

    Args:
        setup: The build's shared options.
        items: The shard's captures in row order.

    Returns:
        64 hex digits.
    """
    head = {
        "schema": SCHEMA_VERSION,
        "dataset_version": DATASET_VERSION,
        "sedift": __version__,
        "rig": setup.rig,
        "out_hw": list(setup.out_hw),
        "plane_depth_m": setup.plane_depth_m,
        "min_depth_m": setup.min_depth_m,
        "compression": setup.compression,
        "reduced_visible": setup.reduced_visible,
    }
    digest = hashlib.sha256(json.dumps(head, sort_keys=True, default=str).encode())
    for item in items:
        digest.update(json.dumps(item.key_parts()).encode())
    return digest.hexdigest()


def plan_shards(setup: BuildSetup, items: Sequence[Item], *, shard_size: int) -> list[ShardJob]:
    """Group accepted captures into shards (a pure function of its arguments).

    Args:
        setup: The build's shared options (part of every build key).
        items: The accepted captures, in any order.
        shard_size: Captures per shard (>= 1).

    Returns:
        The shards in split, category, index order.
    """
    groups: dict[tuple[str, str], list[Item]] = {}
    for item in items:
        groups.setdefault((item.split, item.category), []).append(item)
    jobs = []
    for split in SPLIT_NAMES:
        for category in CATEGORIES:
            members = sorted(groups.get((split, category), []), key=lambda i: i.sha256)
            for k in range(0, len(members), shard_size):
                chunk = tuple(members[k : k + shard_size])
                jobs.append(
                    ShardJob(
                        name=f"{split}/{category}-{k // shard_size:05d}.h5",
                        split=split,
                        category=category,
                        items=chunk,
                        key=plan_key(setup, chunk),
                    )
                )
    return jobs
