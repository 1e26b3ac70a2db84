"""Rejected captures: why a capture is not in the dataset, and ``rejects.csv``.

Every capture the build finds ends either in a shard or in ``rejects.csv`` (columns
``source``, ``reason``, ``detail``), never silently lost. Reasons are short fixed codes
(:data:`REJECT_REASONS`); ``detail`` is the human-readable message.
"""

from __future__ import annotations

import csv
import io
import os
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from sedift_data.atomic import atomic_write_text

__all__ = [
    "REJECTS_NAME",
    "REJECT_REASONS",
    "Reject",
    "count_reasons",
    "read_rejects",
    "write_rejects",
]

REJECTS_NAME = "rejects.csv"

REJECT_REASONS: dict[str, str] = {
    "unreadable": "the file cannot be read (corrupt, truncated, empty or blank, not a FLIR file, "
    "bad pair)",
    "no-category": "neither a category folder nor the labels CSV (imports: --category-map) "
    "gives its category",
    "no-time": "no capture time (and none can be derived)",
    "no-time-zone": "a local capture time without a zone, no position zone and no --default-tz",
    "no-position": "no GPS position and no --default-position",
    "duplicate": "the same bytes (sha256) as another capture, which is kept",
    "weather-gap": "the 72-hour weather history has a gap too long to interpolate",
    "weather-unavailable": "the weather provider or store has no data for it",
    "registration": "the images do not fit the rig (size, aspect ratio, missing visible image)",
    "changed": "the file changed between scanning and building",
    # import-aligned (sedift_data.aligned)
    "unpaired": "an image with no partner of the other modality (same pair key)",
    "duplicate-key": "two files of one modality share a pair key (ambiguous pairing)",
    "dangling-link": "a symbolic link whose target is missing",
    "size-mismatch": "the two images differ in size and no rule reconciles them",
    "thermal-not-gray": "a 3-channel thermal image whose channels differ (not R = G = B)",
    "thermal-unit-mismatch": "the thermal file holds another unit than the dataset's",
    "split-list-missing": "an official split list names a pair that is not on disk",
    "split-conflict": "the official split lists put the pair in two splits",
    "not-in-split-list": "the official split does not place the pair",
}


@dataclass(frozen=True, kw_only=True, order=True)
class Reject:
    """One rejected capture.

    Attributes:
        source: The capture's source (see :class:`sedift_data.assemble.discover.CaptureRef`).
        reason: One of :data:`REJECT_REASONS`.
        detail: What exactly went wrong.
    """

    source: str
    reason: str
    detail: str = ""

    def __post_init__(self) -> None:
        if self.reason not in REJECT_REASONS:
            known = sorted(REJECT_REASONS)
            raise ValueError(f"unknown reject reason {self.reason!r}; known: {known}")

    def to_row(self) -> list[str]:
        """``[source, reason, detail]``."""
        return [self.source, self.reason, self.detail]


def count_reasons(rejects: Iterable[Reject]) -> dict[str, int]:
    """``{reason: count}``, sorted by reason."""
    return dict(sorted(Counter(r.reason for r in rejects).items()))


def write_rejects(path: str | os.PathLike[str], rejects: Iterable[Reject]) -> Path:
    """Write ``rejects.csv`` atomically, sorted by source then reason (header always written)."""
    p = Path(path)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(["source", "reason", "detail"])
    for r in sorted(rejects):
        writer.writerow(r.to_row())
    return atomic_write_text(p, buf.getvalue(), fsync=True)


def read_rejects(path: str | os.PathLike[str]) -> list[Reject]:
    """Read a ``rejects.csv`` written by :func:`write_rejects`."""
    with open(path, newline="", encoding="utf-8") as fh:
        return [
            Reject(source=row["source"], reason=row["reason"], detail=row.get("detail") or "")
            for row in csv.DictReader(fh)
        ]
