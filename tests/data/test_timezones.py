"""sedift_data.weather.timezones: zone lookup and the one capture-time rule (known answers)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta, timezone

import pytest

from sedift_data import DEFAULT_TZ, CaptureTimeError, Position, check_zone, resolve_capture_time
from sedift_data.weather.timezones import zone_from_position


@pytest.mark.parametrize(
    ("lat", "lon", "zone"),
    [
        (52.37, 9.73, "Europe/Berlin"),  # Hannover
        (40.71, -74.01, "America/New_York"),
        (35.68, 139.69, "Asia/Tokyo"),
        (-33.87, 151.21, "Australia/Sydney"),
    ],
)
def test_zone_from_position_known_answers(lat: float, lon: float, zone: str) -> None:
    assert zone_from_position(lat, lon) == zone


def test_the_rule_takes_a_position_and_guesses_nothing() -> None:
    local = datetime(2024, 1, 15, 9, 0)  # winter: Tokyo +9, New York -5
    tokyo, _ = resolve_capture_time(None, local, Position(35.68, 139.69))
    new_york, source = resolve_capture_time(None, local, Position(40.71, -74.01))
    assert tokyo == datetime(2024, 1, 15, 0, 0, tzinfo=UTC) and source == "gps-position"
    assert new_york - tokyo == timedelta(hours=14)
    # an aware local time is taken as is, whatever the position says
    aware = datetime(2024, 1, 15, 9, 0, tzinfo=timezone(timedelta(hours=2)))
    assert resolve_capture_time(None, aware, Position(40.71, -74.01)) == (
        datetime(2024, 1, 15, 7, 0, tzinfo=UTC), "utc")  # fmt: skip
    assert DEFAULT_TZ is None
    with pytest.raises(CaptureTimeError) as err:
        resolve_capture_time(None, local)
    assert err.value.reason == "no-time-zone" and "2024-01-15T09:00:00" in str(err.value)
    with pytest.raises(ValueError, match="naive"):
        resolve_capture_time(local, None)


def test_the_rule_takes_one_position_type() -> None:
    """A ``(lat, lon)`` tuple (the shape the build used to pass around) is refused by name."""
    local = datetime(2024, 1, 15, 9, 0)
    with pytest.raises(TypeError, match=r"Position or None, got tuple .*Position\(lat, lon\)"):
        resolve_capture_time(None, local, (40.71, -74.01))  # type: ignore[arg-type]


def test_check_zone() -> None:
    assert str(check_zone("Europe/Berlin")) == "Europe/Berlin"
    for bad in ("Mars/Olympus", "", "../etc/passwd"):
        with pytest.raises(ValueError, match="unknown time zone"):
            check_zone(bad)


def test_capture_time_error_crosses_processes() -> None:
    import pickle

    err = CaptureTimeError("no zone", reason="no-time-zone", path="a.jpg")
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is CaptureTimeError and back.reason == "no-time-zone"
    assert str(back) == "a.jpg: no zone"
    assert isinstance(back, ValueError)
