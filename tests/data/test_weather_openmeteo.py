"""Open-Meteo through a real HTTP server on 127.0.0.1 that speaks the archive API."""

from __future__ import annotations

import sqlite3
from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest
import requests
from _openmeteo_server import ArchiveState, RunningServer, archive_server, truth_c

from sedift_data.errors import WeatherGapError, WeatherRateLimitError, WeatherUnavailableError
from sedift_data.metadata import Position
from sedift_data.weather import WeatherClient, WeatherConfig, WeatherQuery, resolve_capture_time
from sedift_data.weather._openmeteo import parse_archive_body

HANNOVER = (52.376, 9.732)
CELL = (52.40, 9.75)  # HANNOVER snapped to the 0.05 degree grid


@pytest.fixture
def server() -> Iterator[RunningServer]:
    with archive_server(ArchiveState()) as srv:
        yield srv


class Recorder:
    def __init__(self) -> None:
        self.sleeps: list[float] = []

    def __call__(self, seconds: float) -> None:
        self.sleeps.append(seconds)


def make_client(server: RunningServer, tmp_path: Path, *, sleep: Recorder | None = None,
                **kw: object) -> WeatherClient:
    cfg = WeatherConfig(provider="open-meteo", open_meteo_url=server.url,
                        store_path=str(tmp_path / "weather.sqlite"), backoff_s=0.5,
                        **kw)  # type: ignore[arg-type]
    return WeatherClient(cfg, sleep=sleep or Recorder(),
                         clock=lambda: server.state.now_utc.timestamp())


def expected(capture_utc: datetime, lat: float, lon: float) -> list[float]:
    h0 = int(capture_utc.timestamp() // 3600)
    return [truth_c(h0 - 72 + k, lat, lon) for k in range(72)]


def rows(tmp_path: Path, sql: str) -> list[tuple[object, ...]]:
    with sqlite3.connect(tmp_path / "weather.sqlite") as conn:
        return conn.execute(sql).fetchall()


def test_history_is_the_right_utc_hours_across_the_dst_change(server: RunningServer,
                                                              tmp_path: Path) -> None:
    # 12:00 on the wall clock in Hannover on 2024-03-31, the day summer time starts (01:00Z)
    t_utc, source = resolve_capture_time(None, datetime(2024, 3, 31, 12, 0), Position(*HANNOVER))
    assert (t_utc, source) == (datetime(2024, 3, 31, 10, 0, tzinfo=UTC), "gps-position")
    c = make_client(server, tmp_path)
    hist = c.history(t_utc, *HANNOVER)
    np.testing.assert_allclose(hist.temp_c, expected(t_utc, *CELL), atol=1e-4)
    assert hist.start_utc == datetime(2024, 3, 28, 10, tzinfo=UTC)
    assert hist.cell == "52.4000,9.7500" and hist.provider == "open-meteo"
    q = server.state.requests[0]
    assert (q["timezone"], q["timeformat"], q["hourly"]) == ("GMT", "unixtime", "temperature_2m")
    assert (q["latitude"], q["longitude"]) == ("52.4000", "9.7500")
    # the server's grid cell is recorded next to the requested one
    assert rows(tmp_path, "SELECT grid_lat, grid_lon FROM cells") == [(52.4, 9.8)]


def test_fixed_offset_labels_give_the_same_utc_series(server: RunningServer) -> None:
    """weather.md 1.4: the same request answered in winter and in summer with timezone=Berlin."""
    params = {"latitude": "52.4", "longitude": "9.75", "start_date": "2023-12-29",
              "end_date": "2023-12-30", "hourly": "temperature_2m", "timezone": "Europe/Berlin"}
    bodies = {}
    for when in (datetime(2024, 2, 1, tzinfo=UTC), datetime(2024, 7, 1, tzinfo=UTC)):
        server.state.now_utc = when
        bodies[when.month] = requests.get(f"{server.url}/v1/archive", params=params, timeout=5).text
    winter, summer = parse_archive_body(bodies[2]), parse_archive_body(bodies[7])
    assert (winter.utc_offset_seconds, summer.utc_offset_seconds) == (3600, 7200)
    assert '"2023-12-29T00:00"' in bodies[2] and '"2023-12-29T00:00"' in bodies[7]
    common = np.intersect1d(winter.hours, summer.hours)
    assert common.size == 47  # the local days overlap by all but one hour
    w = dict(zip(winter.hours.tolist(), winter.temp_c.tolist(), strict=True))
    s = dict(zip(summer.hours.tolist(), summer.temp_c.tolist(), strict=True))
    assert all(w[h] == s[h] == truth_c(int(h), 52.4, 9.75) for h in common)
    gmt = parse_archive_body(requests.get(
        f"{server.url}/v1/archive", params={**params, "timezone": "GMT", "timeformat": "unixtime"},
        timeout=5).text)
    assert gmt.hours[0] == int(datetime(2023, 12, 29, tzinfo=UTC).timestamp() // 3600)


def test_a_month_of_captures_costs_one_request_and_a_rebuild_none(server: RunningServer,
                                                                  tmp_path: Path) -> None:
    start = datetime(2024, 4, 1, tzinfo=UTC)
    rng = np.random.default_rng(0)
    # one site: positions scattered over about +-200 m around the cell centre
    queries = [WeatherQuery(start + timedelta(minutes=float(m)),
                            CELL[0] + float(dy), CELL[1] + float(dx))
               for m, dy, dx in zip(rng.uniform(0, 30 * 24 * 60, 1000),
                                    rng.uniform(-0.002, 0.002, 1000),
                                    rng.uniform(-0.002, 0.002, 1000), strict=True)]
    stats = make_client(server, tmp_path).prefetch(queries)
    assert stats.queries == 1000 and stats.cells == 1
    assert 1 <= stats.requests <= 3 and stats.requests == server.n_requests
    rebuild = make_client(server, tmp_path)
    assert rebuild.prefetch(queries).requests == 0
    for q in queries[:200]:
        hist = rebuild.history(q.time_utc, q.lat, q.lon)
        assert hist.temp_c[-1] == pytest.approx(expected(q.time_utc, *CELL)[-1], abs=1e-4)
    assert server.n_requests == stats.requests  # the rebuild asked nothing


def test_5xx_then_success_is_retried_with_backoff(server: RunningServer, tmp_path: Path) -> None:
    server.state.faults = [("status", 503, b'{"error":true,"reason":"The service is overloaded"}'),
                           ("status", 502)]
    sleep = Recorder()
    c = make_client(server, tmp_path, sleep=sleep)
    t = datetime(2024, 5, 10, 8, tzinfo=UTC)
    hist = c.history(t, *HANNOVER)
    np.testing.assert_allclose(hist.temp_c, expected(t, *CELL), atol=1e-4)
    assert server.n_requests == 3
    assert len(sleep.sleeps) == 2 and 0.5 <= sleep.sleeps[0] <= 0.55 <= 1.0 <= sleep.sleeps[1]


def test_broken_200_bodies_are_retried_and_never_cached(server: RunningServer,
                                                        tmp_path: Path) -> None:
    server.state.faults = [("truncate",), ("stream-error",)] * 3
    c = make_client(server, tmp_path, max_retries=3)
    with pytest.raises(WeatherUnavailableError, match=r"failed 4 times.*broken 200 body"):
        c.prefetch([WeatherQuery(datetime(2024, 5, 10, 8, tzinfo=UTC), *HANNOVER)])
    assert rows(tmp_path, "SELECT COUNT(*) FROM series") == [(0,)]
    # the remaining faults: one truncated body, one stream error, then a good answer
    t = datetime(2024, 5, 10, 8, tzinfo=UTC)
    hist = make_client(server, tmp_path).history(t, *HANNOVER)
    np.testing.assert_allclose(hist.temp_c, expected(t, *CELL), atol=1e-4)


def test_daily_429_stops_resumably_and_stores_nothing_corrupt(server: RunningServer,
                                                               tmp_path: Path) -> None:
    t = datetime(2024, 5, 10, 8, tzinfo=UTC)
    far = (HANNOVER[0] + 1.0, HANNOVER[1])  # a second cell: a second span
    daily = ("429", "Daily API request limit exceeded. Please try again tomorrow.")
    server.state.faults = [(), daily]  # the first request answers normally
    c = make_client(server, tmp_path)
    queries = [WeatherQuery(t, *HANNOVER), WeatherQuery(t, *far)]
    with pytest.raises(WeatherRateLimitError, match=r"Daily API.*1 of 2 spans left.*rerun"):
        c.prefetch(queries)
    assert server.n_requests == 2
    assert rows(tmp_path, "SELECT DISTINCT cell FROM series") == [("52.4000,9.7500",)]
    resumed = make_client(server, tmp_path).prefetch(queries)
    assert resumed.requests == 1  # only the span that was refused
    hist = make_client(server, tmp_path, offline=True).history(t, *far)
    np.testing.assert_allclose(hist.temp_c, expected(t, 53.40, 9.75), atol=1e-4)


def test_minutely_429_waits_and_continues(server: RunningServer, tmp_path: Path) -> None:
    server.state.faults = [("429", "Minutely API request limit exceeded. Please try again in "
                                   "one minute.")]
    sleep = Recorder()
    c = make_client(server, tmp_path, sleep=sleep)
    stats = c.prefetch([WeatherQuery(datetime(2024, 5, 10, 8, tzinfo=UTC), *HANNOVER)])
    assert stats.requests == 2 and sleep.sleeps == [65.0]


def test_recent_nulls_are_not_stored_as_final(server: RunningServer, tmp_path: Path) -> None:
    server.state.now_utc = datetime(2024, 6, 15, 12, tzinfo=UTC)
    server.state.null_tail_hours = 48
    c = make_client(server, tmp_path)
    t = datetime(2024, 6, 14, 20, 30, tzinfo=UTC)  # its last 33 hours are still null upstream
    with pytest.raises(WeatherGapError, match="edge"):
        c.history(t, *HANNOVER)
    last_stored = int(datetime(2024, 6, 13, 12, tzinfo=UTC).timestamp() // 3600)
    assert rows(tmp_path, "SELECT MAX(hour) FROM series") == [(last_stored,)]
    assert rows(tmp_path, "SELECT COUNT(*) FROM series WHERE temp_c IS NULL") == [(0,)]
    # every stored hour is within the last 7 days, so none of them is final yet
    assert rows(tmp_path, "SELECT MIN(final), MAX(final) FROM series") == [(0, 0)]
    # ten days later the data has arrived: a new run fetches again and the hours become final
    server.state.now_utc = datetime(2024, 6, 25, 12, tzinfo=UTC)
    before = server.n_requests
    hist = make_client(server, tmp_path).history(t, *HANNOVER)
    assert server.n_requests > before
    np.testing.assert_allclose(hist.temp_c, expected(t, *CELL), atol=1e-4)
    assert rows(tmp_path, f"SELECT MIN(final) FROM series WHERE hour <= {last_stored + 40}") \
        == [(1,)]


def test_interior_nulls_in_old_data_are_interpolated(server: RunningServer,
                                                     tmp_path: Path) -> None:
    t = datetime(2024, 5, 10, 8, tzinfo=UTC)
    h0 = int(t.timestamp() // 3600)
    server.state.null_hours = {h0 - 30, h0 - 29}
    hist = make_client(server, tmp_path).history(t, *HANNOVER)
    assert np.flatnonzero(hist.interpolated).tolist() == [42, 43]
    a, b = truth_c(h0 - 31, *CELL), truth_c(h0 - 28, *CELL)
    assert hist.temp_c[42] == pytest.approx(a + (b - a) / 3, abs=1e-4)
    assert hist.temp_c[43] == pytest.approx(a + 2 * (b - a) / 3, abs=1e-4)


def test_out_of_range_400_is_a_clear_failure_not_retried(server: RunningServer,
                                                         tmp_path: Path) -> None:
    c = make_client(server, tmp_path)
    t = datetime(1939, 6, 1, tzinfo=UTC)
    stats = c.prefetch([WeatherQuery(t, *HANNOVER)])
    assert stats.requests == 1 and len(stats.failures) == 1
    assert "out of allowed range from 1940-01-01" in stats.failures[0].reason
    with pytest.raises(WeatherUnavailableError, match=r"refused.*1940-01-01"):
        c.history(t, *HANNOVER)
    assert server.n_requests == 1


def test_offline_missing_data_fails_clearly_without_a_request(server: RunningServer,
                                                              tmp_path: Path) -> None:
    c = make_client(server, tmp_path, offline=True)
    t = datetime(2024, 5, 10, 8, tzinfo=UTC)
    stats = c.prefetch([WeatherQuery(t, *HANNOVER)])
    assert stats.requests == 0 and stats.hours_missing == 78  # 72 + 2 * 3 margin
    with pytest.raises(WeatherUnavailableError,
                       match=r"offline.*72 of the 72 hours.*52.4000,9.7500.*"
                             r"2024-05-07T08:00Z..2024-05-10T07:00Z.*weather prefetch"):
        c.history(t, *HANNOVER)
    assert server.n_requests == 0


def test_no_internet_guard_is_active() -> None:
    import socket

    with pytest.raises(ConnectionRefusedError, match="loopback only"):
        socket.create_connection(("192.0.2.1", 80), timeout=1)


def test_non_final_values_are_reused_within_the_ttl_then_refetched(server: RunningServer,
                                                                    tmp_path: Path) -> None:
    server.state.now_utc = datetime(2024, 6, 15, 12, tzinfo=UTC)
    server.state.null_tail_hours = 24
    t = datetime(2024, 6, 13, 10, tzinfo=UTC)  # window inside the last 7 days: non-final
    c = make_client(server, tmp_path)
    c.history(t, *HANNOVER)
    with pytest.raises(WeatherGapError):
        c.history(t + timedelta(hours=30), *HANNOVER)  # touches the null tail
    with pytest.raises(WeatherGapError):
        c.history(t + timedelta(hours=31), *HANNOVER)
    # one request for 06-10..06-13, one for the new day 06-14; the null tail is not asked
    # for again in the same run
    assert server.n_requests == 2
    server.state.now_utc += timedelta(hours=1)
    make_client(server, tmp_path).history(t, *HANNOVER)
    assert server.n_requests == 2  # within volatile_ttl_h: reused
    server.state.now_utc += timedelta(hours=6)
    make_client(server, tmp_path).history(t, *HANNOVER)
    assert server.n_requests == 3  # stale: fetched again


def test_5xx_retries_are_the_sessions_and_stop_after_max_retries(server: RunningServer,
                                                                 tmp_path: Path) -> None:
    """urllib3's Retry does the 5xx retries; each attempt is logged; no second retry loop."""
    server.state.faults = [("status", 503)] * 10
    sleep = Recorder()
    c = make_client(server, tmp_path, sleep=sleep, max_retries=2)
    with pytest.raises(WeatherUnavailableError, match=r"failed 3 times.*HTTP 503"):
        c.prefetch([WeatherQuery(datetime(2024, 5, 10, 8, tzinfo=UTC), *HANNOVER)])
    assert server.n_requests == 3 and c.requests_made == 3
    assert len(sleep.sleeps) == 2 and 0.5 <= sleep.sleeps[0] <= 0.55 and 1.0 <= sleep.sleeps[1]
    assert rows(tmp_path, "SELECT status FROM fetch_log ORDER BY rowid") == [(503,)] * 3


def test_connection_errors_are_retried_then_a_clear_failure(tmp_path: Path) -> None:
    import socket

    with socket.socket() as s:  # a port on 127.0.0.1 that nothing listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    sleep = Recorder()
    cfg = WeatherConfig(provider="open-meteo", open_meteo_url=f"http://127.0.0.1:{port}",
                        store_path=str(tmp_path / "weather.sqlite"), backoff_s=0.5,
                        max_retries=2)
    c = WeatherClient(cfg, sleep=sleep)
    with pytest.raises(WeatherUnavailableError, match=r"failed 3 times.*ConnectionError"):
        c.prefetch([WeatherQuery(datetime(2024, 5, 10, 8, tzinfo=UTC), *HANNOVER)])
    assert c.requests_made == 3 and len(sleep.sleeps) == 2
