"""One capture: a visible image, raw thermal counts and temperatures, time, position, parameters.

A :class:`Capture` comes from a FLIR radiometric JPEG/FFF file (:mod:`sedift_data.flir`) or from
one pair of the paired-file layout (``rgb/NAME.jpg`` + ``thermal/NAME.tiff`` + ``pairs.csv``,
design.md section 6). :func:`read_capture` reads either; :func:`find_captures` lists the
candidates under a folder (reading decides whether a candidate is usable).
"""

from __future__ import annotations

import logging
import math
import os
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from sedift_data.errors import InputNotFoundError
from sedift_data.radiometry import RadiometricParams

__all__ = [
    "CameraMeta",
    "Capture",
    "CaptureCandidate",
    "PipInfo",
    "Position",
    "find_captures",
    "read_capture",
]

logger = logging.getLogger(__name__)

TimeSource = Literal["flir-camerainfo", "exif", "csv"]
FLIR_SUFFIXES = (".jpg", ".jpeg", ".fff")


@dataclass(frozen=True)
class Position:
    """A WGS84 position: signed decimal degrees (south and west negative), altitude in metres."""

    lat: float
    lon: float
    alt_m: float | None = None

    def __post_init__(self) -> None:
        lat, lon = float(self.lat), float(self.lon)
        if not (math.isfinite(lat) and -90.0 <= lat <= 90.0):
            raise ValueError(f"latitude must be in [-90, 90], got {self.lat}")
        if not (math.isfinite(lon) and -180.0 <= lon <= 180.0):
            raise ValueError(f"longitude must be in [-180, 180], got {self.lon}")
        object.__setattr__(self, "lat", lat)
        object.__setattr__(self, "lon", lon)
        if self.alt_m is not None:
            alt = float(self.alt_m)
            if not math.isfinite(alt):
                raise ValueError(f"altitude must be finite or None, got {self.alt_m}")
            object.__setattr__(self, "alt_m", alt)


@dataclass(frozen=True, kw_only=True)
class CameraMeta:
    """Which camera took a capture (FLIR CameraInfo strings, or the paired layout's CSV)."""

    model: str = ""
    serial: str = ""
    lens: str = ""
    fov_deg: float | None = None


@dataclass(frozen=True, kw_only=True)
class PipInfo:
    """FLIR picture-in-picture record (0x2a): the factory placement of the IR frame.

    ``real2ir`` is the visible/IR scale ratio; ``offset_x``/``offset_y`` the offset of the IR
    frame's centre from the visible image's centre, in visible pixels; ``x1..y2`` the crop box of
    the radiometric image (FLIR ONE files store x2 = width - 1, AX8/C2 x2 = width).
    """

    real2ir: float
    offset_x: int = 0
    offset_y: int = 0
    x1: int = 0
    x2: int = 0
    y1: int = 0
    y2: int = 0


@dataclass(frozen=True, kw_only=True)
class Capture:
    """One RGB-thermal capture, as stored (no registration, no rotation).

    Attributes:
        visible: uint8 (H, W, 3) RGB image, or None (camera without a visible image).
        raw: uint16 (h, w) raw thermal counts as stored (float-°C pairs: see ``_paired``).
        temp_c: float32 (h, w) object temperature in °C (NaN where the model has no answer).
        time_utc: Aware UTC capture time, or None.
        time_local: Naive local time when no zone was known (else the local time, if known).
        time_source: "flir-camerainfo", "exif", "csv" or None.
        tz_offset_min: Local minus UTC in minutes, when known.
        position: Signed WGS84 position, or None.
        params: Planck and object parameters, or None (float-°C pairs without them).
        camera: Camera model, serial, lens, field of view.
        pip: FLIR PiP record, or None.
        source: The file read (paired layout: the thermal file).
        sha256: Hex sha256 of the file's bytes (paired: rgb bytes then thermal bytes).
        extra: Format-specific details (FFF byte orders, raw encoding, ...), JSON-ready.
    """

    visible: npt.NDArray[np.uint8] | None
    raw: npt.NDArray[np.uint16]
    temp_c: npt.NDArray[np.float32]
    time_utc: datetime | None
    time_local: datetime | None
    time_source: TimeSource | None
    position: Position | None
    params: RadiometricParams | None
    camera: CameraMeta
    pip: PipInfo | None
    source: Path
    sha256: str
    tz_offset_min: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def raw_size_wh(self) -> tuple[int, int]:
        """(width, height) of the raw/temperature image."""
        return int(self.raw.shape[1]), int(self.raw.shape[0])

    @property
    def visible_size_wh(self) -> tuple[int, int] | None:
        """(width, height) of the visible image, or None."""
        if self.visible is None:
            return None
        return int(self.visible.shape[1]), int(self.visible.shape[0])


@dataclass(frozen=True)
class CaptureCandidate:
    """Something under a folder that may be a capture: a FLIR file or a paired-layout pair.

    ``path`` is what :func:`read_capture` takes (the FLIR file, or ``folder/thermal/NAME.ext``).
    """

    path: Path
    kind: Literal["flir", "paired"]
    name: str


def read_capture(path: str | os.PathLike[str], *, decode_visible: bool = True) -> Capture:
    """Read one capture: a FLIR radiometric JPEG/FFF file, or one pair of the paired layout.

    Args:
        path: A FLIR ``.jpg``/``.jpeg``/``.fff`` file, or the thermal (or rgb) file of a pair in a
            paired-layout folder (``<folder>/thermal/NAME.tiff`` with ``<folder>/pairs.csv``;
            ``<folder>/thermal/NAME`` without a suffix works too). See ``sedift_data._paired``
            for the layout and for what ``raw`` holds when the thermal image is float °C.
        decode_visible: Decode the visible image (False leaves ``visible=None`` and is faster).

    Returns:
        The capture.

    Raises:
        InputNotFoundError: If the file does not exist.
        FlirFormatError: If a FLIR file is malformed.
        CaptureFormatError: If a pair is inconsistent (missing CSV row, bad image, ...).
    """
    p = Path(path)
    from sedift_data import _paired

    if _paired.is_paired_member(p):
        return _paired.read_pair(p, decode_visible=decode_visible)
    if not p.is_file():
        raise InputNotFoundError("no such capture file", path=p)
    from sedift_data.flir.reader import read_flir

    return read_flir(p, decode_visible=decode_visible).to_capture()


def find_captures(folder: str | os.PathLike[str]) -> list[CaptureCandidate]:
    """List capture candidates under a folder (recursively), sorted by path.

    FLIR candidates are ``.jpg``/``.jpeg``/``.fff`` files; a plain JPEG that is no FLIR file is
    still listed (reading it gives a :class:`~sedift_data.errors.FlirFormatError` that a batch
    records as a reject). A folder holding ``pairs.csv`` with ``rgb/`` and ``thermal/`` is a
    paired layout: each CSV row is one candidate, and its image files are not listed again.

    Raises:
        InputNotFoundError: If ``folder`` is not a directory.
        CaptureFormatError: If a ``pairs.csv`` cannot be parsed.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputNotFoundError("not a folder", path=root)
    from sedift_data import _paired

    out: list[CaptureCandidate] = []
    paired_dirs: set[Path] = set()
    for csv_path in sorted(root.rglob(_paired.PAIRS_CSV)):
        if _paired.is_paired_folder(csv_path.parent):
            paired_dirs.add(csv_path.parent)
            out.extend(_paired.list_pairs(csv_path.parent))
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        if d in paired_dirs:
            dirnames[:] = [x for x in dirnames if x not in ("rgb", "thermal")]
        dirnames.sort()
        for name in sorted(filenames):
            if name.lower().endswith(FLIR_SUFFIXES) and not name.startswith("."):
                out.append(CaptureCandidate(path=d / name, kind="flir", name=Path(name).stem))
    out.sort(key=lambda c: str(c.path))
    return out
