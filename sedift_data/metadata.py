"""Value types that describe a capture: :class:`Position`, :class:`CameraMeta`, :class:`PipInfo`.

A leaf module (it imports nothing of sedift): the FLIR codec (:mod:`sedift_data.flir`), the
paired-file layout and :mod:`sedift_data.capture` all use these types, so they live below all
of them. :func:`format_utc_offset` writes a UTC offset the way EXIF and the capture summary do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "CameraMeta",
    "PipInfo",
    "Position",
    "PositionSource",
    "TimeSource",
    "ZoneSource",
    "format_utc_offset",
]

TimeSource = Literal["flir-camerainfo", "exif", "csv"]
"""Where a capture's time came from: FLIR CameraInfo, EXIF DateTimeOriginal, the pairs CSV."""

ZoneSource = Literal["utc", "gps-position", "default-tz"]
"""How a capture's instant was found (:func:`sedift_data.resolve_capture_time`): an aware time
as is (``utc``), a local time in the zone at its position (``gps-position``) or in the zone the
user named (``default-tz``)."""

PositionSource = Literal["flir-gps", "exif", "csv"]
"""Where a capture's position came from: the FLIR GPS record, EXIF GPS, the pairs CSV."""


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

    def overlay_box(
        self, *, visible_wh: tuple[int, int], raw_wh: tuple[int, int]
    ) -> tuple[float, float, float, float]:
        """Where the full IR frame lies on the visible image (flir-format.md section 4).

        The community rule (tomas123's flir.php, flyr): scale ``s = W_vis / (real2ir * w_raw)``
        visible px per IR px, IR frame centred at ``(W_vis / 2 + offset_x, H_vis / 2 +
        offset_y)``. The crop box ``x1..y2`` is not applied.

        Args:
            visible_wh: (width, height) of the visible (embedded) image.
            raw_wh: (width, height) of the raw thermal image.

        Returns:
            ``(x0, y0, x1, y1)``: the frame's edges in visible-image pixels (float).
        """
        w_vis, h_vis = visible_wh
        w_raw, h_raw = raw_wh
        s = w_vis / (self.real2ir * w_raw)
        cx, cy = w_vis / 2 + self.offset_x, h_vis / 2 + self.offset_y
        return (cx - s * w_raw / 2, cy - s * h_raw / 2, cx + s * w_raw / 2, cy + s * h_raw / 2)


def format_utc_offset(minutes: int) -> str:
    """A UTC offset as ``+HH:MM`` / ``-HH:MM`` (EXIF OffsetTimeOriginal, ISO 8601).

    >>> format_utc_offset(90), format_utc_offset(-330), format_utc_offset(0)
    ('+01:30', '-05:30', '+00:00')
    """
    sign = "+" if minutes >= 0 else "-"
    hh, mm = divmod(abs(int(minutes)), 60)
    return f"{sign}{hh:02d}:{mm:02d}"
