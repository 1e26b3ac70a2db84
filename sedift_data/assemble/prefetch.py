"""Prefetch the weather of every capture under some folders (``sedift-data weather prefetch``).

It reads captures, resolves their zones and asks the weather client: an orchestration step of
dataset assembly, so it lives here and not in :mod:`sedift_data.weather` (a service that knows
nothing of captures). Public as ``sedift_data.prefetch_capture_dirs``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass, field

from sedift_data.capture import find_captures, read_capture
from sedift_data.defaults import DEFAULT_TZ
from sedift_data.errors import CaptureTimeError, SediftError
from sedift_data.metadata import Position
from sedift_data.progress import tqdm_disable
from sedift_data.weather.client import PrefetchStats, WeatherClient
from sedift_data.weather.config import WeatherConfig
from sedift_data.weather.history import WeatherQuery
from sedift_data.weather.timezones import check_zone, resolve_capture_time

__all__ = ["CapturePrefetch", "prefetch_capture_dirs"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class CapturePrefetch:
    """Result of :func:`prefetch_capture_dirs`.

    Attributes:
        captures: Capture candidates found.
        queries: Captures with a time and a position (sent to the prefetch).
        skipped: ``(path, reason)`` for captures that could not be read or lack time/position.
        time_sources: How many capture times came from each source (``utc``,
            ``gps-position``, ``default-tz``).
        stats: The client's :class:`PrefetchStats`.
    """

    captures: int
    queries: int
    skipped: tuple[tuple[str, str], ...]
    time_sources: dict[str, int] = field(default_factory=dict)
    stats: PrefetchStats = field(default_factory=PrefetchStats)


def prefetch_capture_dirs(
    folders: Sequence[str | os.PathLike[str]],
    config: WeatherConfig,
    *,
    default_position: tuple[float, float] | None = None,
    default_tz: str | None = DEFAULT_TZ,
    progress: bool | None = None,
) -> CapturePrefetch:
    """Read the time and position of every capture under ``folders`` and prefetch its weather.

    The same rule as a dataset build: the position is the capture's GPS, else
    ``default_position``; a naive local time gets its zone from that position (``tzfpy``),
    else ``default_tz``, else the capture is skipped (``no-time-zone``; see
    :func:`~sedift_data.weather.resolve_capture_time`). Captures without a position or time,
    and unreadable files, are recorded in ``skipped`` (not an error).

    Args:
        folders: Capture folders (FLIR files or the paired layout), searched recursively.
        config: Weather options.
        default_position: ``(lat, lon)`` in degrees for captures without GPS; None skips them.
        default_tz: IANA zone for naive local times whose position gives none; None skips them.
        progress: tqdm bars on stderr: None = only when it is a terminal, True = always,
            False = never (:mod:`sedift_data.progress`).

    Returns:
        A :class:`CapturePrefetch`.

    Raises:
        ValueError: ``default_tz`` is not a known IANA zone, or ``default_position`` is not a
            valid latitude and longitude.
        InputNotFoundError: A folder does not exist.
        WeatherRateLimitError: An hourly/daily API limit was hit (rerun to resume).
        WeatherUnavailableError: The service stayed unreachable.
    """
    from tqdm import tqdm  # lazy: keeps `import sedift_data...` cheap (CLI --help, workers)

    if default_tz is not None:
        check_zone(default_tz)
    default = None if default_position is None else Position(*default_position)
    candidates = [c for folder in folders for c in find_captures(folder)]
    queries: list[WeatherQuery] = []
    skipped: list[tuple[str, str]] = []
    sources: dict[str, int] = {}
    bar_off = tqdm_disable(progress)
    for cand in tqdm(candidates, desc="reading captures", unit="capture", disable=bar_off):
        try:
            cap = read_capture(cand.path, decode_visible=False)
        except SediftError as err:
            skipped.append((str(cand.path), str(err)))
            continue
        position = cap.position if cap.position is not None else default
        if position is None:
            skipped.append((str(cand.path), "no-position: no GPS position and no default"))
            continue
        try:
            time_utc, source = resolve_capture_time(
                cap.time_utc, cap.time_local, position, default_tz=default_tz
            )
        except CaptureTimeError as err:
            skipped.append((str(cand.path), f"{err.reason}: {err}"))
            continue
        except ValueError as err:
            skipped.append((str(cand.path), str(err)))
            continue
        sources[source] = sources.get(source, 0) + 1
        queries.append(WeatherQuery(time_utc, position.lat, position.lon))
    bar = tqdm(desc="fetching spans", unit="span", disable=bar_off)

    def on_span(done: int, total: int) -> None:
        bar.total = total
        bar.n = done
        bar.refresh()

    try:
        with WeatherClient(config) as client:
            stats = client.prefetch(queries, on_span=on_span)
    finally:
        bar.close()
    return CapturePrefetch(len(candidates), len(queries), tuple(skipped), sources, stats)
