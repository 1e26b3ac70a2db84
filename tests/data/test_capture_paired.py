"""Capture from the paired-file layout (contract 2): rgb/ + thermal/ + pairs.csv."""

from __future__ import annotations

import csv
import hashlib
import pathlib
from datetime import UTC, datetime

import cv2
import numpy as np
import pytest

from sedift_data import read_capture
from sedift_data.capture import Position, find_captures
from sedift_data.errors import CaptureFormatError, SediftError
from sedift_data.flir import write_flir_jpeg
from sedift_data.radiometry import RadiometricParams, raw_to_temp_c, temp_c_to_raw

PARAMS = RadiometricParams.nominal(emissivity=0.9, object_distance_m=2.0, relative_humidity=0.4)
H, W = 24, 32


def _temps() -> np.ndarray:
    yy, xx = np.mgrid[0:H, 0:W]
    return (10.0 + xx * 0.5 + yy * 0.25).astype(np.float32)


def _rgb() -> np.ndarray:
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[..., 0] = 220  # red
    rgb[..., 2] = 30
    return rgb


def _layout(root: pathlib.Path, rows: list[dict[str, object]], thermals: dict[str, np.ndarray],
            *, rgb_ext: str = ".png") -> pathlib.Path:  # fmt: skip
    (root / "rgb").mkdir(parents=True)
    (root / "thermal").mkdir()
    for name, thermal in thermals.items():
        cv2.imwrite(str(root / "rgb" / f"{name}{rgb_ext}"), cv2.cvtColor(_rgb(), cv2.COLOR_RGB2BGR))
        ext = ".tiff" if thermal.dtype == np.float32 else ".png"
        assert cv2.imwrite(str(root / "thermal" / f"{name}{ext}"), thermal)
    columns = sorted({k for r in rows for k in r}, key=lambda c: (c != "name", c))
    with (root / "pairs.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=columns)
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return root


def _param_cols(p: RadiometricParams) -> dict[str, object]:
    return {k: repr(v) for k, v in p.to_dict().items()}


def test_raw_counts_pair(tmp_path: pathlib.Path) -> None:
    raw = temp_c_to_raw(_temps(), PARAMS, as_uint16=True)
    root = _layout(
        tmp_path / "s",
        [{"name": "p1", "time_utc": "2024-05-01T12:30:00+02:00", "lat": "-33.5", "lon": "-70.25",
          "alt_m": "520", "camera_model": "Rig X", "camera_serial": "42", **_param_cols(PARAMS)}],
        {"p1": raw},
    )  # fmt: skip
    cap = read_capture(root / "thermal" / "p1.png")
    np.testing.assert_array_equal(cap.raw, raw)
    np.testing.assert_allclose(cap.temp_c, _temps(), atol=0.02)
    np.testing.assert_array_equal(cap.temp_c, raw_to_temp_c(raw, PARAMS))
    assert cap.params == PARAMS
    assert cap.time_utc == datetime(2024, 5, 1, 10, 30, tzinfo=UTC) and cap.time_source == "csv"
    assert cap.position == Position(-33.5, -70.25, 520.0)
    assert cap.camera.model == "Rig X" and cap.camera.serial == "42"
    assert cap.visible is not None and cap.visible.shape == (48, 64, 3)
    assert tuple(int(v) for v in cap.visible[0, 0]) == (220, 0, 30)  # RGB order
    rgb_bytes = (root / "rgb" / "p1.png").read_bytes()
    th_bytes = (root / "thermal" / "p1.png").read_bytes()
    assert cap.sha256 == hashlib.sha256(rgb_bytes + th_bytes).hexdigest()
    # the rgb file, or the suffix-less thermal path, name the same pair
    assert read_capture(root / "rgb" / "p1.png").sha256 == cap.sha256
    assert read_capture(root / "thermal" / "p1").sha256 == cap.sha256


def test_float_celsius_pair_with_and_without_params(tmp_path: pathlib.Path) -> None:
    temps = _temps()
    temps[0, 0] = np.nan
    root = _layout(
        tmp_path / "f",
        [{"name": "a", "time_utc": "2024-01-01T00:00:00Z", "lat": "", "lon": "", "alt_m": "",
          **_param_cols(PARAMS)},
         {"name": "b", "time_utc": "", "lat": "", "lon": "", "alt_m": ""}],
        {"a": temps, "b": temps},
    )  # fmt: skip
    a = read_capture(root / "thermal" / "a.tiff")
    np.testing.assert_array_equal(a.temp_c, temps)  # temperatures taken as they are
    np.testing.assert_array_equal(a.raw[1:], temp_c_to_raw(temps[1:], PARAMS, as_uint16=True))
    assert a.raw[0, 0] == 0 and a.extra["raw_unit"] == "counts"
    assert a.position is None and a.time_utc == datetime(2024, 1, 1, tzinfo=UTC)
    b = read_capture(root / "thermal" / "b.tiff")
    assert b.params is None and b.extra["raw_unit"] == "centikelvin"
    assert b.time_utc is None and b.time_source is None
    assert int(b.raw[1, 1]) == round((float(temps[1, 1]) + 273.15) * 100)
    assert b.raw[0, 0] == 0


def test_find_captures_mixes_flir_and_pairs(tmp_path: pathlib.Path) -> None:
    raw = temp_c_to_raw(_temps(), PARAMS, as_uint16=True)
    _layout(
        tmp_path / "pairs",
        [{"name": n, "time_utc": "", **_param_cols(PARAMS)} for n in ("x", "y", "ghost")],
        {"x": raw, "y": raw, "orphan": raw},
        rgb_ext=".jpg",
    )
    write_flir_jpeg(tmp_path / "flir" / "f.jpg", raw=raw, params=PARAMS)
    found = find_captures(tmp_path)
    kinds = {(c.kind, c.name) for c in found}
    assert kinds == {("paired", "x"), ("paired", "y"), ("paired", "ghost"), ("paired", "orphan"),
                     ("flir", "f")}  # fmt: skip
    # rgb/*.jpg of the pairs are not listed again as FLIR candidates
    ok, bad = [], {}
    for c in found:
        try:
            read_capture(c.path)
            ok.append(c.name)
        except SediftError as err:
            bad[c.name] = str(err)
    assert sorted(ok) == ["f", "x", "y"]
    assert "no thermal/ghost" in bad["ghost"]
    assert "no row" in bad["orphan"]


@pytest.mark.parametrize(
    "row, match",
    [
        ({"time_utc": "2024-05-01T12:30:00"}, "no zone"),
        ({"time_utc": "yesterday"}, "ISO 8601"),
        ({"lat": "12.0", "lon": ""}, "both"),
        ({"lat": "95", "lon": "0"}, "latitude"),
        ({"lat": "abc", "lon": "0"}, "not a number"),
        ({"planck_r1": ""}, "planck_r1"),
        ({"emissivity": "0"}, "emissivity"),
    ],
)
def test_bad_rows_give_typed_errors(
    tmp_path: pathlib.Path, row: dict[str, str], match: str
) -> None:
    raw = temp_c_to_raw(_temps(), PARAMS, as_uint16=True)
    full = {"name": "p", "time_utc": "", "lat": "", "lon": "", "alt_m": "", **_param_cols(PARAMS)}
    full.update(row)
    root = _layout(tmp_path / "b", [full], {"p": raw})
    with pytest.raises(CaptureFormatError, match=match):
        read_capture(root / "thermal" / "p.png")


def test_bad_layouts(tmp_path: pathlib.Path) -> None:
    raw = temp_c_to_raw(_temps(), PARAMS, as_uint16=True)
    root = _layout(tmp_path / "nop", [{"name": "p", "time_utc": ""}], {"p": raw})
    with pytest.raises(CaptureFormatError, match=r"raw counts.*no radiometric columns"):
        read_capture(root / "thermal" / "p.png")
    root = _layout(tmp_path / "typo", [{"name": "p", "emisivity": "0.9"}], {"p": raw})
    with pytest.raises(CaptureFormatError, match="unknown column"):
        read_capture(root / "thermal" / "p.png")
    with pytest.raises(CaptureFormatError, match="unknown column"):
        find_captures(tmp_path / "typo")
    root = _layout(tmp_path / "dup", [{"name": "p"}, {"name": "p"}], {"p": raw})
    with pytest.raises(CaptureFormatError, match="duplicate"):
        read_capture(root / "thermal" / "p.png")
    root = _layout(tmp_path / "rgbthermal", [{"name": "p", **_param_cols(PARAMS)}], {"p": raw})
    cv2.imwrite(str(root / "thermal" / "p.png"), np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(CaptureFormatError, match="one channel"):
        read_capture(root / "thermal" / "p.png")
    (root / "thermal" / "p.png").write_bytes(b"\x89PNG\r\n\x1a\n garbage")
    with pytest.raises(CaptureFormatError, match="cannot decode"):
        read_capture(root / "thermal" / "p.png")
    cv2.imwrite(str(root / "thermal" / "p.png"), np.zeros((4, 4), np.uint8))
    with pytest.raises(CaptureFormatError, match="uint8"):
        read_capture(root / "thermal" / "p.png")


def test_summary_of_a_pair(tmp_path: pathlib.Path) -> None:
    from sedift_data.capture import describe_capture

    root = _layout(tmp_path / "s", [{"name": "a", "time_utc": "", "lat": "1", "lon": "2"}],
                   {"a": _temps()})  # fmt: skip
    summary = describe_capture(root / "thermal" / "a.tiff")
    text = summary.to_text()
    assert "(paired layout)" in text and "params    none" in text
    assert "position  1.000000, 2.000000" in text and "time      unknown" in text
    d = summary.to_dict()
    assert d["raw"]["encoding"] == "centikelvin"
    assert d["temp_c"]["min"] == float(_temps().min())
