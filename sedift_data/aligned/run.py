"""``import_aligned``: a pre-aligned RGB-thermal dataset -> HDF5 shards, like build-dataset.

Phases (the dataset layout, resume and publication are build-dataset's):

1. **Discover** the pairs (a profile, or the generic ``--rgb/--thermal`` globs, or a CSV):
   unpaired files, duplicate keys and dangling links become rejects.
2. **Scan** every pair: read both files, sha256 (duplicates of content are rejected), the
   thermal unit from the header; the dataset's unit is the most common one (or the one
   asked for) and pairs holding another are rejected.
3. **Assign** splits (:mod:`.splits`) and the category, then **plan the shards** as
   build-dataset does: per split and category, pairs sorted by sha256, ``shard_size`` per
   shard, ``<split>/<category>-NNNNN.h5``, each with a build key.
4. **Build** each shard not already finished: one task per pair (:func:`~.task.encode_pair`:
   :func:`~.task.import_pair` + encoding) on the executor (a local process pool of
   ``workers``, or Dask with ``scheduler``), the shard assembled by this process from the
   results in plan order (:func:`sedift_data.assemble.assembly.assemble_shards`).
5. ``rejects.csv``, then ``manifest.json`` last. ``check=True`` stops after decoding every
   pair (no file written).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from sedift_data.aligned._build_state import exclusive, resume_plan
from sedift_data.aligned.config import ImportConfig, ImportSummary
from sedift_data.aligned.generic import discover_csv, discover_generic
from sedift_data.aligned.images import peek_thermal_unit
from sedift_data.aligned.pairing import Discovery, dangling_links
from sedift_data.aligned.profiles import apply_split_lists, discover_profile
from sedift_data.aligned.splits import SplitMode, assign_pair_split
from sedift_data.aligned.task import (
    ImportOptions,
    ImportShardJob,
    PairTask,
    encode_pair,
    import_pair,
    pair_sha256,
    read_pair_bytes,
    shard_attrs_json,
    shard_target,
    task_key_parts,
)
from sedift_data.assemble.assembly import assemble_shards, collect_states
from sedift_data.assemble.executor import open_executor
from sedift_data.assemble.rejects import REJECTS_NAME, Reject, write_rejects
from sedift_data.assemble.splits import SPLIT_NAMES
from sedift_data.errors import DatasetError, InputNotFoundError
from sedift_data.progress import tqdm_disable
from sedift_data.shards._schema import CATEGORIES
from sedift_data.shards.manifest import manifest_from_shards, write_manifest

__all__ = ["ImportConfig", "ImportSummary", "import_aligned"]  # the first two from .config

_LIST_REASONS = ("split-list-missing", "split-conflict")


def _discover(config: ImportConfig, root: Path) -> Discovery:
    disc = _discover_layout(config, root)
    if config.split_lists:
        disc = apply_split_lists(disc, root, config.src, config.split_lists)
    return disc


def _discover_layout(config: ImportConfig, root: Path) -> Discovery:
    if config.profile is not None:
        return discover_profile(config.profile, root, config.src)
    if not root.is_dir():
        raise InputNotFoundError("source folder not found", path=config.src)
    if config.pair_by == "csv":
        return discover_csv(root, config.src, Path(str(config.pairs_csv)))
    return discover_generic(root, config.src, rgb_glob=str(config.rgb_glob),
                            thermal_glob=str(config.thermal_glob), pair_by=config.pair_by,
                            key_regex=config.key_regex)


def _category(ref: Any, config: ImportConfig) -> str:
    """The CSV's category, else the mapped value of ``category_from``, else ``category``."""
    if ref.category:
        return str(ref.category)
    if config.category_from is not None:
        value = str(getattr(ref, config.category_from) or "")
        return dict(config.category_map).get(value, f"{config.category_from}={value!r}")
    return config.category


def _bar(total: int, desc: str, progress: bool | None) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit="pair", disable=tqdm_disable(progress),
                dynamic_ncols=True)


def _plan_key(options: ImportOptions, attrs_json: str, items: Sequence[PairTask]) -> str:
    from sedift_data import __version__
    from sedift_data.shards._schema import SCHEMA_VERSION

    head = {"schema": SCHEMA_VERSION, "sedift": __version__, "tool": "import-aligned",
            "options": options.key_parts(), "attrs": attrs_json}
    digest = hashlib.sha256(json.dumps(head, sort_keys=True, default=str).encode())
    for item in items:
        digest.update(json.dumps(task_key_parts(item)).encode())
    return digest.hexdigest()


def _plan(tasks: Sequence[PairTask], *, shard_size: int, out: Path, attrs_json: str
          ) -> list[ImportShardJob]:
    groups: dict[tuple[str, str], list[PairTask]] = {}
    for t in tasks:
        groups.setdefault((t.split, t.category), []).append(t)
    jobs = []
    for split in SPLIT_NAMES:
        for category in CATEGORIES:
            members = sorted(groups.get((split, category), []), key=lambda t: t.sha256)
            for k in range(0, len(members), shard_size):
                chunk = tuple(members[k : k + shard_size])
                jobs.append(ImportShardJob(
                    name=f"{split}/{category}-{k // shard_size:05d}.h5", split=split,
                    category=category, items=chunk, out=os.fspath(out), attrs_json=attrs_json,
                    key=_plan_key(chunk[0].options, attrs_json, chunk)))
    return jobs


def import_aligned(config: ImportConfig, *, progress: bool | None = None, check: bool = False
                   ) -> ImportSummary:
    """Import (or resume importing) a pre-aligned dataset; see the module docstring.

    Args:
        config: The options.
        progress: tqdm bars on stderr: None = only when stderr is a terminal, True = always,
            False = never (:mod:`sedift_data.progress`).
        check: Dry run: read and decode every pair, write nothing.

    Returns:
        An :class:`ImportSummary`; per-pair failures are its ``rejects`` (and ``rejects.csv``).

    Raises:
        InputNotFoundError: The source folder (or CSV) does not exist, or holds no pair.
        DatasetError: The official split is asked for a layout without one, a split list
            names a missing file (named, among the rejects, as ``split-list-missing``), every
            pair was rejected, or another import is writing ``out``.
    """
    t0 = time.perf_counter()
    root = Path(config.src)
    out = Path(config.out).resolve()
    disc = _discover(config, root)
    split_mode: SplitMode = config.split or (
        "official" if any(p.official_split for p in disc.pairs) else "hash")
    if split_mode != "hash" and not any(p.official_split for p in disc.pairs):
        raise DatasetError(f"{config.mode} gives no official split here; use --split hash",
                           path=config.src)
    rejects = [r for r in disc.rejects if split_mode != "hash" or r.reason not in _LIST_REASONS]
    rejects += dangling_links(root, config.src, known=[r.source for r in rejects])
    if not disc.pairs:
        raise InputNotFoundError(f"no {config.mode} pair found ({len(rejects)} file(s) "
                                 "rejected: unpaired or unreadable)", path=config.src)

    # scan: bytes, sha256, unit from the header, content duplicates
    scanned: list[tuple[Any, str, str, str, str | None]] = []
    seen: dict[str, str] = {}
    bar = _bar(len(disc.pairs), "scan", progress)
    for ref in disc.pairs:
        bar.update(1)
        try:
            rgb_b, th_b = read_pair_bytes(ref)
        except OSError as err:
            rejects.append(Reject(source=ref.thermal_source, reason="unreadable",
                                  detail=f"{err.filename}: {err.strerror or err}"))
            continue
        a, b, sha = pair_sha256(rgb_b, th_b, ref.layout)
        if sha in seen:
            rejects.append(Reject(source=ref.thermal_source, reason="duplicate",
                                  detail=f"same bytes as {seen[sha]}"))
            continue
        seen[sha] = ref.thermal_source
        unit = peek_thermal_unit(th_b, counts_to_celsius=config.counts_to_celsius is not None)
        scanned.append((ref, a, b, sha, unit))
    bar.close()
    units = Counter(u for *_, u in scanned if u is not None)
    if config.thermal_unit != "auto":
        unit = config.thermal_unit
    elif units:
        unit = sorted(units.items(), key=lambda kv: (-kv[1], kv[0]))[0][0]
    else:
        unit = "celsius"  # only float TIFFs (headers that do not say): temperatures

    options = ImportOptions(dataset=config.dataset or config.profile or root.resolve().name,
                            profile=config.mode, geometry=config.geometry, thermal_unit=unit,
                            counts_to_celsius=config.counts_to_celsius,
                            gray_tolerance=config.gray_tolerance)
    tasks = []
    for ref, a, b, sha, _ in scanned:
        split = assign_pair_split(ref, sha, mode=split_mode, fractions=config.fractions)
        if split is None:
            rejects.append(Reject(source=ref.thermal_source, reason="not-in-split-list",
                                  detail="the official split does not place this pair"))
            continue
        category = _category(ref, config)
        if category not in CATEGORIES:
            rejects.append(Reject(source=ref.thermal_source, reason="no-category",
                                  detail=f"category {category!r} is not one of {CATEGORIES}"))
            continue
        tasks.append(PairTask(ref=ref, rgb_sha256=a, thermal_sha256=b, sha256=sha, split=split,
                              category=category, options=options))
    attrs_json = shard_attrs_json(options)
    jobs = _plan(tasks, shard_size=int(config.shard_size), out=out, attrs_json=attrs_json)
    common = {"out": out, "pairs_found": len(disc.pairs), "unpaired_rgb": disc.unpaired_rgb,
              "unpaired_thermal": disc.unpaired_thermal, "thermal_unit": unit}
    if check:
        return _check(jobs, rejects, progress=progress, t0=t0, common=common)
    out.mkdir(parents=True, exist_ok=True)
    with exclusive(out):
        return _build(jobs, rejects, config=config, out=out, progress=progress, t0=t0,
                      common=common)


def _check(jobs: Sequence[ImportShardJob], rejects: list[Reject], *, progress: bool | None,
           t0: float, common: Mapping[str, Any]) -> ImportSummary:
    counts: dict[str, dict[str, int]] = {}
    bar = _bar(sum(len(j.items) for j in jobs), "check", progress)
    for job in jobs:
        for task in job.items:
            result = import_pair(task)
            bar.update(1)
            if isinstance(result, Reject):
                rejects.append(result)
            else:
                counts.setdefault(task.split, {}).setdefault(task.category, 0)
                counts[task.split][task.category] += 1
    bar.close()
    return ImportSummary(counts=_sorted(counts), rejects=tuple(sorted(rejects)), shards_built=0,
                         shards_skipped=0, elapsed_s=time.perf_counter() - t0, manifest=None,
                         checked=True, **common)


def _sorted(counts: dict[str, dict[str, int]]) -> dict[str, dict[str, int]]:
    return {s: dict(sorted(c.items())) for s, c in sorted(counts.items())}


def _build(jobs: Sequence[ImportShardJob], rejects: list[Reject], *, config: ImportConfig,
           out: Path, progress: bool | None, t0: float, common: Mapping[str, Any]) -> ImportSummary:
    states, todo = resume_plan(out, jobs)
    n_pairs = sum(len(j.items) for j in todo)
    bar = _bar(n_pairs, "import", progress)
    try:
        if todo:
            with open_executor(
                config.scheduler, workers=config.workers, max_useful=n_pairs
            ) as executor:
                targets = [shard_target(job) for job in todo]
                for state in assemble_shards(
                    executor, encode_pair, out, targets, on_item=bar.update, key_prefix="import"
                ):
                    states[state["name"]] = state
    finally:
        bar.close()
    entries, counts = collect_states(states, rejects)
    write_rejects(out / REJECTS_NAME, rejects)
    manifest_path = None
    if entries:
        attrs = json.loads(jobs[0].attrs_json)
        manifest = manifest_from_shards(out, rig=attrs["rig"],
                                        build_options=config.content_options(), entries=entries)
        manifest_path = write_manifest(out, manifest)
    summary = ImportSummary(counts=_sorted(counts), rejects=tuple(sorted(rejects)),
                            shards_built=len(todo), shards_skipped=len(jobs) - len(todo),
                            elapsed_s=time.perf_counter() - t0, manifest=manifest_path, **common)
    if manifest_path is None:
        detail = ", ".join(f"{k}: {v}" for k, v in summary.reject_counts.items())
        raise DatasetError(f"every pair was rejected ({detail}); see {out / REJECTS_NAME}",
                           path=out)
    return summary

