"""``verify_dataset``: check a dataset folder against its ``manifest.json``.

Every problem found is recorded (a :class:`Problem` in the :class:`VerifyReport`), never
raised: one bad shard does not hide the others. Checks, per shard listed in the manifest: the
file exists, its size and SHA-256 match, it opens with schema v1, its sample count, split,
category and image size match the manifest, its meta rows agree with its attributes; for the
whole folder: the manifest's schema version and totals, shards on disk the manifest does not
list, leftover ``*.tmp`` files (an interrupted write), and duplicate captures (same sha256).
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import pathlib
from collections.abc import Callable

from sedift_data.errors import DatasetError, InputNotFoundError, SediftError
from sedift_data.progress import tqdm_disable
from sedift_data.shards import _schema
from sedift_data.shards.dataset import find_shards
from sedift_data.shards.manifest import (
    MANIFEST_NAME,
    Manifest,
    ShardEntry,
    read_manifest,
    sha256_file,
)
from sedift_data.shards.reader import read_shard_info, read_shard_meta

__all__ = ["PROBLEM_KINDS", "Problem", "VerifyReport", "verify_dataset"]

log = logging.getLogger(__name__)

PROBLEM_KINDS = (
    "manifest",  # missing, unreadable, other schema version, wrong totals
    "missing",  # a listed shard is not on disk
    "size",  # file size differs from the manifest
    "checksum",  # sha256 differs from the manifest
    "schema",  # the shard does not open as schema v1
    "count",  # sample count differs from the manifest
    "layout",  # split/category/image size differ from the manifest or the path
    "meta",  # meta rows disagree with the shard's attributes
    "stray",  # a shard on disk the manifest does not list
    "tmp",  # a leftover temporary file
    "duplicate",  # the same capture (sha256) in several rows
)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Problem:
    """One thing wrong with the dataset.

    Attributes:
        kind: One of :data:`PROBLEM_KINDS`.
        path: The file concerned, relative to the data folder.
        message: What is wrong, with the expected and the found value.
    """

    kind: str
    path: str
    message: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.path}: {self.message}"


@dataclasses.dataclass(frozen=True, kw_only=True)
class VerifyReport:
    """What :func:`verify_dataset` found.

    Attributes:
        data_dir: The dataset folder.
        shards_checked: Shards opened (listed in the manifest and present).
        samples: Samples in the shards that opened.
        checksums: Whether the SHA-256 of every shard was computed.
        problems: Every problem found, in the order found.
    """

    data_dir: pathlib.Path
    shards_checked: int
    samples: int
    checksums: bool
    problems: tuple[Problem, ...]

    @property
    def ok(self) -> bool:
        """True when no problem was found."""
        return not self.problems

    def to_text(self) -> str:
        """A short human-readable report (the CLI prints it)."""
        lines = [
            f"dataset   {self.data_dir}",
            f"shards    {self.shards_checked} checked, {self.samples} samples"
            + ("" if self.checksums else " (checksums skipped)"),
        ]
        if self.ok:
            lines.append("result    OK")
        else:
            lines.append(f"result    {len(self.problems)} problem(s)")
            lines += [f"  {p}" for p in self.problems]
        return "\n".join(lines)


def verify_dataset(
    data_dir: str | os.PathLike[str],
    *,
    checksums: bool = True,
    on_shard: Callable[[str], None] | None = None,
    progress: bool | None = None,
) -> VerifyReport:
    """Check a dataset folder against its manifest; see the module docstring for the checks.

    Args:
        data_dir: The dataset folder (holding ``manifest.json``).
        checksums: Compute every shard's SHA-256 (reads every byte; ``False`` checks sizes only).
        on_shard: Called with each shard's relative path before it is checked.
        progress: A tqdm bar over the shards on stderr: None = only when it is a terminal,
            True = always, False = never (:mod:`sedift_data.progress`).

    Returns:
        The report; ``report.ok`` is False when any problem was found.

    Raises:
        InputNotFoundError: ``data_dir`` is not a folder.
    """
    root = pathlib.Path(data_dir)
    if not root.is_dir():
        raise InputNotFoundError("no such dataset folder", path=root)
    problems: list[Problem] = []

    def add(kind: str, path: str, message: str) -> None:
        problems.append(Problem(kind=kind, path=path, message=message))

    manifest: Manifest | None = None
    try:
        manifest = read_manifest(root)
    except InputNotFoundError:
        add("manifest", MANIFEST_NAME, "missing (the build did not finish?)")
    except DatasetError as err:
        add("manifest", MANIFEST_NAME, err.message)

    if manifest is not None:
        _check_manifest_header(root, manifest, add)
        entries: list[ShardEntry] = list(manifest.shards)
    else:
        entries = []

    checked = samples = 0
    seen_sha: dict[str, str] = {}
    from tqdm import tqdm  # lazy: keeps `import sedift_data...` cheap (CLI --help, workers)

    bar = tqdm(entries, desc="verify", unit="shard", disable=tqdm_disable(progress))
    for entry in bar:
        if on_shard is not None:
            on_shard(entry.path)
        n = _check_shard(root, entry, manifest, checksums, add, seen_sha)
        if n is not None:
            checked += 1
            samples += n

    listed = {e.path for e in entries}
    for shard in find_shards(root):
        rel = shard.relative_to(root).as_posix()
        if rel not in listed:
            add("stray", rel, "shard on disk but not in the manifest")
    for tmp in sorted(root.rglob(f"*{_schema.TMP_SUFFIX}")):
        add("tmp", tmp.relative_to(root).as_posix(), "leftover temporary file (interrupted write)")
    return VerifyReport(
        data_dir=root,
        shards_checked=checked,
        samples=samples,
        checksums=checksums,
        problems=tuple(problems),
    )


def _check_manifest_header(
    root: pathlib.Path, manifest: Manifest, add: Callable[[str, str, str], None]
) -> None:
    if manifest.schema_version not in _schema.READABLE_SCHEMA_VERSIONS:
        add(
            "manifest",
            MANIFEST_NAME,
            f"schema version {manifest.schema_version}, expected one of "
            f"{_schema.READABLE_SCHEMA_VERSIONS}",
        )
    stored = json.loads((root / MANIFEST_NAME).read_text(encoding="utf-8"))
    if stored.get("total") != manifest.total:
        add("manifest", MANIFEST_NAME,
            f"total {stored.get('total')} but the shards listed hold {manifest.total}")
    if stored.get("totals") != manifest.totals():
        add("manifest", MANIFEST_NAME, "totals do not add up to the shards listed")


def _check_shard(
    root: pathlib.Path,
    entry: ShardEntry,
    manifest: Manifest | None,
    checksums: bool,
    add: Callable[[str, str, str], None],
    seen_sha: dict[str, str],
) -> int | None:
    path = root / entry.path
    rel = entry.path
    if not path.is_file():
        add("missing", rel, "listed in the manifest but not on disk")
        return None
    size = path.stat().st_size
    if size != entry.bytes:
        add("size", rel, f"{size} bytes, manifest says {entry.bytes}")
    if checksums:
        digest = sha256_file(path)
        if digest != entry.sha256:
            add("checksum", rel, f"sha256 {digest[:12]}..., manifest says {entry.sha256[:12]}...")
    try:
        info = read_shard_info(path)
        meta = read_shard_meta(info)
    except SediftError as err:
        add("schema", rel, err.message)
        return None
    if info.count != entry.count:
        add("count", rel, f"{info.count} samples, manifest says {entry.count}")
    parts = pathlib.PurePosixPath(rel).parts
    expected_split = parts[0] if len(parts) == 2 else None
    expected_category = parts[-1].split("-", 1)[0]
    for what, found, listed, by_path in (
        ("split", info.split, entry.split, expected_split),
        ("category", info.category, entry.category, expected_category),
    ):
        if found != listed:
            add("layout", rel, f"{what} {found!r}, manifest says {listed!r}")
        elif by_path is not None and found != by_path:
            add("layout", rel, f"{what} {found!r} but the path says {by_path!r}")
    if manifest is not None and (info.height, info.width) != (manifest.height, manifest.width):
        add("layout", rel, f"images {info.height}x{info.width}, manifest says "
            f"{manifest.height}x{manifest.width}")
    for column, value in (("split", info.split), ("category", info.category)):
        bad = int((meta[column] != value).sum())
        if bad:
            add("meta", rel, f"{bad} row(s) with {column} other than {value!r}")
    for row, sha in enumerate(meta["sha256"]):
        if not sha:
            continue
        where = f"{rel}#{row}"
        if sha in seen_sha:
            add("duplicate", rel, f"row {row} has the sha256 of {seen_sha[sha]}")
        else:
            seen_sha[sha] = where
    return info.count
