"""Window convention, gap policy and capture-time resolution of the weather history."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone

import numpy as np
import pytest

from sedift_data.errors import CaptureTimeError, WeatherGapError
from sedift_data.metadata import Position
from sedift_data.weather import WeatherQuery, resolve_capture_time
from sedift_data.weather.history import HOURS, fill_gaps, history_hours, hour_to_datetime


def test_window_is_the_72_whole_hours_before_the_capture_hour() -> None:
    first, last = history_hours(datetime(2024, 3, 1, 12, 34, 56, tzinfo=UTC))
    assert hour_to_datetime(first) == datetime(2024, 2, 27, 12, tzinfo=UTC)
    assert hour_to_datetime(last) == datetime(2024, 3, 1, 11, tzinfo=UTC)
    assert last - first + 1 == HOURS
    # a capture exactly on the hour: that hour is not part of its history
    first2, last2 = history_hours(datetime(2024, 3, 1, 12, 0, tzinfo=UTC))
    assert (first2, last2) == (first, last)


def test_window_uses_the_utc_instant_not_the_wall_clock() -> None:
    berlin_summer = timezone(timedelta(hours=2))
    a = history_hours(datetime(2024, 6, 1, 14, 10, tzinfo=berlin_summer))
    b = history_hours(datetime(2024, 6, 1, 12, 10, tzinfo=UTC))
    assert a == b


def test_query_refuses_naive_times_and_bad_coordinates() -> None:
    with pytest.raises(ValueError, match="timezone-aware"):
        WeatherQuery(datetime(2024, 3, 1, 12), 52.0, 9.0)
    with pytest.raises(ValueError, match="lat"):
        WeatherQuery(datetime(2024, 3, 1, 12, tzinfo=UTC), 95.0, 9.0)


def _filled(values: np.ndarray, **kw: object) -> tuple[np.ndarray, np.ndarray, bool]:
    opts = dict(first_hour=0, margin=3, max_gap_hours=3, allow_gaps=False, what="capture X")
    opts.update(kw)
    return fill_gaps(values, **opts)  # type: ignore[arg-type]


def test_short_interior_gap_is_interpolated_and_masked() -> None:
    v = np.arange(78, dtype=np.float64)  # a ramp: linear interpolation recovers it exactly
    v[10:13] = np.nan
    temp, mask, complete = _filled(v)
    np.testing.assert_allclose(temp, np.arange(3, 75), atol=1e-5)
    assert complete
    assert mask.tolist() == [7 <= i < 10 for i in range(72)]


def test_gap_at_window_edge_uses_the_margin_neighbours() -> None:
    v = np.arange(78, dtype=np.float64)
    v[2:5] = np.nan  # hours -1..+1 around the window start
    temp, mask, _ = _filled(v)
    assert temp[0] == pytest.approx(3.0) and temp[1] == pytest.approx(4.0)
    assert mask[:2].tolist() == [True, True]


def test_long_gap_raises_naming_capture_and_hours() -> None:
    v = np.ones(78)
    v[20:24] = np.nan
    with pytest.raises(WeatherGapError, match=r"capture X.*4 h gap 1970-01-01T20:00:00Z"):
        _filled(v)


def test_edge_gap_raises_and_is_never_extrapolated() -> None:
    v = np.ones(78)
    v[70:] = np.nan  # runs off the end of the fetched data: no right neighbour
    with pytest.raises(WeatherGapError, match="edge"):
        _filled(v, max_gap_hours=10)
    temp, mask, complete = _filled(v, max_gap_hours=10, allow_gaps=True)
    assert not complete
    assert np.isnan(temp[67:]).all() and not mask.any()


def test_gap_only_in_the_margin_is_ignored() -> None:
    v = np.ones(78)
    v[:3] = np.nan
    temp, mask, complete = _filled(v)
    assert complete and not mask.any() and (temp == 1).all()


def test_capture_time_sources(monkeypatch: pytest.MonkeyPatch) -> None:
    aware = datetime(2024, 3, 31, 10, 0, tzinfo=UTC)
    assert resolve_capture_time(aware, None, None) == (aware, "utc")
    # Hannover: tzfpy gives Europe/Berlin; summer time began 2024-03-31 at 01:00Z
    t, source = resolve_capture_time(None, datetime(2024, 3, 31, 12, 0), Position(52.37, 9.73))
    assert (t, source) == (datetime(2024, 3, 31, 10, 0, tzinfo=UTC), "gps-position")
    t, source = resolve_capture_time(None, datetime(2024, 3, 30, 12, 0), Position(52.37, 9.73))
    assert t == datetime(2024, 3, 30, 11, 0, tzinfo=UTC)
    # no position: the configured default zone
    t, source = resolve_capture_time(None, datetime(2024, 7, 1, 12, 0), None,
                                     default_tz="America/New_York")
    assert (t, source) == (datetime(2024, 7, 1, 16, 0, tzinfo=UTC), "default-tz")
    # ambiguous wall time at the DST end: the first occurrence (still CEST, +2)
    t, _ = resolve_capture_time(
        None, datetime(2024, 10, 27, 2, 30), None, default_tz="Europe/Berlin"
    )
    assert t == datetime(2024, 10, 27, 0, 30, tzinfo=UTC)
    with pytest.raises(CaptureTimeError, match="neither") as no_time:
        resolve_capture_time(None, None, None)
    assert no_time.value.reason == "no-time"
    # no position and no default zone: nothing is guessed
    with pytest.raises(CaptureTimeError, match="default_tz") as no_zone:
        resolve_capture_time(None, datetime(2024, 7, 1, 12, 0), None)
    assert no_zone.value.reason == "no-time-zone"
    with pytest.raises(ValueError, match="unknown time zone"):
        resolve_capture_time(None, datetime(2024, 7, 1, 12, 0), None, default_tz="Mars/Olympus")


def test_day_spans_merge_close_days_and_split_long_ones() -> None:
    from sedift_data.weather._plan import day_spans, merge_ranges

    assert day_spans([5, 1, 2, 4, 10], merge_gap_days=2, max_span_days=92) == [(1, 5), (10, 10)]
    assert day_spans(range(200), merge_gap_days=2, max_span_days=92) == [
        (0, 91), (92, 183), (184, 199)]
    assert day_spans([], merge_gap_days=2, max_span_days=92) == []
    assert merge_ranges([(10, 20), (0, 5), (6, 8), (15, 30)]) == [(0, 8), (10, 30)]
