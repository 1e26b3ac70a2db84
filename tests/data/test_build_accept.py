"""The accept phase of a build (assemble.accept.decide) and the columns of an item (known answers).

No file is read: scans are made by hand, so each rule is seen on its own. A capture's position
stays one :class:`~sedift_data.Position` from the scan to the item; only ``meta_row`` (through
``time_source_column``) turns it into columns.
"""

from __future__ import annotations

from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np

from sedift_data import BuildConfig, Position
from sedift_data.assemble.accept import Candidate, decide
from sedift_data.assemble.discover import CaptureRef
from sedift_data.assemble.plan import Item, Scan, time_source_column
from sedift_data.assemble.rejects import Reject


def _scan(name: str, **kw: Any) -> Scan:
    ref = CaptureRef(path=Path(f"/x/{name}.jpg"), source=f"captures/urban/{name}.jpg",
                     kind="flir", name=name, category="urban", group="captures/urban")
    return Scan(ref=ref, sha256=name * 4, time_source="flir-camerainfo", **kw)


def _config(**kw: Any) -> BuildConfig:
    return BuildConfig(capture_dirs=("c",), rig="r.json", out="o", **kw)


def test_positions_and_zones_travel_as_typed_values() -> None:
    gps = Position(52.37, 9.73, 55.0)  # Hannover: Europe/Berlin
    local = datetime(2024, 1, 15, 12, 0)  # winter: UTC+1
    aware = datetime(2024, 1, 15, 12, 0, tzinfo=UTC)
    scans = [
        _scan("a", time_local=local, position=gps),
        _scan("b", time_utc=aware),  # no GPS: the default position
        _scan("c", time_local=local),  # no GPS: the default position's zone
    ]
    rejects: list[Reject] = []
    got = decide(scans, _config(default_position=(35.68, 139.69)), rejects)
    assert not rejects
    a, b, c = got
    assert isinstance(a, Candidate) and a.position is gps and a.position_source == "capture"
    assert (a.time_utc, a.zone_source) == (datetime(2024, 1, 15, 11, 0, tzinfo=UTC),
                                           "gps-position")
    assert b.position == Position(35.68, 139.69) and b.position.alt_m is None
    assert (b.position_source, b.zone_source, b.time_utc) == ("default", "utc", aware)
    assert c.time_utc == datetime(2024, 1, 15, 3, 0, tzinfo=UTC)  # Tokyo, UTC+9


def test_rejects_name_the_missing_piece() -> None:
    scans = [
        _scan("a", time_local=datetime(2024, 1, 15, 12, 0)),  # no GPS, no default
        _scan("b", position=Position(1.0, 2.0)),  # no time
        _scan("c", error="truncated", error_reason="unreadable"),
    ]
    rejects: list[Reject] = []
    assert decide(scans, _config(), rejects) == []
    assert [(r.source.split("/")[-1], r.reason) for r in rejects] == [
        ("a.jpg", "no-position"), ("b.jpg", "no-time"), ("c.jpg", "unreadable")]  # fmt: skip


def test_time_source_column_known_answers() -> None:
    assert time_source_column("flir-camerainfo", "utc") == "flir-camerainfo"
    assert time_source_column("exif", "default-tz") == "exif+default-tz"
    assert time_source_column(None, "gps-position") == "unknown+gps-position"


def test_item_key_parts_write_the_position_as_before() -> None:
    """The build key (a shard attribute) still sees repr(lat), repr(lon), repr(alt_m)."""
    item = Item(path="p", source="s", sha256="ab", split="train", category="urban",
                time_utc=datetime(2024, 1, 1, tzinfo=UTC), time_source="exif",
                zone_source="gps-position", position=Position(52.1, 9.5), position_source="capture",
                weather=np.zeros(72, np.float32), weather_interpolated=np.zeros(72, bool),
                weather_provider="csv", weather_cell="c", weather_model="m")
    parts = item.key_parts()
    assert parts[5:10] == ["exif+gps-position", "52.1", "9.5", "None", "capture"]
