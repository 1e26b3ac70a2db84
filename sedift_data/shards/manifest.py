"""``<data>/manifest.json``: the table of contents of a finished dataset.

The build writes it atomically and LAST, so its presence means "every shard listed is
complete". It records the schema version, the tool version, the rig, the build options, each
shard (path relative to the data folder, split, category, count, size, sha256 of the file)
and the totals per split, per category and per split/category.

Example (what a build does once every shard is published)::

    manifest = manifest_from_shards(data_dir, rig=rig.to_dict(), build_options=config.to_dict())
    write_manifest(data_dir, manifest)
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import pathlib
from collections.abc import Iterable, Mapping
from typing import Any

from sedift_data import __version__
from sedift_data.atomic import atomic_write_text
from sedift_data.errors import DatasetError, InputNotFoundError
from sedift_data.serde import from_mapping, to_jsonable
from sedift_data.shards import _schema
from sedift_data.shards._layout import MANIFEST_NAME, find_shards
from sedift_data.shards.reader import read_shard_info

__all__ = [
    "MANIFEST_NAME",
    "Manifest",
    "ShardEntry",
    "manifest_from_shards",
    "read_manifest",
    "sha256_file",
    "shard_entry",
    "write_manifest",
]

MANIFEST_FORMAT = "sedift-dataset"
_DERIVED_KEYS = ("format", "total", "totals")  # written for readers, derived on reading


def sha256_file(path: str | os.PathLike[str]) -> str:
    """Hex SHA-256 of a file's bytes (``hashlib.file_digest``: read in chunks, memory bounded)."""
    with open(path, "rb") as fh:
        return hashlib.file_digest(fh, "sha256").hexdigest()


@dataclasses.dataclass(frozen=True, kw_only=True)
class ShardEntry:
    """One shard in the manifest.

    Attributes:
        path: Relative to the data folder, POSIX separators (``train/urban-00000.h5``).
        split: ``train``/``val``/``test``.
        category: ``urban``/``nature``/``object``.
        count: Samples in the shard.
        bytes: File size in bytes.
        sha256: Hex SHA-256 of the file's bytes.
    """

    path: str
    split: str
    category: str
    count: int
    bytes: int
    sha256: str

    def __post_init__(self) -> None:
        if self.split not in _schema.SPLITS:
            raise ValueError(f"shard {self.path}: unknown split {self.split!r}")
        if self.category not in _schema.CATEGORIES:
            raise ValueError(f"shard {self.path}: unknown category {self.category!r}")
        if self.count < 0 or self.bytes < 0:
            raise ValueError(f"shard {self.path}: negative count or size")
        if pathlib.PurePosixPath(self.path).is_absolute() or ".." in self.path.split("/"):
            raise ValueError(f"shard path {self.path!r} must be relative to the data folder")

    def to_dict(self) -> dict[str, Any]:
        """The JSON form."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ShardEntry:
        """Inverse of :meth:`to_dict`.

        Raises:
            ValueError: On an unknown or missing key, a wrongly typed or an invalid value.
        """
        return from_mapping(cls, data)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Manifest:
    """The whole manifest; ``totals`` are derived from ``shards``.

    Attributes:
        schema_version: Shard schema version of every shard.
        sedift_version: Version of the tool that built the dataset.
        rig: The rig dict (rig-file JSON) the shards were registered with.
        build_options: The build's options (its config's ``to_dict()``), for reproducibility.
        shards: The shards, sorted by path.
        height: Image height H of every shard.
        width: Image width W of every shard.
    """

    schema_version: int
    sedift_version: str
    rig: dict[str, Any]
    build_options: dict[str, Any]
    shards: tuple[ShardEntry, ...]
    height: int
    width: int

    def __post_init__(self) -> None:
        paths = [s.path for s in self.shards]
        if len(set(paths)) != len(paths):
            raise ValueError("a shard is listed twice in the manifest")
        object.__setattr__(self, "shards", tuple(sorted(self.shards, key=lambda s: s.path)))

    @property
    def total(self) -> int:
        """Samples in the dataset."""
        return sum(s.count for s in self.shards)

    def totals(self) -> dict[str, dict[str, int]]:
        """``{"split": {...}, "category": {...}, "split_category": {"train/urban": n}}``."""
        out: dict[str, dict[str, int]] = {"split": {}, "category": {}, "split_category": {}}
        for s in self.shards:
            out["split"][s.split] = out["split"].get(s.split, 0) + s.count
            out["category"][s.category] = out["category"].get(s.category, 0) + s.count
            key = f"{s.split}/{s.category}"
            out["split_category"][key] = out["split_category"].get(key, 0) + s.count
        return {k: dict(sorted(v.items())) for k, v in out.items()}

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (with ``total`` and ``totals`` written out for readers)."""
        # hand-written: a format tag and the derived totals sit between the fields
        return {
            "format": MANIFEST_FORMAT,
            "schema_version": self.schema_version,
            "sedift_version": self.sedift_version,
            "height": self.height,
            "width": self.width,
            "total": self.total,
            "totals": self.totals(),
            "shards": [s.to_dict() for s in self.shards],
            "rig": self.rig,
            "build_options": self.build_options,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Manifest:
        """Inverse of :meth:`to_dict` (the stored totals are not trusted: they are derived).

        A missing or null ``rig`` or ``build_options`` reads as ``{}``.

        Raises:
            ValueError: On an unknown or missing key, a wrongly typed or an invalid value.
        """
        sections = {k: data.get(k) or {} for k in ("rig", "build_options")}
        return from_mapping(cls, {**data, **sections}, ignore=_DERIVED_KEYS)


def shard_entry(data_dir: str | os.PathLike[str], shard: str | os.PathLike[str]) -> ShardEntry:
    """The manifest entry of one published shard (reads its header and hashes its bytes).

    Raises:
        InputNotFoundError: The shard is missing.
        ShardSchemaError: The shard is malformed or of another schema version.
    """
    data_dir = pathlib.Path(data_dir)
    shard = pathlib.Path(shard)
    if not shard.is_absolute():
        shard = data_dir / shard
    info = read_shard_info(shard)
    return ShardEntry(
        path=shard.relative_to(data_dir).as_posix(),
        split=info.split,
        category=info.category,
        count=info.count,
        bytes=shard.stat().st_size,
        sha256=sha256_file(shard),
    )


def manifest_from_shards(
    data_dir: str | os.PathLike[str],
    *,
    rig: Mapping[str, Any],
    build_options: Mapping[str, Any],
    shards: Iterable[str | os.PathLike[str]] | None = None,
    entries: Iterable[ShardEntry] | None = None,
) -> Manifest:
    """Make the manifest of a data folder.

    Args:
        data_dir: The dataset folder.
        rig: The rig dict.
        build_options: The build's options (JSON-able).
        shards: Shard paths to list; ``None`` (and no ``entries``) lists every ``<split>/*.h5``.
        entries: Entries already computed (e.g. by workers, with :func:`shard_entry`), used
            instead of hashing again.

    Raises:
        DatasetError: No shard, or the shards have different image sizes.
    """
    data_dir = pathlib.Path(data_dir)
    if entries is None:
        paths = find_shards(data_dir) if shards is None else list(shards)
        entries = [shard_entry(data_dir, p) for p in paths]
    entries = list(entries)
    if not entries:
        raise DatasetError("no shards to list in the manifest", path=data_dir)
    sizes = {(i.height, i.width) for i in (read_shard_info(data_dir / e.path) for e in entries)}
    if len(sizes) != 1:
        raise DatasetError(f"shards have different image sizes {sorted(sizes)}", path=data_dir)
    (height, width), = sizes
    return Manifest(
        schema_version=_schema.SCHEMA_VERSION,
        sedift_version=__version__,
        rig=dict(rig),
        build_options=dict(build_options),
        shards=tuple(entries),
        height=height,
        width=width,
    )


def write_manifest(data_dir: str | os.PathLike[str], manifest: Manifest) -> pathlib.Path:
    """Write ``<data_dir>/manifest.json`` atomically (temp file, fsync, ``os.replace``)."""
    path = pathlib.Path(data_dir) / MANIFEST_NAME
    text = json.dumps(manifest.to_dict(), indent=2, sort_keys=False) + "\n"
    return atomic_write_text(path, text, fsync=True)


def read_manifest(data_dir: str | os.PathLike[str]) -> Manifest:
    """Read ``<data_dir>/manifest.json`` (or the given ``manifest.json`` file).

    Raises:
        InputNotFoundError: There is no manifest.
        DatasetError: It is not JSON, not a sedift manifest, or malformed.
    """
    path = pathlib.Path(data_dir)
    if path.is_dir():
        path = path / MANIFEST_NAME
    if not path.is_file():
        raise InputNotFoundError("no manifest.json (the build has not finished?)", path=path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DatasetError(f"manifest is not valid JSON ({err})", path=path) from None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT:
        raise DatasetError(f"not a sedift manifest (format != {MANIFEST_FORMAT!r})", path=path)
    try:
        return Manifest.from_dict(data)
    except (KeyError, TypeError, ValueError) as err:
        raise DatasetError(f"malformed manifest ({type(err).__name__}: {err})", path=path) from None
