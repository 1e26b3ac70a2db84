"""Capture time to UTC, for captures that carry only a naive (zone-less) local time."""

from __future__ import annotations

import logging
from datetime import UTC, datetime
from typing import get_args
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from sedift_data.defaults import DEFAULT_TZ
from sedift_data.errors import CaptureTimeError
from sedift_data.metadata import Position, ZoneSource

__all__ = [
    "TIME_SOURCES",
    "ZoneSource",
    "check_zone",
    "resolve_capture_time",
    "zone_from_position",
]

logger = logging.getLogger(__name__)

#: The ``source`` values :func:`resolve_capture_time` returns.
TIME_SOURCES: tuple[ZoneSource, ...] = get_args(ZoneSource)


def zone_from_position(lat: float, lon: float) -> str | None:
    """IANA zone name at a position (``tzfpy``; simplified polygons, may err near borders)."""
    import tzfpy

    name = tzfpy.get_tz(float(lon), float(lat))
    return name or None


def _localize(naive: datetime, zone: ZoneInfo) -> tuple[datetime, str | None]:
    """Attach ``zone`` (fold=0 = the first occurrence); say if the wall time is odd."""
    first = naive.replace(tzinfo=zone, fold=0)
    second = naive.replace(tzinfo=zone, fold=1)
    note = None
    if first.utcoffset() != second.utcoffset():
        note = "ambiguous (DST end); took the first occurrence"
    back = first.astimezone(UTC).astimezone(zone).replace(tzinfo=None)
    if back != naive:
        note = "nonexistent (DST start); shifted by the zone's rule"
    return first.astimezone(UTC), note


def resolve_capture_time(
    time_utc: datetime | None,
    time_local: datetime | None,
    position: Position | None = None,
    *,
    default_tz: str | None = DEFAULT_TZ,
) -> tuple[datetime, ZoneSource]:
    """The capture instant in UTC, and where its zone came from: the one rule of the project.

    Order: an aware ``time_utc`` (or an aware ``time_local``) as is (``"utc"``); else
    ``time_local`` in the zone found at ``position`` with ``tzfpy`` (``"gps-position"``); else
    ``time_local`` in ``default_tz`` (``"default-tz"``); else no instant (nothing is guessed:
    :data:`sedift_data.defaults.DEFAULT_TZ` is None). ``build-dataset`` rejects such a capture
    and ``weather prefetch`` skips it, both with the reason ``no-time-zone``. Wall times that
    are ambiguous or do not exist at a DST change use the first occurrence (``fold=0``) and
    are logged; the error is at most one hour.

    Args:
        time_utc: Aware capture time, or None.
        time_local: Naive local capture time, or None.
        position: Where the capture was taken, or None.
        default_tz: IANA zone used when the position gives none; None = no guess.

    Returns:
        ``(aware UTC datetime, source)``, ``source`` one of :data:`TIME_SOURCES`.

    Raises:
        CaptureTimeError: No time at all (``reason="no-time"``), or a naive local time whose
            zone neither ``position`` nor ``default_tz`` gives (``reason="no-time-zone"``).
        ValueError: ``time_utc`` is naive, or ``default_tz`` is not a known IANA zone.
        TypeError: ``position`` is neither a :class:`~sedift_data.metadata.Position` nor None
            (a ``(lat, lon)`` tuple: pass ``Position(lat, lon)``).
    """
    if position is not None and not isinstance(position, Position):
        raise TypeError(
            f"position must be a sedift_data.Position or None, got {type(position).__name__} "
            f"{position!r}; pass Position(lat, lon)"
        )
    if time_utc is not None:
        if time_utc.tzinfo is None or time_utc.utcoffset() is None:
            raise ValueError(f"time_utc {time_utc.isoformat()} is naive; pass it as time_local")
        return time_utc.astimezone(UTC), "utc"
    if time_local is None:
        raise CaptureTimeError("the capture has neither time_utc nor time_local", reason="no-time")
    if time_local.tzinfo is not None:
        if time_local.utcoffset() is None:
            raise ValueError(f"time_local {time_local!r} has a zone without an offset")
        return time_local.astimezone(UTC), "utc"
    zone_name = None
    source: ZoneSource = "default-tz"
    if position is not None:
        zone_name = zone_from_position(position.lat, position.lon)
        if zone_name is not None:
            source = "gps-position"
    if zone_name is None:
        if default_tz is None:
            where = "no position" if position is None else "no zone at its position"
            raise CaptureTimeError(
                f"local time {time_local.isoformat()} without a zone and {where}; name the "
                "zone with default_tz (--default-tz)",
                reason="no-time-zone",
            )
        zone_name = default_tz
    aware, note = _localize(time_local, check_zone(zone_name))
    if note is not None:
        logger.info("local time %s in %s is %s", time_local.isoformat(), zone_name, note)
    return aware, source


def check_zone(name: str) -> ZoneInfo:
    """The :class:`~zoneinfo.ZoneInfo` of an IANA zone name.

    Raises:
        ValueError: If ``name`` is not a known IANA zone.
    """
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError) as err:
        raise ValueError(f"unknown time zone {name!r} (an IANA name like Europe/Berlin)") from err
