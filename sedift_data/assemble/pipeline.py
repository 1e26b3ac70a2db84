"""``build_dataset``: capture folders -> registered HDF5 shards, ``manifest.json``, ``rejects.csv``.

Phases:

1. **Discover** the captures (:mod:`.discover`), start the workers (:mod:`.executor`: a local
   process pool, or Dask), and **scan** each capture cheaply in the workers (metadata, sha256,
   no visible decode; :func:`.tasks.scan_chunk`).
2. In the driver (:mod:`.accept`): reject what cannot be used (unreadable, no category, no
   time, no position, duplicate content), assign splits (:mod:`.splits`), **prefetch the
   weather in one batch** (one request per span), look up every capture's 72-hour history
   from the store (weather gaps are rejected here), and **plan the shards** (:mod:`.plan`):
   per split and category, captures sorted by sha256, ``shard_size`` per shard. The plan is a
   pure function of the input set and the options.
3. **Build**: the unit of work is a **capture**, so N workers stay busy to the end whatever
   the shard sizes. Each task reads, registers and compresses one capture
   (:func:`.tasks.build_capture`); the driver stores the results in plan order and publishes
   each shard atomically, then its state file ``.build/<split>/<name>.json`` (build key,
   checksum, count, rejects) (:mod:`.assembly`, :mod:`.state`). A rerun skips a shard whose
   state has the planned key and whose file still has the recorded checksum and count. The
   manifest is removed when a build starts and written last, so a build killed at any moment
   resumes to exactly the dataset an uninterrupted build gives; the bytes do not depend on
   the number of workers or on where they ran.
4. ``rejects.csv`` (atomic), then ``manifest.json`` (atomic, last).

Memory stays bounded: the driver keeps one small record per capture (a few hundred bytes with
its weather vector) and at most 4 x workers encoded samples (about 1.3 MB each with gzip); a
worker holds one capture.
"""

from __future__ import annotations

import logging
import math
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sedift_data.assemble.accept import attach_weather, decide
from sedift_data.assemble.assembly import assemble_shards, build_targets, collect_states
from sedift_data.assemble.config import MAX_EXIT_STATUS, BuildConfig, BuildSummary, weather_config
from sedift_data.assemble.discover import CaptureRef, discover_captures, read_labels
from sedift_data.assemble.executor import Executor, open_executor
from sedift_data.assemble.plan import DATASET_VERSION, BuildSetup, Scan, plan_shards
from sedift_data.assemble.rejects import REJECTS_NAME, Reject, write_rejects
from sedift_data.assemble.state import exclusive, resume_plan
from sedift_data.assemble.tasks import build_capture, scan_chunk
from sedift_data.errors import DatasetError
from sedift_data.progress import tqdm_disable
from sedift_data.rig import read_rig
from sedift_data.shards.codecs import codec_filters
from sedift_data.shards.manifest import manifest_from_shards, write_manifest

__all__ = ["MAX_EXIT_STATUS", "BuildConfig", "BuildSummary", "build_dataset", "weather_config"]

logger = logging.getLogger(__name__)

_SCAN_CHUNK = 16


def _bar(total: int, *, progress: bool | None, desc: str) -> tqdm[Any]:
    """A tqdm bar over captures (:mod:`sedift_data.progress`: None = on a terminal only)."""
    return tqdm(
        total=total, desc=desc, unit="capture", dynamic_ncols=True, disable=tqdm_disable(progress)
    )


def build_dataset(config: BuildConfig, *, progress: bool | None = None) -> BuildSummary:
    """Build (or resume building) a dataset of registered RGB-thermal shards.

    Args:
        config: The options.
        progress: tqdm bars over captures on stderr: None = only when it is a terminal,
            True = always, False = never (:mod:`sedift_data.progress`). Finished shards are
            also logged at INFO, one line each.

    Returns:
        A :class:`BuildSummary`; per-capture failures are in its ``rejects`` (and in
        ``rejects.csv``), never exceptions.

    Raises:
        InputNotFoundError: A capture folder, the labels CSV or the rig does not exist, or no
            capture is found.
        RigFileError: The rig cannot be read.
        DatasetError: The labels CSV is malformed, or every capture was rejected.
        MissingDependencyError: ``compression`` zstd/lz4 without hdf5plugin, or a Dask
            ``scheduler`` without dask.distributed.
        SediftError: The Dask scheduler cannot be reached, or the workers keep dying.
        WeatherRateLimitError: The weather service's hourly/daily limit was hit (rerun later;
            what was fetched is kept).
        WeatherUnavailableError: The weather service is unreachable.
    """
    t0 = time.perf_counter()
    out = Path(config.out).resolve()
    rig = read_rig(config.rig)
    codec_filters(config.compression)  # a missing plugin fails now, not in every task
    setup = BuildSetup(
        rig=rig.to_dict(),
        out_hw=config.out_hw,
        plane_depth_m=config.plane_depth_m,
        min_depth_m=config.min_depth_m,
        compression=config.compression,
        reduced_visible=config.reduced_visible,
    )
    labels = read_labels(config.labels) if config.labels else None
    refs = discover_captures(config.capture_dirs, labels=labels)
    out.mkdir(parents=True, exist_ok=True)
    with exclusive(out), open_executor(
        config.scheduler, workers=config.workers, max_useful=len(refs)
    ) as executor:
        executor.warm(["sedift_data.assemble.tasks"])
        return _build(config, executor, out=out, setup=setup, refs=refs, progress=progress, t0=t0)


def _scan(executor: Executor, refs: list[CaptureRef], progress: bool | None) -> list[Scan]:
    bar = _bar(len(refs), progress=progress, desc="scan")
    chunk = max(1, min(_SCAN_CHUNK, math.ceil(len(refs) / (4 * executor.workers))))
    chunks = [refs[i : i + chunk] for i in range(0, len(refs), chunk)]
    scans: list[Scan] = []
    try:
        for result in executor.imap(scan_chunk, chunks):
            scans.extend(result)
            bar.update(len(result))
    finally:
        bar.close()
    scans.sort(key=lambda s: s.ref.source)
    return scans


def _build(
    config: BuildConfig,
    executor: Executor,
    *,
    out: Path,
    setup: BuildSetup,
    refs: list[CaptureRef],
    progress: bool | None,
    t0: float,
) -> BuildSummary:
    rejects: list[Reject] = []
    # 1-2. scan, decide, assign, weather, plan
    scans = _scan(executor, refs, progress)
    candidates = decide(scans, config, rejects)
    items, weather_requests = attach_weather(candidates, config, rejects)
    del scans, candidates  # keep the driver's memory to one record per capture
    jobs = plan_shards(setup, items, shard_size=int(config.shard_size))

    # 3. build
    states, todo = resume_plan(out, jobs)
    bar = _bar(sum(len(j.items) for j in todo), progress=progress, desc="build")
    try:
        targets = build_targets(setup, todo)
        for state in assemble_shards(executor, build_capture, out, targets, on_item=bar.update):
            states[state["name"]] = state
            # one line per shard for logs (the bar is for a terminal)
            logger.info("built %s (%d of %d shards)", state["name"], len(states), len(jobs))
    finally:
        bar.close()

    # 4. rejects, then the manifest (last)
    entries, counts = collect_states(states, rejects)
    write_rejects(out / REJECTS_NAME, rejects)
    manifest_path = None
    if entries:
        options = {**config.content_options(), "dataset_version": DATASET_VERSION}
        manifest = manifest_from_shards(
            out, rig=setup.rig, build_options=options, entries=entries
        )
        manifest_path = write_manifest(out, manifest)
    summary = BuildSummary(
        out=out,
        captures=len(refs),
        counts={s: dict(sorted(c.items())) for s, c in sorted(counts.items())},
        rejects=tuple(sorted(rejects)),
        shards_built=len(todo),
        shards_skipped=len(jobs) - len(todo),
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
