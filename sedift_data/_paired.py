"""The paired-file layout (design.md section 6): rgb/NAME.(jpg|png), thermal/NAME.(tiff|png), pairs.csv."""

from __future__ import annotations

from pathlib import Path
from typing import Any

PAIRS_CSV = "pairs.csv"


def is_paired_folder(folder: Path) -> bool:
    """True when ``folder`` holds ``pairs.csv``, ``rgb/`` and ``thermal/``."""
    return (folder / PAIRS_CSV).is_file() and (folder / "rgb").is_dir() and (folder / "thermal").is_dir()


def is_paired_member(path: Path) -> bool:
    """True when ``path`` is ``<folder>/(rgb|thermal)/NAME.ext`` of a paired folder."""
    return path.parent.name in ("rgb", "thermal") and is_paired_folder(path.parent.parent)


def list_pairs(folder: Path) -> list[Any]:
    """The pairs of a paired folder (being implemented: lists nothing yet)."""
    return []


def read_pair(path: Path, *, decode_visible: bool = True) -> Any:
    """Read one pair (being implemented)."""
    from sedift_data.errors import CaptureFormatError

    raise CaptureFormatError("the paired layout reader is not available yet", path=path)
