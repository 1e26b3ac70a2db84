"""Capture from FLIR files: read_capture and find_captures."""

from __future__ import annotations

import pathlib
from datetime import UTC, datetime

import numpy as np
import pytest

import sedift_data
from sedift_data import Capture, Position, read_capture
from sedift_data.capture import find_captures
from sedift_data.errors import FlirFormatError, InputNotFoundError
from sedift_data.flir import write_fff, write_flir_jpeg
from sedift_data.radiometry import RadiometricParams, temp_c_to_raw

PARAMS = RadiometricParams.nominal(emissivity=0.96, object_distance_m=4.0)


def _write(path: pathlib.Path, **kw: object) -> pathlib.Path:
    temp = np.linspace(5.0, 45.0, 32 * 24).reshape(32, 24)
    raw = temp_c_to_raw(temp, PARAMS, as_uint16=True)
    vis = np.full((64, 48, 3), (10, 120, 240), np.uint8)
    return write_flir_jpeg(path, raw=raw, params=PARAMS, visible=vis, **kw)  # type: ignore[arg-type]


def test_read_capture_flir_contract(tmp_path: pathlib.Path) -> None:
    t = datetime(2025, 1, 2, 3, 4, 5, 6000, tzinfo=UTC)
    path = _write(
        tmp_path / "c.jpg", time_utc=t, tz_offset_min=330, position=Position(12.5, 77.25, 900.0)
    )
    cap = read_capture(path)
    assert isinstance(cap, Capture)
    assert (
        cap.visible is not None
        and cap.visible.dtype == np.uint8
        and cap.visible.shape == (64, 48, 3)
    )
    assert np.abs(cap.visible[0, 0].astype(int) - (10, 120, 240)).max() <= 3  # RGB order
    assert cap.raw.dtype == np.uint16 and cap.raw.shape == (32, 24)
    assert cap.temp_c.dtype == np.float32 and cap.temp_c.shape == (32, 24)
    assert (
        abs(float(cap.temp_c[0, 0]) - 5.0) < 0.05 and abs(float(cap.temp_c[-1, -1]) - 45.0) < 0.05
    )
    assert cap.time_utc == t and cap.time_source == "flir-camerainfo"
    assert cap.time_local == datetime(2025, 1, 2, 8, 34, 5, 6000)
    assert cap.position == Position(12.5, 77.25, 900.0)
    assert isinstance(cap.params, RadiometricParams)
    assert cap.camera.model == "FLIR ONE Pro"
    assert cap.source == path
    import hashlib

    assert cap.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert sedift_data.read_capture is read_capture


def test_read_capture_fff_and_no_visible(tmp_path: pathlib.Path) -> None:
    raw = np.full((10, 12), 15000, np.uint16)
    path = write_fff(tmp_path / "a.fff", raw=raw, params=PARAMS)
    cap = read_capture(path)
    assert cap.visible is None and cap.visible_size_wh is None
    np.testing.assert_array_equal(cap.raw, raw)
    cap2 = read_capture(_write(tmp_path / "v.jpg"), decode_visible=False)
    assert cap2.visible is None


def test_read_capture_errors_name_the_file(tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputNotFoundError, match=r"nope\.jpg"):
        read_capture(tmp_path / "nope.jpg")
    plain = tmp_path / "plain.jpg"
    import cv2

    _, buf = cv2.imencode(".jpg", np.zeros((8, 8, 3), np.uint8))
    plain.write_bytes(buf.tobytes())
    with pytest.raises(FlirFormatError, match=r"plain\.jpg: no FLIR APP1 segment"):
        read_capture(plain)


def test_find_captures_lists_flir_candidates(tmp_path: pathlib.Path) -> None:
    _write(tmp_path / "b" / "two.JPG")
    _write(tmp_path / "a" / "one.jpg")
    write_fff(tmp_path / "a" / "three.fff", raw=np.ones((4, 4), np.uint16) * 9000, params=PARAMS)
    (tmp_path / "a" / "notes.txt").write_text("x")
    (tmp_path / "a" / "not_flir.jpeg").write_bytes(b"\xff\xd8\xff\xd9")
    found = find_captures(tmp_path)
    names = [c.path.relative_to(tmp_path).as_posix() for c in found]
    assert names == ["a/not_flir.jpeg", "a/one.jpg", "a/three.fff", "b/two.JPG"]
    assert {c.kind for c in found} == {"flir"}
    with pytest.raises(InputNotFoundError):
        find_captures(tmp_path / "missing")


def test_summary_is_strict_json_even_with_damaged_fields(tmp_path: pathlib.Path) -> None:
    import json
    import struct

    from sedift_data.capture import summarize_capture

    path = _write(tmp_path / "d.jpg")
    data = bytearray(path.read_bytes())
    cam = data.rindex(b"FLIR ONE Pro") - 0xD4  # CameraInfo start (model at 0xd4; EXIF comes first)
    struct.pack_into("<f", data, cam + 0x90, float("nan"))  # camera range max: damaged
    path.write_bytes(bytes(data))
    summary = summarize_capture(read_capture(path))
    text = json.dumps(summary.to_dict(), allow_nan=False)
    assert json.loads(text)["format"]["camera_temp_range_c"][1] is None
    assert "temp      5.00 .. 45.00 °C" in summary.to_text()
