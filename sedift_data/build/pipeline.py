"""``build_dataset``: capture folders -> registered HDF5 shards, ``manifest.json``, ``rejects.csv``.

Phases:

1. **Discover** the captures (:mod:`.discover`) and **scan** each one cheaply (metadata, sha256,
   no visible decode), in the process pool.
2. In the parent: reject what cannot be used (unreadable, no category, no time, no position,
   duplicate content), assign splits (:mod:`.splits`), **prefetch the weather in one batch**
   (one request per span), look up every capture's 72-hour history from the store (weather
   gaps are rejected here), and **plan the shards**: per split and category, captures sorted by
   sha256, ``shard_size`` per shard, named ``<split>/<category>-NNNNN.h5``. The plan is a pure
   function of the input set and the options.
3. **Build**: the unit of work is a shard. Worker processes (``spawn`` context) each build
   whole shards: read, register (maps computed once per worker and rig), write through
   :class:`~sedift_data.shards.writer.ShardWriter`, which publishes atomically (temp file +
   ``os.replace``). After publishing, a small state file ``.build/<split>/<name>.json`` records
   the shard's build key (a hash of its planned inputs and the options), checksum, count and
   the captures rejected while building it. A rerun skips a shard whose state file has the
   planned key and whose file still has the recorded checksum and count; everything else is
   rebuilt. The manifest is removed when a build starts and written last, so a build killed at
   any moment resumes to exactly the dataset an uninterrupted build gives.
4. ``rejects.csv`` (atomic), then ``manifest.json`` (atomic, last).

Memory stays bounded: the parent keeps one small record per capture (a few hundred bytes with
its weather vector) and keeps at most two shard jobs per worker in flight; a worker holds one
capture and the shard being written.
"""

from __future__ import annotations

import hashlib
import json
import logging
import math
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sedift_data.build.discover import CATEGORIES, CaptureRef, discover_captures, read_labels
from sedift_data.build.rejects import REJECTS_NAME, Reject, count_reasons, write_rejects
from sedift_data.build.splits import DEFAULT_FRACTIONS, SPLIT_NAMES, assign_split
from sedift_data.errors import (
    DatasetError,
    SediftError,
    WeatherGapError,
    WeatherRateLimitError,
    WeatherUnavailableError,
)

__all__ = ["MAX_EXIT_STATUS", "BuildConfig", "BuildSummary", "build_dataset", "weather_config"]

logger = logging.getLogger(__name__)

MAX_EXIT_STATUS = 100
"""The CLI's exit status is the number of rejected captures, capped at this value."""

STATE_DIR = ".build"


def _deterministic_filters() -> dict[str, dict[str, Any]]:
    """The schema's filters plus ``track_times=False``: no creation times in the datasets'
    headers, so the same samples give the same bytes (a resumed build = an uninterrupted one)."""
    from sedift_data.shards._schema import COMPRESSION

    return {name: {**filters, "track_times": False} for name, filters in COMPRESSION.items()}
_SCAN_CHUNK = 16


# -- configuration ---------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class BuildConfig:
    """Options of :func:`build_dataset`.

    Attributes:
        capture_dirs: Folders searched recursively for captures.
        rig: Rig file path, or a rig name (``flir-one-pro``).
        out: Dataset folder to write (created; a rerun resumes into it).
        labels: Optional labels CSV (see :mod:`sedift_data.build.discover`).
        weather: ``"open-meteo"``, ``"dwd:PATH"`` or ``"csv:PATH"``.
        split: (train, val, test) fractions summing to 1.
        group_by: ``"none"`` (split by capture content) or ``"folder"`` (one folder, one split).
        shard_size: Captures per shard.
        workers: Worker processes; None = all cores.
        offline: Never touch the network (weather from the store / local files only).
        plane_depth_m: Register on a plane at this depth (m) instead of at infinity.
        min_depth_m: Minimum scene depth (m) for the recorded parallax bound.
        default_position: (lat, lon) for captures without GPS; None rejects them.
        default_tz: IANA zone for local capture times when the position gives none.
        store: The weather store (SQLite); None = the weather module's default.
        allow_gaps: Keep captures whose weather history has long gaps (NaN there).
        out_hw: (H, W) of the output grid.
        open_meteo_url: Base URL of the Open-Meteo archive API (tests, mirrors).
    """

    capture_dirs: tuple[str, ...]
    rig: str
    out: str
    labels: str | None = None
    weather: str = "open-meteo"
    split: tuple[float, float, float] = DEFAULT_FRACTIONS
    group_by: Literal["none", "folder"] = "none"
    shard_size: int = 256
    workers: int | None = None
    offline: bool = False
    plane_depth_m: float | None = None
    min_depth_m: float = 2.5
    default_position: tuple[float, float] | None = None
    default_tz: str | None = None
    store: str | None = None
    allow_gaps: bool = False
    out_hw: tuple[int, int] = (480, 640)
    open_meteo_url: str | None = None

    def __post_init__(self) -> None:
        from sedift_data.build.splits import parse_fractions

        if isinstance(self.capture_dirs, (str, os.PathLike)):
            object.__setattr__(self, "capture_dirs", (os.fspath(self.capture_dirs),))
        object.__setattr__(self, "capture_dirs", tuple(os.fspath(p) for p in self.capture_dirs))
        if not self.capture_dirs:
            raise ValueError("capture_dirs: give at least one capture folder")
        object.__setattr__(self, "rig", os.fspath(self.rig))
        object.__setattr__(self, "out", os.fspath(self.out))
        if self.labels is not None:
            object.__setattr__(self, "labels", os.fspath(self.labels))
        if self.store is not None:
            object.__setattr__(self, "store", os.fspath(self.store))
        parse_fractions(",".join(str(f) for f in self.split))  # validates
        object.__setattr__(self, "split", tuple(float(f) for f in self.split))
        if self.group_by not in ("none", "folder"):
            raise ValueError(f"group_by must be 'none' or 'folder', got {self.group_by!r}")
        if int(self.shard_size) < 1:
            raise ValueError(f"shard_size must be >= 1, got {self.shard_size}")
        if self.workers is not None and int(self.workers) < 1:
            raise ValueError(f"workers must be >= 1, got {self.workers}")
        if self.plane_depth_m is not None and not self.plane_depth_m > 0:
            raise ValueError(f"plane_depth_m must be > 0 metres, got {self.plane_depth_m}")
        if not self.min_depth_m > 0:
            raise ValueError(f"min_depth_m must be > 0 metres, got {self.min_depth_m}")
        if self.default_position is not None:
            lat, lon = (float(v) for v in self.default_position)
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise ValueError(f"default_position must be lat,lon in degrees, got {lat},{lon}")
            object.__setattr__(self, "default_position", (lat, lon))
        if len(self.out_hw) != 2 or min(self.out_hw) < 1:
            raise ValueError(f"out_hw must be (H, W) >= 1, got {self.out_hw}")
        object.__setattr__(self, "out_hw", (int(self.out_hw[0]), int(self.out_hw[1])))
        weather_config(self)  # validates the weather spec

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every option."""
        out = asdict(self)
        for key in ("capture_dirs", "split", "out_hw", "default_position"):
            if out[key] is not None:
                out[key] = list(out[key])
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BuildConfig:
        """Inverse of :meth:`to_dict`."""
        d = dict(data)
        for key in ("capture_dirs", "split", "out_hw", "default_position"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return cls(**d)

    def content_options(self) -> dict[str, Any]:
        """The options that shape the dataset's content (recorded in the manifest).

        Leaves out what does not change a byte of the result (workers, store, offline, URL).
        """
        d = self.to_dict()
        for key in ("workers", "store", "offline", "open_meteo_url", "out"):
            d.pop(key)
        return d


def weather_config(config: BuildConfig) -> Any:
    """The :class:`~sedift_data.weather.WeatherConfig` of a build's ``weather`` option.

    Raises:
        ValueError: If the spec is not ``open-meteo``, ``dwd:PATH`` or ``csv:PATH``.
    """
    from sedift_data.weather import WeatherConfig

    spec = config.weather.strip()
    provider, _, path = spec.partition(":")
    provider = provider.strip().lower()
    if provider == "open-meteo" and not path:
        file_path = None
    elif provider in ("dwd", "csv") and path:
        file_path = path
    else:
        raise ValueError(
            f"weather must be 'open-meteo', 'dwd:PATH' or 'csv:PATH', got {config.weather!r}"
        )
    kwargs: dict[str, Any] = {
        "provider": provider,
        "path": file_path,
        "store_path": config.store,
        "offline": config.offline,
        "allow_gaps": config.allow_gaps,
        "open_meteo_url": config.open_meteo_url,
    }
    if config.default_tz is not None:
        kwargs["default_tz"] = config.default_tz
    return WeatherConfig(**kwargs)


# -- results ---------------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class BuildSummary:
    """What a build did.

    Attributes:
        out: The dataset folder.
        captures: Captures found.
        counts: Samples in the dataset, ``{split: {category: n}}``.
        rejects: The rejected captures.
        shards_built: Shards written by this run.
        shards_skipped: Shards already finished by an earlier run (verified, kept).
        weather_requests: HTTP requests the weather client made.
        elapsed_s: Wall time of the build, seconds.
        manifest: Path of ``manifest.json``, or None when every capture was rejected.
    """

    out: Path
    captures: int
    counts: dict[str, dict[str, int]]
    rejects: tuple[Reject, ...]
    shards_built: int
    shards_skipped: int
    weather_requests: int
    elapsed_s: float
    manifest: Path | None

    @property
    def total(self) -> int:
        """Samples in the dataset."""
        return sum(n for per_cat in self.counts.values() for n in per_cat.values())

    @property
    def reject_counts(self) -> dict[str, int]:
        """``{reason: count}``."""
        return count_reasons(self.rejects)

    @property
    def exit_status(self) -> int:
        """Number of rejected captures, capped at :data:`MAX_EXIT_STATUS` (0 = none)."""
        return min(len(self.rejects), MAX_EXIT_STATUS)


# -- records passed between the parent and the workers ----------------------------------------


@dataclass(frozen=True, kw_only=True)
class _Scan:
    ref: CaptureRef
    sha256: str = ""
    time_utc: datetime | None = None
    time_local: datetime | None = None
    time_source: str | None = None
    position: tuple[float, float, float | None] | None = None
    error: str | None = None


@dataclass(frozen=True, kw_only=True)
class _Item:
    path: str
    source: str
    sha256: str
    split: str
    category: str
    time_utc: datetime
    time_source: str
    lat: float
    lon: float
    alt_m: float | None
    position_source: str
    weather: np.ndarray
    weather_interpolated: np.ndarray
    weather_provider: str
    weather_cell: str
    weather_model: str

    def key_parts(self) -> list[Any]:
        return [
            self.sha256, self.source, self.split, self.category, self.time_utc.isoformat(),
            self.time_source, repr(self.lat), repr(self.lon), repr(self.alt_m),
            self.position_source, self.weather_provider, self.weather_cell, self.weather_model,
            hashlib.sha256(self.weather.tobytes() + self.weather_interpolated.tobytes()).hexdigest(),
        ]


@dataclass(frozen=True, kw_only=True)
class _ShardJob:
    name: str  # "<split>/<category>-NNNNN.h5"
    split: str
    category: str
    items: tuple[_Item, ...]
    key: str


@dataclass(frozen=True, kw_only=True)
class _WorkerSetup:
    rig: dict[str, Any]
    out: str
    out_hw: tuple[int, int]
    plane_depth_m: float | None
    min_depth_m: float


# -- worker side -----------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


class _ParentGone(RuntimeError):
    """The build process died: a worker stops rather than race a rerun for the same shard."""


def _init_worker(setup: _WorkerSetup | None, progress_queue: Any, in_pool: bool = True) -> None:
    _WORKER.clear()
    _WORKER["setup"] = setup
    _WORKER["queue"] = progress_queue
    _WORKER["registrar"] = None
    _WORKER["ppid"] = os.getppid() if in_pool else None


def _check_parent() -> None:
    ppid = _WORKER.get("ppid")
    if ppid is not None and os.getppid() != ppid:
        raise _ParentGone("the build process is gone; abandoning this shard")


def _registrar() -> Any:
    from sedift_data.registration import Registrar
    from sedift_data.rig import Rig

    if _WORKER.get("registrar") is None:
        setup: _WorkerSetup = _WORKER["setup"]
        _WORKER["registrar"] = Registrar(
            Rig.from_dict(setup.rig),
            out_hw=setup.out_hw,
            plane_depth_m=setup.plane_depth_m,
            min_depth_m=setup.min_depth_m,
        )
    return _WORKER["registrar"]


def _tick(n: int = 1) -> None:
    q = _WORKER.get("queue")
    cb = _WORKER.get("callback")
    if q is not None:
        q.put(n)
    elif cb is not None:
        cb(n)


def _scan_chunk(refs: Sequence[CaptureRef]) -> list[_Scan]:
    """Read each capture's metadata (no visible decode)."""
    from sedift_data.capture import read_capture

    out = []
    for ref in refs:
        try:
            cap = read_capture(ref.path, decode_visible=False)
        except (SediftError, OSError) as err:
            out.append(_Scan(ref=ref, error=str(err)))
            continue
        pos = None
        if cap.position is not None:
            pos = (float(cap.position.lat), float(cap.position.lon), cap.position.alt_m)
        out.append(
            _Scan(
                ref=ref,
                sha256=cap.sha256,
                time_utc=cap.time_utc,
                time_local=cap.time_local,
                time_source=cap.time_source,
                position=pos,
            )
        )
    return out


def _param(params: Any, name: str) -> float | None:
    if params is None:
        return None
    value = getattr(params, name, None)
    return None if value is None else float(value)


def _meta_row(item: _Item, cap: Any, pair: Any) -> dict[str, Any]:
    params = cap.params
    return {
        "image_id": item.sha256[:16],
        "source": item.source,
        "sha256": item.sha256,
        "time_utc": item.time_utc,
        "time_source": item.time_source,
        "lat": item.lat,
        "lon": item.lon,
        "category": item.category,
        "split": item.split,
        "camera_model": cap.camera.model if cap.camera is not None else "",
        "camera_serial": cap.camera.serial if cap.camera is not None else "",
        "emissivity": _param(params, "emissivity"),
        "object_distance_m": _param(params, "object_distance_m"),
        "reflected_temp_c": _param(params, "reflected_temp_c"),
        "atmospheric_temp_c": _param(params, "atmospheric_temp_c"),
        "relative_humidity": _param(params, "relative_humidity"),
        "parallax_bound_px": float(pair.parallax_px),
        "weather_provider": item.weather_provider,
        # extra columns (beyond the schema's required ones)
        "alt_m": math.nan if item.alt_m is None else float(item.alt_m),
        "position_source": item.position_source,
        "weather_cell": item.weather_cell,
        "weather_model": item.weather_model,
        "min_depth_m": float(pair.min_depth_m),
        "plane_depth_m": math.nan if pair.plane_depth_m is None else float(pair.plane_depth_m),
        "rotation": pair.rotation,
        "valid_fraction": float(pair.valid_fraction),
    }


def _state_path(out: Path, name: str) -> Path:
    return out / STATE_DIR / (name[: -len(".h5")] + ".json")


def _write_json_atomic(path: Path, data: Any) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=1, sort_keys=True)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _build_shard(job: _ShardJob) -> dict[str, Any]:
    """Build one shard (in a worker); return its state record (also written to disk)."""
    from sedift_data.capture import read_capture
    from sedift_data.errors import CaptureFormatError, RigFileError
    from sedift_data.shards.manifest import shard_entry
    from sedift_data.shards.writer import ShardWriter

    setup: _WorkerSetup = _WORKER["setup"]
    out = Path(setup.out)
    final = out / job.name
    registrar = _registrar()
    rejects: list[list[str]] = []
    writer = ShardWriter(
        final,
        rig_json=setup.rig,
        split=job.split,
        category=job.category,
        height=setup.out_hw[0],
        width=setup.out_hw[1],
        attrs={"build_key": job.key},
        compression=_deterministic_filters(),
    )
    writer.open()
    try:
        for item in job.items:
            _check_parent()
            try:
                cap = read_capture(item.path)
            except (SediftError, OSError) as err:
                rejects.append([item.source, "unreadable", str(err)])
                _tick()
                continue
            if cap.sha256 != item.sha256:
                rejects.append([item.source, "changed", "sha256 differs from the scan; rerun"])
                _tick()
                continue
            try:
                pair = registrar.register(cap)
            except (CaptureFormatError, RigFileError) as err:
                rejects.append([item.source, "registration", str(err)])
                _tick()
                continue
            writer.add(
                rgb=pair.rgb,
                thermal=pair.thermal,
                raw=pair.raw,
                valid=pair.valid,
                weather=item.weather,
                weather_interpolated=item.weather_interpolated,
                meta=_meta_row(item, cap, pair),
            )
            del cap, pair
            _tick()
        _check_parent()
        if writer.count:
            writer.close()
            entry: dict[str, Any] | None = shard_entry(out, final).to_dict()
        else:
            writer.abort()
            final.unlink(missing_ok=True)
            entry = None
    except BaseException:
        writer.abort()
        raise
    state = {"name": job.name, "key": job.key, "entry": entry, "rejects": rejects}
    _write_json_atomic(_state_path(out, job.name), state)
    return state


# -- parent side -----------------------------------------------------------------------------


def _finished_state(out: Path, job: _ShardJob) -> dict[str, Any] | None:
    """The state of a shard finished by an earlier run, verified; None if it must be built.

    A shard is kept when its state file has this plan's key and the file still has the
    recorded size, checksum and count. A shard published just before a kill, whose state file
    was never written, is kept too when its ``build_key`` attribute is this plan's key and it
    holds every planned capture (publishing is atomic, so such a file is complete); its state
    file is then written.
    """
    from sedift_data.shards.manifest import shard_entry, sha256_file
    from sedift_data.shards.reader import read_shard_info

    path = _state_path(out, job.name)
    final = out / job.name
    try:
        state = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        state = None
    if isinstance(state, dict) and state.get("key") == job.key:
        entry = state.get("entry")
        if entry is None:
            return state if not final.exists() else None
        try:
            if final.stat().st_size == entry["bytes"] and sha256_file(final) == entry["sha256"]:
                if read_shard_info(final).count == entry["count"]:
                    return state
        except (OSError, SediftError, KeyError, TypeError):
            pass
        return None
    try:
        info = read_shard_info(final)
    except (OSError, SediftError):
        return None
    if info.attrs.get("build_key") != job.key or info.count != len(job.items):
        return None
    state = {
        "name": job.name,
        "key": job.key,
        "entry": shard_entry(out, final).to_dict(),
        "rejects": [],
    }
    _write_json_atomic(path, state)
    return state


def _resolve_time(
    scan: _Scan, position: tuple[float, float] | None, default_tz: str | None
) -> tuple[datetime | None, str, Reject | None]:
    from sedift_data.weather import resolve_capture_time

    src = scan.ref.source
    if scan.time_utc is None and scan.time_local is None:
        return None, "", Reject(source=src, reason="no-time", detail="the file holds no time")
    try:
        when, zone_source = resolve_capture_time(
            scan.time_utc, scan.time_local, position, default_tz=default_tz or "UTC"
        )
    except ValueError as err:
        return None, "", Reject(source=src, reason="no-time", detail=str(err))
    if zone_source == "default-tz" and default_tz is None:
        return None, "", Reject(
            source=src,
            reason="no-time-zone",
            detail="local time without a zone and no zone at its position; give --default-tz",
        )
    base = scan.time_source or "unknown"
    time_source = base if zone_source == "utc" else f"{base}+{zone_source}"
    return when, time_source, None


def _plan_key(config: BuildConfig, rig_dict: Mapping[str, Any], items: Sequence[_Item]) -> str:
    from sedift_data import __version__
    from sedift_data.shards._schema import SCHEMA_VERSION

    head = {
        "schema": SCHEMA_VERSION,
        "sedift": __version__,
        "rig": rig_dict,
        "out_hw": list(config.out_hw),
        "plane_depth_m": config.plane_depth_m,
        "min_depth_m": config.min_depth_m,
    }
    digest = hashlib.sha256(json.dumps(head, sort_keys=True, default=str).encode())
    for item in items:
        digest.update(json.dumps(item.key_parts()).encode())
    return digest.hexdigest()


def _plan_shards(
    config: BuildConfig, rig_dict: Mapping[str, Any], items: Sequence[_Item]
) -> list[_ShardJob]:
    groups: dict[tuple[str, str], list[_Item]] = {}
    for item in items:
        groups.setdefault((item.split, item.category), []).append(item)
    jobs = []
    for split in SPLIT_NAMES:
        for category in CATEGORIES:
            members = sorted(groups.get((split, category), []), key=lambda i: i.sha256)
            size = int(config.shard_size)
            for k in range(0, len(members), size):
                chunk = tuple(members[k : k + size])
                jobs.append(
                    _ShardJob(
                        name=f"{split}/{category}-{k // size:05d}.h5",
                        split=split,
                        category=category,
                        items=chunk,
                        key=_plan_key(config, rig_dict, chunk),
                    )
                )
    return jobs


def _clean_stale(out: Path, jobs: Sequence[_ShardJob]) -> None:
    """Remove the manifest, temp files, and shards/states that are not in this plan."""
    from sedift_data.shards.manifest import MANIFEST_NAME

    (out / MANIFEST_NAME).unlink(missing_ok=True)
    planned = {j.name for j in jobs}
    for split in SPLIT_NAMES:
        for folder, suffix in ((out / split, ".h5"), (out / STATE_DIR / split, ".json")):
            if not folder.is_dir():
                continue
            for p in folder.iterdir():
                if p.name.endswith(".tmp"):
                    p.unlink(missing_ok=True)
                elif p.name.endswith(suffix) and f"{split}/{p.name[: -len(suffix)]}.h5" not in planned:
                    logger.info("removing %s (not in this build's plan)", p)
                    p.unlink(missing_ok=True)


class _Progress:
    """A tqdm bar (or nothing) fed from a queue the workers write to."""

    def __init__(self, total: int, *, enabled: bool, desc: str) -> None:
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, desc=desc, unit="capture", dynamic_ncols=True)

    def update(self, n: int) -> None:
        if self.bar is not None and n:
            self.bar.update(n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _drain(queue: Any, progress: _Progress, stop: threading.Event) -> None:
    import queue as queue_mod

    while True:
        try:
            n = queue.get(timeout=0.1)
        except queue_mod.Empty:
            if stop.is_set():
                return
            continue
        except (EOFError, OSError):
            return
        progress.update(int(n))


def _run_in_pool(
    pool: ProcessPoolExecutor | None,
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    *,
    in_flight: int,
) -> Iterator[Any]:
    """Results of ``fn(task)`` in completion order; bounded number of tasks in flight."""
    if pool is None:
        for task in tasks:
            yield fn(task)
        return
    pending: set[Future[Any]] = set()
    it = iter(tasks)
    try:
        for task in it:
            pending.add(pool.submit(fn, task))
            if len(pending) >= in_flight:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    yield fut.result()
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                yield fut.result()
    finally:
        for fut in pending:
            fut.cancel()


def build_dataset(config: BuildConfig, *, progress: bool = False) -> BuildSummary:
    """Build (or resume building) a dataset of registered RGB-thermal shards.

    Args:
        config: The options.
        progress: Show tqdm progress bars (stderr) over captures.

    Returns:
        A :class:`BuildSummary`; per-capture failures are in its ``rejects`` (and in
        ``rejects.csv``), never exceptions.

    Raises:
        InputNotFoundError: A capture folder, the labels CSV or the rig does not exist, or no
            capture is found.
        RigFileError: The rig cannot be read.
        DatasetError: The labels CSV is malformed, or every capture was rejected.
        WeatherRateLimitError: The weather service's hourly/daily limit was hit (rerun later;
            what was fetched is kept).
        WeatherUnavailableError: The weather service is unreachable.
    """
    from sedift_data.rig import read_rig
    from sedift_data.weather import WeatherClient, WeatherQuery

    t0 = time.perf_counter()
    out = Path(config.out).resolve()
    rig = read_rig(config.rig)
    rig_dict = rig.to_dict()
    labels = read_labels(config.labels) if config.labels else None
    refs = discover_captures(config.capture_dirs, labels=labels)
    n_workers = int(config.workers or os.cpu_count() or 1)
    rejects: list[Reject] = []

    ctx = multiprocessing.get_context("spawn")
    queue = ctx.Queue() if n_workers > 1 else None
    setup = _WorkerSetup(
        rig=rig_dict,
        out=os.fspath(out),
        out_hw=config.out_hw,
        plane_depth_m=config.plane_depth_m,
        min_depth_m=config.min_depth_m,
    )
    pool = None
    if n_workers > 1:
        pool = ProcessPoolExecutor(
            max_workers=n_workers, mp_context=ctx, initializer=_init_worker,
            initargs=(setup, queue),
        )
    else:
        _init_worker(setup, None, in_pool=False)
    stop = threading.Event()
    drainer = None
    bar: _Progress | None = None
    try:
        # 1. scan
        bar = _Progress(len(refs), enabled=progress, desc="scan")
        chunks = [refs[i : i + _SCAN_CHUNK] for i in range(0, len(refs), _SCAN_CHUNK)]
        scans: list[_Scan] = []
        for result in _run_in_pool(pool, _scan_chunk, chunks, in_flight=2 * n_workers):
            scans.extend(result)
            bar.update(len(result))
        bar.close()
        scans.sort(key=lambda s: s.ref.source)

        # 2. decide, assign, weather, plan
        candidates: list[tuple[_Scan, datetime, str, tuple[float, float, float | None], str]] = []
        seen: dict[str, str] = {}
        for scan in scans:
            src = scan.ref.source
            if scan.error is not None:
                rejects.append(Reject(source=src, reason="unreadable", detail=scan.error))
                continue
            if scan.sha256 in seen:
                rejects.append(
                    Reject(source=src, reason="duplicate", detail=f"same sha256 as {seen[scan.sha256]}")
                )
                continue
            seen[scan.sha256] = src
            if scan.ref.category is None:
                rejects.append(
                    Reject(
                        source=src,
                        reason="no-category",
                        detail="not under an urban/nature/object folder and not in the labels",
                    )
                )
                continue
            if scan.position is not None:
                pos, pos_source = scan.position, "capture"
            elif config.default_position is not None:
                pos, pos_source = (*config.default_position, None), "default"
            else:
                rejects.append(
                    Reject(source=src, reason="no-position",
                           detail="no GPS position; give --default-position LAT,LON")
                )
                continue
            when, time_source, bad = _resolve_time(scan, (pos[0], pos[1]), config.default_tz)
            if bad is not None or when is None:
                rejects.append(bad)  # type: ignore[arg-type]
                continue
            candidates.append((scan, when, time_source, pos, pos_source))

        client = WeatherClient(weather_config(config))
        try:
            stats = client.prefetch(
                [WeatherQuery(when, pos[0], pos[1]) for _, when, _, pos, _ in candidates]
            )
            for failure in getattr(stats, "failures", ()):
                logger.warning("weather: %s", failure)
            items: list[_Item] = []
            for scan, when, time_source, pos, pos_source in candidates:
                src = scan.ref.source
                try:
                    hist = client.history(when, pos[0], pos[1])
                except WeatherGapError as err:
                    rejects.append(Reject(source=src, reason="weather-gap", detail=str(err)))
                    continue
                except WeatherRateLimitError:
                    raise  # not the capture's fault: stop; a rerun resumes
                except WeatherUnavailableError as err:
                    rejects.append(
                        Reject(source=src, reason="weather-unavailable", detail=str(err))
                    )
                    continue
                key = scan.ref.group if config.group_by == "folder" else scan.sha256
                items.append(
                    _Item(
                        path=os.fspath(scan.ref.path),
                        source=src,
                        sha256=scan.sha256,
                        split=assign_split(key, config.split),
                        category=scan.ref.category,  # type: ignore[arg-type]
                        time_utc=when,
                        time_source=time_source,
                        lat=float(pos[0]),
                        lon=float(pos[1]),
                        alt_m=pos[2],
                        position_source=pos_source,
                        weather=np.asarray(hist.temp_c, dtype=np.float32),
                        weather_interpolated=np.asarray(hist.interpolated, dtype=bool),
                        weather_provider=str(hist.provider),
                        weather_cell=str(hist.cell),
                        weather_model=str(getattr(hist, "model", "")),
                    )
                )
            weather_requests = int(client.requests_made)
        finally:
            client.close()
        del scans, candidates
        jobs = _plan_shards(config, rig_dict, items)

        # 3. build
        out.mkdir(parents=True, exist_ok=True)
        _clean_stale(out, jobs)
        states: dict[str, dict[str, Any]] = {}
        todo = []
        for job in jobs:
            state = _finished_state(out, job)
            if state is None:
                todo.append(job)
            else:
                states[job.name] = state
        n_todo = sum(len(j.items) for j in todo)
        bar = _Progress(n_todo, enabled=progress, desc="build")
        if queue is not None:
            drainer = threading.Thread(target=_drain, args=(queue, bar, stop), daemon=True)
            drainer.start()
        else:
            _WORKER["callback"] = bar.update
        for state in _run_in_pool(pool, _build_shard, todo, in_flight=2 * n_workers):
            states[state["name"]] = state
        shards_built = len(todo)
    finally:
        stop.set()
        if drainer is not None:
            drainer.join(timeout=5)
        if bar is not None:
            bar.close()
        _WORKER.pop("callback", None)
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    # 4. rejects, then the manifest (last)
    from sedift_data.shards.manifest import ShardEntry, manifest_from_shards, write_manifest

    entries = []
    for state in states.values():
        rejects.extend(Reject(source=s, reason=r, detail=d) for s, r, d in state["rejects"])
        if state["entry"] is not None:
            entries.append(ShardEntry.from_dict(state["entry"]))
    write_rejects(out / REJECTS_NAME, rejects)
    counts: dict[str, dict[str, int]] = {}
    for e in entries:
        counts.setdefault(e.split, {}).setdefault(e.category, 0)
        counts[e.split][e.category] += e.count
    manifest_path = None
    if entries:
        manifest = manifest_from_shards(
            out, rig=rig_dict, build_options=config.content_options(), entries=entries
        )
        manifest_path = write_manifest(out, manifest)
    summary = BuildSummary(
        out=out,
        captures=len(refs),
        counts={s: dict(sorted(c.items())) for s, c in sorted(counts.items())},
        rejects=tuple(sorted(rejects)),
        shards_built=shards_built,
        shards_skipped=len(jobs) - shards_built,
        weather_requests=weather_requests,
        elapsed_s=time.perf_counter() - t0,
        manifest=manifest_path,
    )
    if manifest_path is None:
        raise DatasetError(
            f"every one of the {len(refs)} captures was rejected "
            f"({', '.join(f'{k}: {v}' for k, v in summary.reject_counts.items())}); "
            f"see {out / REJECTS_NAME}",
            path=out,
        )
    return summary

