"""The 72-hour weather history of one capture: window convention, result type, gap policy.

Window convention (``alignment = "hour_start_before_capture"``): let ``h0`` be the capture
instant floored to the whole UTC hour. The history covers the 72 whole UTC hours *before* the
capture hour, oldest first: value ``k`` (``k = 0..71``) belongs to the hour that starts at
``h0 - 72 h + k h`` and is the provider's hourly value **labelled** at that hour start. For
Open-Meteo ``temperature_2m`` (and DWD ``TT_TU``) that label is an *instantaneous* reading at
the label time, so value ``k`` is the air temperature at ``h0 - 72 h + k h``.

Example: a capture at 2024-03-01T12:34Z has ``h0 = 12:00Z``; value 0 is the reading at
2024-02-27T12:00Z, value 71 the reading at 2024-03-01T11:00Z. The capture hour itself
(12:00Z) is not part of the history.

Hours are handled as integers: ``hour = unix_seconds // 3600`` (UTC by construction).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta

import numpy as np
import numpy.typing as npt

from sedift_data.errors import WeatherGapError

__all__ = [
    "ALIGNMENT",
    "HOURS",
    "WeatherHistory",
    "WeatherQuery",
    "capture_hour",
    "fill_gaps",
    "history_hours",
    "hour_to_datetime",
]

HOURS = 72
ALIGNMENT = "hour_start_before_capture"


def _require_aware(time_utc: datetime, what: str = "time_utc") -> datetime:
    if not isinstance(time_utc, datetime):
        raise TypeError(f"{what} must be a datetime, got {type(time_utc).__name__}")
    if time_utc.tzinfo is None or time_utc.utcoffset() is None:
        raise ValueError(
            f"{what} must be timezone-aware (UTC), got naive {time_utc.isoformat()}; "
            "use sedift_data.weather.resolve_capture_time for naive local times"
        )
    return time_utc.astimezone(UTC)


@dataclass(frozen=True)
class WeatherQuery:
    """One capture to fetch weather for.

    Attributes:
        time_utc: The capture instant, timezone-aware.
        lat: Latitude in signed degrees (north positive).
        lon: Longitude in signed degrees (east positive).
    """

    time_utc: datetime
    lat: float
    lon: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "time_utc", _require_aware(self.time_utc))
        if not (math.isfinite(self.lat) and -90.0 <= self.lat <= 90.0):
            raise ValueError(f"lat must be in [-90, 90] degrees, got {self.lat}")
        if not (math.isfinite(self.lon) and -180.0 <= self.lon <= 180.0):
            raise ValueError(f"lon must be in [-180, 180] degrees, got {self.lon}")


@dataclass(frozen=True)
class WeatherHistory:
    """The 72 hourly air temperatures before one capture (convention: module docstring).

    Attributes:
        temp_c: float32 (72,) 2 m air temperature in degrees Celsius, oldest first; NaN only
            where a gap was allowed (``allow_gaps``).
        interpolated: bool (72,), True where the value was linearly interpolated.
        provider: ``"open-meteo"``, ``"dwd"`` or ``"csv"``.
        cell: The location key the values belong to: ``"52.40,9.75"`` (snapped grid cell),
            ``"station:02014"`` (DWD) or ``"any"`` (a CSV without coordinates).
        model: The provider's model or variable (e.g. ``"best_match"``, ``"TT_TU"``).
        start_utc: The hour of value 0 (``capture hour - 72 h``), aware UTC.
        complete: False when NaNs remain (only possible with ``allow_gaps``).
    """

    temp_c: npt.NDArray[np.float32]
    interpolated: npt.NDArray[np.bool_]
    provider: str
    cell: str
    model: str = ""
    start_utc: datetime | None = None
    complete: bool = field(default=True)

    def __post_init__(self) -> None:
        if self.temp_c.shape != (HOURS,) or self.temp_c.dtype != np.float32:
            raise ValueError(f"temp_c must be float32 ({HOURS},), got {self.temp_c.dtype} "
                             f"{self.temp_c.shape}")
        if self.interpolated.shape != (HOURS,) or self.interpolated.dtype != np.bool_:
            raise ValueError(f"interpolated must be bool ({HOURS},), got "
                             f"{self.interpolated.dtype} {self.interpolated.shape}")

    @property
    def times_utc(self) -> list[datetime]:
        """The 72 hour labels (aware UTC), oldest first."""
        if self.start_utc is None:
            raise ValueError("this history has no start_utc")
        return [self.start_utc + timedelta(hours=k) for k in range(HOURS)]

    def to_dict(self) -> dict[str, object]:
        """JSON-friendly form (NaN becomes None)."""
        # hand-written: an alignment tag, "Z" times, temperatures rounded to 3 decimals, and
        # the key order of ``sedift-data weather history --json`` (not the fields' order)
        return {
            "provider": self.provider,
            "model": self.model,
            "cell": self.cell,
            "alignment": ALIGNMENT,
            "start_utc": None if self.start_utc is None else _iso(self.start_utc),
            "complete": self.complete,
            "temp_c": [None if math.isnan(v) else round(float(v), 3) for v in self.temp_c],
            "interpolated": [bool(v) for v in self.interpolated],
        }


def _iso(t: datetime) -> str:
    return t.astimezone(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def capture_hour(time_utc: datetime) -> int:
    """The capture hour ``h0`` as an integer hour index (``unix_seconds // 3600``)."""
    t = _require_aware(time_utc)
    return int(t.timestamp() // 3600)


def history_hours(time_utc: datetime) -> tuple[int, int]:
    """Hour indices ``(first, last)`` (inclusive) of the 72-hour history of a capture."""
    h0 = capture_hour(time_utc)
    return h0 - HOURS, h0 - 1


def hour_to_datetime(hour: int) -> datetime:
    """An integer hour index back to an aware UTC datetime."""
    return datetime.fromtimestamp(hour * 3600, tz=UTC)


def fill_gaps(
    values: npt.NDArray[np.float64],
    *,
    first_hour: int,
    margin: int,
    max_gap_hours: int,
    allow_gaps: bool,
    what: str,
) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.bool_], bool]:
    """Apply the gap policy to a window fetched with ``margin`` extra hours on each side.

    Interior NaN runs of at most ``max_gap_hours`` with real values on both sides are filled by
    linear interpolation between those neighbours (and masked). Never extrapolates.

    Args:
        values: float64 (72 + 2 * margin,), NaN = missing; hour ``first_hour`` is element 0.
        first_hour: Hour index of ``values[0]``.
        margin: Extra hours fetched on each side of the 72.
        max_gap_hours: Longest run that is interpolated.
        allow_gaps: Leave longer/edge runs as NaN instead of raising.
        what: Names the capture in error messages.

    Returns:
        ``(temp_c float32 (72,), interpolated bool (72,), complete)``.

    Raises:
        WeatherGapError: A run inside the 72 hours is longer than ``max_gap_hours`` or has no
            real value on one side, and ``allow_gaps`` is False.
    """
    n = values.shape[0]
    if n != HOURS + 2 * margin:
        raise ValueError(f"expected {HOURS + 2 * margin} values, got {n}")
    out = values.copy()
    mask = np.zeros(n, dtype=bool)
    missing = np.isnan(out)
    problems: list[str] = []
    if missing.any():
        # run boundaries of the NaN mask
        padded = np.concatenate(([False], missing, [False]))
        edges = np.flatnonzero(padded[1:] != padded[:-1])
        for start, stop in zip(edges[0::2], edges[1::2], strict=True):
            run = stop - start
            in_window = stop > margin and start < margin + HOURS
            interior = start > 0 and stop < n
            if interior and run <= max_gap_hours:
                left, right = out[start - 1], out[stop]
                frac = np.arange(1, run + 1, dtype=np.float64) / (run + 1)
                out[start:stop] = left + (right - left) * frac
                mask[start:stop] = True
            elif in_window:
                a = hour_to_datetime(first_hour + int(start))
                b = hour_to_datetime(first_hour + int(stop) - 1)
                kind = "gap" if interior else "gap at the edge of the data"
                problems.append(f"{run} h {kind} {_iso(a)}..{_iso(b)}")
    window = slice(margin, margin + HOURS)
    temp = out[window].astype(np.float32)
    interp = mask[window]
    if problems and not allow_gaps:
        raise WeatherGapError(
            f"{what}: missing hours that cannot be interpolated (max_gap_hours="
            f"{max_gap_hours}, never extrapolated): {'; '.join(problems)}"
        )
    return temp, interp, not bool(np.isnan(temp).any())
