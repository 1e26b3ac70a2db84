"""``sedift-data weather``: history, prefetch, import, export, status."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
import zipfile
from datetime import UTC, datetime, timedelta
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest
from click.testing import CliRunner

from sedift_cli.data import cli

T0 = datetime(2024, 3, 1, tzinfo=UTC)


def _server_module() -> ModuleType:
    path = Path(__file__).parents[1] / "data" / "_openmeteo_server.py"
    spec = importlib.util.spec_from_file_location("_openmeteo_server_cli", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses need the module registered
    spec.loader.exec_module(module)
    return module


def truth_c(h: int) -> float:
    return round(3.0 + 5.0 * math.sin(2 * math.pi * h / 24), 2)


def write_csv(path: Path, days: int = 6) -> Path:
    lines = ["time_utc,temp_c"]
    for h in range(days * 24):
        lines.append(f"{T0 + timedelta(hours=h):%Y-%m-%dT%H:%M:%SZ},{truth_c(h)}")
    path.write_text("\n".join(lines) + "\n")
    return path


def run(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(cli, ["weather", *args])
    return result.exit_code, result.output


def test_history_json_from_csv(tmp_path: Path) -> None:
    src = write_csv(tmp_path / "weather.csv")
    code, out = run("history", "--provider", "csv", "--source", str(src), "--store",
                    str(tmp_path / "s.sqlite"), "--lat", "52.4", "--lon", "9.7",
                    "--time", "2024-03-05T12:34:00Z", "--json")
    assert code == 0, out
    data = json.loads(out)
    h0 = 4 * 24 + 12
    assert data["temp_c"] == pytest.approx([truth_c(h0 - 72 + k) for k in range(72)], abs=1e-3)
    assert data["start_utc"] == "2024-03-02T12:00:00Z"
    assert data["time_source"] == "utc" and data["alignment"] == "hour_start_before_capture"


def test_history_local_time_uses_the_gps_zone(tmp_path: Path) -> None:
    src = write_csv(tmp_path / "weather.csv")
    code, out = run("history", "--provider", "csv", "--source", str(src), "--store",
                    str(tmp_path / "s.sqlite"), "--lat", "52.4", "--lon", "9.7",
                    "--time", "2024-03-05T13:34:00")
    assert code == 0, out
    assert "capture 2024-03-05T12:34:00Z (gps-position)" in out
    assert "2024-03-05T11:00Z" in out and len(out.strip().splitlines()) == 73


def test_open_meteo_history_then_offline_and_status(tmp_path: Path) -> None:
    srv_mod = _server_module()
    store = str(tmp_path / "s.sqlite")
    with srv_mod.archive_server() as srv:
        code, out = run("history", "--open-meteo-url", srv.url, "--store", store,
                        "--lat", "52.4", "--lon", "9.75", "--time", "2024-05-10T08:00:00Z",
                        "--json")
        assert code == 0, out
        h0 = int(datetime(2024, 5, 10, 8, tzinfo=UTC).timestamp() // 3600)
        assert json.loads(out)["temp_c"][-1] == pytest.approx(
            srv_mod.truth_c(h0 - 1, 52.4, 9.75), abs=1e-3)
        assert srv.n_requests == 1
    # offline: what is stored answers, what is not fails in one clean line
    code, out = run("history", "--offline", "--store", store, "--lat", "52.4", "--lon", "9.75",
                    "--time", "2024-05-10T09:00:00Z")
    assert code == 0, out
    code, out = run("history", "--offline", "--store", store, "--lat", "52.4", "--lon", "9.75",
                    "--time", "2024-08-10T09:00:00Z")
    assert code == 1 and "Traceback" not in out
    assert "Error:" in out and "offline" in out and "weather prefetch" in out
    code, out = run("status", "--store", store)
    assert code == 0 and "open-meteo" in out and "52.4000,9.7500" in out
    assert "1 requests logged" in out


def test_import_dwd_and_csv_then_export_round_trip(tmp_path: Path) -> None:
    store = str(tmp_path / "s.sqlite")
    zpath = tmp_path / "stundenwerte_TU_02014_akt.zip"
    rows = ["STATIONS_ID;MESS_DATUM;QN_9;TT_TU;RF_TU;eor"]
    for h in range(48):
        value = "-999" if h == 7 else f"{truth_c(h):6.1f}"
        rows.append(f"       2014;{T0 + timedelta(hours=h):%Y%m%d%H};    3;{value};  80.0;eor")
    with zipfile.ZipFile(zpath, "w") as zf:
        zf.writestr("produkt_tu_stunde_20240301_20240302_02014.txt", "\r\n".join(rows) + "\r\n")
    src = write_csv(tmp_path / "weather.csv")
    code, out = run("import", str(zpath), str(src), "--store", store)
    assert code == 0, out
    assert "48 hours imported as dwd/TT_TU" in out and "144 hours imported as csv/csv" in out
    code, out = run("import", str(src), "--store", store)
    assert "already in the store" in out
    out_csv = tmp_path / "out.csv"
    code, out = run("export", str(out_csv), "--provider", "csv", "--store", store)
    assert code == 0, out
    assert out_csv.read_text() == src.read_text()
    code, out = run("status", "--store", store)
    assert "station:02014" in out and "any" in out


def test_prefetch_capture_dirs_counts_requests(tmp_path: Path) -> None:
    cv2 = pytest.importorskip("cv2")
    folder = tmp_path / "session"
    (folder / "rgb").mkdir(parents=True)
    (folder / "thermal").mkdir()
    lines = ["name,time_utc,lat,lon,alt_m"]
    for i in range(6):
        name = f"p{i}"
        cv2.imwrite(str(folder / "rgb" / f"{name}.png"), np.zeros((8, 6, 3), np.uint8))
        cv2.imwrite(str(folder / "thermal" / f"{name}.tiff"), np.full((4, 3), 20, np.float32))
        when = datetime(2024, 5, 3 + i, 10, tzinfo=UTC)
        lines.append(f"{name},{when:%Y-%m-%dT%H:%M:%SZ},52.40{i},9.75,60")
    lines.append("p6,,52.4,9.75,60")  # no time: skipped, not an error
    cv2.imwrite(str(folder / "rgb" / "p6.png"), np.zeros((8, 6, 3), np.uint8))
    cv2.imwrite(str(folder / "thermal" / "p6.tiff"), np.full((4, 3), 20, np.float32))
    (folder / "pairs.csv").write_text("\n".join(lines) + "\n")
    srv_mod = _server_module()
    store = str(tmp_path / "s.sqlite")
    with srv_mod.archive_server() as srv:
        code, out = run("prefetch", str(folder), "--open-meteo-url", srv.url, "--store", store)
        assert code == 0, out
        assert "captures: 7  with time and position: 6  skipped: 1" in out
        assert "requests: 1" in out and srv.n_requests == 1
        code, out = run("prefetch", str(folder), "--open-meteo-url", srv.url, "--store", store)
        assert "requests: 0" in out and srv.n_requests == 1


def test_missing_source_is_a_usage_error(tmp_path: Path) -> None:
    code, out = run("history", "--provider", "dwd", "--lat", "1", "--lon", "1",
                    "--time", "2024-01-01T00:00:00Z", "--store", str(tmp_path / "s.sqlite"))
    assert code == 2 and "--source" in out


def test_status_without_a_store(tmp_path: Path) -> None:
    code, out = run("status", "--store", str(tmp_path / "none.sqlite"))
    assert code == 0 and "no store yet" in out
