"""The 72-hour weather history of captures (design.md section 7, weather.md).

Public API: :class:`WeatherConfig`, :class:`WeatherClient` (``prefetch`` / ``history``),
:class:`WeatherQuery`, :class:`WeatherHistory`, :class:`WeatherStore`,
:func:`resolve_capture_time`. See ``docs/weather.md``.
"""

from __future__ import annotations

from sedift_data.weather.client import PrefetchStats, SpanFailure, WeatherClient
from sedift_data.weather.config import WeatherConfig
from sedift_data.weather.history import ALIGNMENT, HOURS, WeatherHistory, WeatherQuery
from sedift_data.weather.store import WeatherStore
from sedift_data.weather.timezones import TIME_SOURCES, ZoneSource, resolve_capture_time

__all__ = [
    "ALIGNMENT",
    "HOURS",
    "TIME_SOURCES",
    "PrefetchStats",
    "SpanFailure",
    "WeatherClient",
    "WeatherConfig",
    "WeatherHistory",
    "WeatherQuery",
    "WeatherStore",
    "ZoneSource",
    "resolve_capture_time",
]
