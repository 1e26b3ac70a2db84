"""A real HTTP server on 127.0.0.1 that speaks the Open-Meteo archive API (weather.md 1.2-1.5).

It answers ``GET /v1/archive`` the way the real server does, from a known synthetic truth
(:func:`truth_c`, a function of the UTC hour and the grid cell), including:

- ``timezone``: ``GMT`` (offset 0) or an IANA name, in which case the whole series is shifted by
  the zone's offset **at the server's "now"** (``utc_offset_seconds``), and starts at 00:00 of
  that fixed-offset local day, as the real server does;
- ``timeformat``: ``iso8601`` (local labels without offset) or ``unixtime`` (UTC epoch);
- 400 ``{"error": true, "reason": ...}`` bodies for bad parameters and for ``end_date`` after
  the server's today;
- ``null`` for the most recent ``null_tail_hours`` and for chosen hours (``null_hours``);
- scripted faults, consumed one per request: ``("status", 503)``, ``("429", "Daily API
  request limit exceeded. Please try again tomorrow.")``, ``("truncate",)`` (a 200 body cut
  short), ``("stream-error",)`` (a 200 body ending in the streaming-error text); ``()``
  answers normally.

Every request is recorded (``server.requests``: the parsed query of each).
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, date, datetime
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlsplit
from zoneinfo import ZoneInfo

GRID = 0.1  # the server's own grid: answers name the cell centre, like the real API


def grid_centre(lat: float, lon: float) -> tuple[float, float]:
    return round(round(lat / GRID) * GRID, 4), round(round(lon / GRID) * GRID, 4)


def truth_c(hour: int, lat: float, lon: float) -> float:
    """The known temperature at a UTC hour index (``unix // 3600``) in the cell of lat/lon."""
    glat, glon = grid_centre(lat, lon)
    day = 2 * math.pi * ((hour % 24) - 9) / 24
    return round(5.0 + 7.0 * math.sin(day) + 0.01 * (hour % 113) + 0.1 * glat - 0.05 * glon, 1)


@dataclass
class ArchiveState:
    """What the fake server knows; tests change it between requests."""

    now_utc: datetime = datetime(2024, 6, 15, 12, tzinfo=UTC)
    null_tail_hours: int = 0
    null_hours: set[int] = field(default_factory=set)
    faults: list[tuple[Any, ...]] = field(default_factory=list)
    requests: list[dict[str, str]] = field(default_factory=list)
    lock: threading.Lock = field(default_factory=threading.Lock)


def _error(reason: str) -> bytes:
    return json.dumps({"error": True, "reason": reason}).encode()


def _parse_day(value: str, name: str) -> date:
    try:
        return date.fromisoformat(value)
    except ValueError as err:
        raise ValueError(f"Invalid date format for parameter '{name}': {value}") from err


def build_body(state: ArchiveState, q: dict[str, str]) -> tuple[int, bytes]:
    """The status and body the archive would answer for query ``q``."""
    try:
        lat, lon = float(q["latitude"]), float(q["longitude"])
        start = _parse_day(q["start_date"], "start_date")
        end = _parse_day(q["end_date"], "end_date")
    except KeyError as err:
        return 400, _error(f"Parameter {err.args[0]} is required")
    except ValueError as err:
        return 400, _error(str(err))
    if not -90 <= lat <= 90:
        return 400, _error(f"Latitude must be in range of -90 to 90°. Given: {lat}.")
    today = state.now_utc.date()
    if end < start:
        return 400, _error("End-date must be larger or equals than start-date")
    for name, d in (("start_date", start), ("end_date", end)):
        if not date(1940, 1, 1) <= d <= today:
            return 400, _error(f"Parameter '{name}' is out of allowed range from 1940-01-01 "
                               f"to {today.isoformat()}")
    variable = q.get("hourly", "")
    if variable != "temperature_2m":
        return 400, _error(f"Cannot initialize WeatherVariable from invalid String value "
                           f"{variable} for key hourly")
    tz_name = q.get("timezone", "GMT")
    if tz_name in ("GMT", "UTC"):
        offset_s, abbrev = 0, "GMT"
    else:
        try:
            offset = ZoneInfo(tz_name).utcoffset(state.now_utc)  # "now", not the data's date
        except Exception:
            return 400, _error(f"Invalid timezone {tz_name}")
        offset_s = int(offset.total_seconds()) if offset is not None else 0
        abbrev = f"GMT{offset_s // 3600:+d}"
    first = int(datetime(start.year, start.month, start.day, tzinfo=UTC).timestamp()) - offset_s
    n = ((end - start).days + 1) * 24
    first_h = first // 3600
    now_h = int(state.now_utc.timestamp() // 3600)
    unixtime = q.get("timeformat", "iso8601") == "unixtime"
    times: list[Any] = []
    temps: list[float | None] = []
    for i in range(n):
        h = first_h + i
        if unixtime:
            times.append(h * 3600)
        else:
            local = datetime.fromtimestamp(h * 3600 + offset_s, tz=UTC)
            times.append(local.strftime("%Y-%m-%dT%H:%M"))
        null = h > now_h - state.null_tail_hours or h in state.null_hours
        temps.append(None if null else truth_c(h, lat, lon))
    glat, glon = grid_centre(lat, lon)
    body = {
        "latitude": glat, "longitude": glon, "generationtime_ms": 0.5,
        "utc_offset_seconds": offset_s, "timezone": tz_name if offset_s else "GMT",
        "timezone_abbreviation": abbrev, "elevation": 55.0,
        "hourly_units": {"time": "unixtime" if unixtime else "iso8601",
                         "temperature_2m": "°C"},
        "hourly": {"time": times, "temperature_2m": temps},
    }
    return 200, json.dumps(body).encode()


class _Handler(BaseHTTPRequestHandler):
    server: _Server

    def log_message(self, format: str, *args: Any) -> None:  # keep test output quiet
        return

    def do_GET(self) -> None:
        parts = urlsplit(self.path)
        q = {k: v[-1] for k, v in parse_qs(parts.query).items()}
        state = self.server.state
        with state.lock:
            state.requests.append(q)
            fault = state.faults.pop(0) if state.faults else None
        if parts.path not in ("/v1/archive", "/v1/era5"):
            self._send(404, _error(f"Unknown path {parts.path}"))
            return
        status, body = build_body(state, q)
        if fault:  # () = answer normally
            kind = fault[0]
            if kind == "status":
                status, body = fault[1], (fault[2] if len(fault) > 2 else b"Bad Gateway")
            elif kind == "429":
                status, body = 429, _error(fault[1])
            elif kind == "truncate" and status == 200:
                body = body[: len(body) // 2]
            elif kind == "stream-error" and status == 200:
                body = body[: len(body) // 2] + b"Unexpected error while streaming data: timeout"
        self._send(status, body)

    def _send(self, status: int, body: bytes) -> None:
        self.send_response(status)
        self.send_header("Content-Type", "application/json; charset=utf-8")
        self.send_header("Content-Length", str(len(body)))
        self.end_headers()
        self.wfile.write(body)


class _Server(ThreadingHTTPServer):
    daemon_threads = True

    def __init__(self, state: ArchiveState) -> None:
        super().__init__(("127.0.0.1", 0), _Handler)
        self.state = state


@dataclass
class RunningServer:
    """A started server: its base URL and its state."""

    url: str
    state: ArchiveState

    @property
    def n_requests(self) -> int:
        return len(self.state.requests)


@contextmanager
def archive_server(state: ArchiveState | None = None) -> Iterator[RunningServer]:
    """Run the fake archive server in a thread for the duration of the ``with`` block."""
    state = state or ArchiveState()
    server = _Server(state)
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.02},
                              daemon=True)
    thread.start()
    try:
        host, port = server.server_address[:2]
        yield RunningServer(f"http://{host}:{port}", state)
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)


def hour_of(t: datetime) -> int:
    return int(t.timestamp() // 3600)

