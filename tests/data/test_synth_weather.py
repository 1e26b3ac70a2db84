"""The synthetic site weather: determinism, diurnal and multi-day variation, CSV format."""

from __future__ import annotations

import pathlib
from datetime import UTC, datetime, timedelta

import numpy as np
import pytest

from sedift_data.synth import make_weather_series

START = datetime(2024, 2, 27, tzinfo=UTC)


def _series(seed: int = 0, hours: int = 24 * 14):  # type: ignore[no-untyped-def]
    return make_weather_series(start_utc=START, hours=hours, lat=52.37, lon=9.73, seed=seed)


def test_deterministic_for_a_seed() -> None:
    assert np.array_equal(_series(5).temp_c, _series(5).temp_c)
    assert not np.array_equal(_series(5).temp_c, _series(6).temp_c)


def test_diurnal_cycle_and_weather_fronts() -> None:
    s = _series(0)
    t = s.temp_c.reshape(14, 24)  # UTC days; Hannover solar noon is about 11:20 UTC
    afternoon, night = t[:, 13:16].mean(), t[:, 1:5].mean()
    assert afternoon - night > 3.0
    daily = t.mean(axis=1)
    assert daily.max() - daily.min() > 3.0  # multi-day variation (fronts, slow drift)
    assert -15.0 < s.temp_c.min() and s.temp_c.max() < 25.0  # plausible for early March


def test_history_is_the_72_hours_before_the_capture_hour() -> None:
    s = _series(0)
    capture = START + timedelta(hours=100, minutes=34)
    hist = s.history(capture)
    assert hist.dtype == np.float32 and hist.shape == (72,)
    assert np.array_equal(hist, s.temp_c[28:100].astype(np.float32))
    with pytest.raises(ValueError, match="72 hours"):
        s.history(START + timedelta(hours=50))


def test_csv_reads_back_with_the_weather_package(tmp_path: pathlib.Path) -> None:
    from sedift_data.weather._csv import read_weather_csv

    s = _series(0, hours=100)
    path = tmp_path / "weather.csv"
    path.write_text(s.to_csv_text())
    lines = path.read_text().splitlines()
    assert lines[0] == "time_utc,temp_c" and lines[1].startswith("2024-02-27T00:00:00Z,")
    (series,) = read_weather_csv(path)
    assert len(series.temp_c) == 100
    assert np.array_equal(np.asarray(series.temp_c, dtype=np.float64), s.temp_c)


def test_rejects_naive_or_unaligned_start() -> None:
    with pytest.raises(ValueError, match="aware"):
        make_weather_series(start_utc=datetime(2024, 3, 1), hours=5, lat=0, lon=0, seed=0)
    with pytest.raises(ValueError, match="on the hour"):
        make_weather_series(start_utc=START + timedelta(minutes=5), hours=5, lat=0, lon=0, seed=0)
