"""The accept phase of a build (in the driver): scans -> accepted items with their weather.

:func:`decide` rejects what cannot be used (unreadable, duplicate content, no category, no
position, no time) and resolves each capture's UTC time; :func:`attach_weather` prefetches every
72-hour history in one batch, reads each from the store (a gap rejects that capture) and
assigns the split. Rejects are appended to the caller's list, never raised.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import datetime

import numpy as np

from sedift_data.assemble.config import BuildConfig
from sedift_data.assemble.plan import Item, PositionOrigin, Scan
from sedift_data.assemble.rejects import Reject
from sedift_data.assemble.splits import assign_split
from sedift_data.errors import (
    CaptureTimeError,
    WeatherGapError,
    WeatherRateLimitError,
    WeatherUnavailableError,
)
from sedift_data.metadata import Position
from sedift_data.weather import WeatherClient, WeatherQuery, ZoneSource, resolve_capture_time

__all__ = ["Candidate", "attach_weather", "decide", "resolve_time"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class Candidate:
    """A scanned capture that passed :func:`decide`.

    Attributes:
        scan: Its scan (the file's time source is ``scan.time_source``).
        time_utc: The capture instant (aware, UTC).
        zone_source: How the instant was found (``utc``, or ``gps-position``/``default-tz``
            when a zone-less local time was placed in a zone).
        position: The capture's GPS position, else the build's ``default_position``.
        position_source: ``capture`` or ``default``.
    """

    scan: Scan
    time_utc: datetime
    zone_source: ZoneSource
    position: Position
    position_source: PositionOrigin


def resolve_time(
    scan: Scan, position: Position | None, default_tz: str | None
) -> tuple[datetime, ZoneSource] | Reject:
    """The capture's UTC time and how its zone was found, or the reject that explains why
    there is none."""
    src = scan.ref.source
    if scan.time_utc is None and scan.time_local is None:
        return Reject(source=src, reason="no-time", detail="the file holds no time")
    try:
        return resolve_capture_time(
            scan.time_utc, scan.time_local, position, default_tz=default_tz
        )
    except CaptureTimeError as err:
        return Reject(source=src, reason=err.reason, detail=str(err))
    except ValueError as err:
        return Reject(source=src, reason="no-time", detail=str(err))


def decide(scans: Sequence[Scan], config: BuildConfig, rejects: list[Reject]) -> list[Candidate]:
    """Reject what cannot be used (appended to ``rejects``); the rest with time and position.

    ``scans`` must be in source order: of two captures with the same bytes the first is kept.
    """
    candidates: list[Candidate] = []
    seen: dict[str, str] = {}
    default = None if config.default_position is None else Position(*config.default_position)
    for scan in scans:
        src = scan.ref.source
        if scan.error is not None:
            rejects.append(Reject(source=src, reason=scan.error_reason, detail=scan.error))
            continue
        if scan.sha256 in seen:
            detail = f"same sha256 as {seen[scan.sha256]}"
            rejects.append(Reject(source=src, reason="duplicate", detail=detail))
            continue
        seen[scan.sha256] = src
        if scan.ref.category is None:
            detail = "not under an urban/nature/object folder and not in the labels"
            rejects.append(Reject(source=src, reason="no-category", detail=detail))
            continue
        position: Position
        position_source: PositionOrigin
        if scan.position is not None:
            position, position_source = scan.position, "capture"
        elif default is not None:
            position, position_source = default, "default"
        else:
            detail = "no GPS position; give --default-position LAT,LON"
            rejects.append(Reject(source=src, reason="no-position", detail=detail))
            continue
        resolved = resolve_time(scan, position, config.default_tz)
        if isinstance(resolved, Reject):
            rejects.append(resolved)
            continue
        when, zone_source = resolved
        candidates.append(
            Candidate(
                scan=scan,
                time_utc=when,
                zone_source=zone_source,
                position=position,
                position_source=position_source,
            )
        )
    return candidates


def attach_weather(
    candidates: Sequence[Candidate], config: BuildConfig, rejects: list[Reject]
) -> tuple[list[Item], int]:
    """Prefetch every history in one batch, then read each from the store.

    Returns:
        The accepted items (split assigned) and the number of HTTP requests made.

    Raises:
        WeatherRateLimitError: The provider's limit was hit (not the capture's fault: the
            build stops and a rerun resumes).
    """
    items: list[Item] = []
    client = WeatherClient(config.weather_settings)
    try:
        stats = client.prefetch(
            [WeatherQuery(c.time_utc, c.position.lat, c.position.lon) for c in candidates]
        )
        for failure in stats.failures:
            logger.warning("weather: %s", failure)
        for c in candidates:
            src = c.scan.ref.source
            try:
                hist = client.history(c.time_utc, c.position.lat, c.position.lon)
            except WeatherGapError as err:
                rejects.append(Reject(source=src, reason="weather-gap", detail=str(err)))
                continue
            except WeatherRateLimitError:
                raise
            except WeatherUnavailableError as err:
                rejects.append(Reject(source=src, reason="weather-unavailable", detail=str(err)))
                continue
            key = c.scan.ref.group if config.group_by == "folder" else c.scan.sha256
            items.append(
                Item(
                    path=os.fspath(c.scan.ref.path),
                    source=src,
                    sha256=c.scan.sha256,
                    split=assign_split(key, config.split),
                    category=str(c.scan.ref.category),
                    time_utc=c.time_utc,
                    time_source=c.scan.time_source,
                    zone_source=c.zone_source,
                    position=c.position,
                    position_source=c.position_source,
                    weather=np.asarray(hist.temp_c, dtype=np.float32),
                    weather_interpolated=np.asarray(hist.interpolated, dtype=bool),
                    weather_provider=hist.provider,
                    weather_cell=hist.cell,
                    weather_model=hist.model,
                )
            )
        return items, int(client.requests_made)
    finally:
        client.close()
