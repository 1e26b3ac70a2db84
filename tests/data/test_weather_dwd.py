"""DWD CDC hourly station files, built in tmp_path in the real format (weather.md 2.2)."""

from __future__ import annotations

import math
import zipfile
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np
import pytest

from sedift_data.errors import WeatherFileError, WeatherGapError, WeatherUnavailableError
from sedift_data.weather import WeatherClient, WeatherConfig
from sedift_data.weather._dwd import read_product, read_station_list

T0 = datetime(2024, 1, 10, tzinfo=UTC)
HOURS = 24 * 8

STATION_LIST = (
    "Stations_id von_datum bis_datum Stationshoehe geoBreite geoLaenge Stationsname "
    "Bundesland Abgabe\r\n"
    "----------- --------- --------- ------------- --------- --------- "
    "----------------------------------------- ---------- ------\r\n"
    "02014 19490101 20240601             59     52.4644    9.6779 Hannover"
    "                                 Niedersachsen                            Frei\r\n"
    "03379 19540601 20240601            515     48.1632   11.5429 München-Stadt"
    "                            Bayern                                   Frei\r\n"
    "03032 19470101 20240601             52     52.2100    7.8800 Münster/Osnabrück Flughafen"
    "               Nordrhein-Westfalen                      Frei\r\n"
)


def truth_c(i: int, station: int) -> float:
    return round(2.0 + 4.0 * math.sin(2 * math.pi * i / 24) + 0.01 * station, 1)


def product_text(station: int, *, missing: range | tuple[int, ...] = (),
                 absent: tuple[int, ...] = ()) -> str:
    lines = ["STATIONS_ID;MESS_DATUM;QN_9;TT_TU;RF_TU;eor"]
    for i in range(HOURS):
        if i in absent:
            continue
        t = T0 + timedelta(hours=i)
        value = "-999" if i in missing else f"{truth_c(i, station):6.1f}"
        lines.append(f"{station:11d};{t:%Y%m%d%H};    3;{value};  78.0;eor")
    return "\r\n".join(lines) + "\r\n"


def write_zip(folder: Path, station: int, **kw: object) -> Path:
    path = folder / f"stundenwerte_TU_{station:05d}_akt.zip"
    geo = ("Stations_id;Stationshoehe;Geogr.Breite;Geogr.Laenge;von_datum;bis_datum;"
           "Stationsname\r\n"
           f"{station:11d};   59.00;   52.4644;    9.6779;20080701;        ;Hannover\r\n")
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr(f"produkt_tu_stunde_20230101_20240117_{station:05d}.txt",
                    product_text(station, **kw))  # type: ignore[arg-type]
        zf.writestr(f"Metadaten_Geographie_{station:05d}.txt", geo.encode("latin-1"))
    return path


def dwd_client(tmp_path: Path, source: Path, **kw: object) -> WeatherClient:
    cfg = WeatherConfig(provider="dwd", path=str(source),
                        store_path=str(tmp_path / "store.sqlite"), **kw)  # type: ignore[arg-type]
    return WeatherClient(cfg)


def test_product_parsing_handles_crlf_missing_and_absent_rows(tmp_path: Path) -> None:
    path = tmp_path / "produkt_tu_stunde_20230101_20240117_02014.txt"
    path.write_bytes(product_text(2014, missing=(5, 6), absent=(9,)).encode("ascii"))
    p = read_product(path)
    assert p.station_id == "02014" and len(p.hours) == HOURS
    assert p.hours[0] == int(T0.timestamp() // 3600)  # MESS_DATUM is UTC
    assert math.isnan(p.temp_c[5]) and math.isnan(p.temp_c[6]) and math.isnan(p.temp_c[9])
    assert p.quality[9] == -1 and p.quality[0] == 3
    assert p.temp_c[7] == truth_c(7, 2014)


def test_station_list_is_latin1_fixed_width(tmp_path: Path) -> None:
    path = tmp_path / "TU_Stundenwerte_Beschreibung_Stationen.txt"
    path.write_bytes(STATION_LIST.encode("latin-1"))
    stations = {s.station_id: s for s in read_station_list(path)}
    assert set(stations) == {"02014", "03379", "03032"}
    assert stations["03379"].name == "München-Stadt"
    assert stations["03032"].name == "Münster/Osnabrück Flughafen"
    assert stations["03032"].state == "Nordrhein-Westfalen"
    assert (stations["02014"].lat, stations["02014"].lon) == (52.4644, 9.6779)
    assert stations["03379"].elevation_m == 515


def test_history_from_a_zip_with_known_values(tmp_path: Path) -> None:
    c = dwd_client(tmp_path, write_zip(tmp_path, 2014, missing=(100, 101)))
    capture = T0 + timedelta(hours=150, minutes=20)
    hist = c.history(capture, 52.37, 9.73)
    assert hist.cell == "station:02014" and hist.provider == "dwd" and hist.model == "TT_TU"
    k = 100 - (150 - 72)
    ok = [i for i in range(72) if i not in (k, k + 1)]
    expected = [truth_c(150 - 72 + i, 2014) for i in range(72)]
    np.testing.assert_allclose(hist.temp_c[ok], np.array(expected)[ok], atol=1e-5)
    assert np.flatnonzero(hist.interpolated).tolist() == [k, k + 1]
    assert c.prefetch([]).requests == 0


def test_long_minus_999_run_rejects_the_capture(tmp_path: Path) -> None:
    c = dwd_client(tmp_path, write_zip(tmp_path, 2014, missing=range(100, 111)))  # 11 h
    with pytest.raises(WeatherGapError, match=r"11 h gap 2024-01-14T04:00:00Z"):
        c.history(T0 + timedelta(hours=150), 52.37, 9.73)
    hist = dwd_client(tmp_path, tmp_path / "stundenwerte_TU_02014_akt.zip",
                      allow_gaps=True).history(T0 + timedelta(hours=150), 52.37, 9.73)
    assert not hist.complete and np.isnan(hist.temp_c).sum() == 11


def test_nearest_station_from_the_station_list(tmp_path: Path) -> None:
    folder = tmp_path / "dwd"
    folder.mkdir()
    write_zip(folder, 2014)
    write_zip(folder, 3379)
    (folder / "TU_Stundenwerte_Beschreibung_Stationen.txt").write_bytes(
        STATION_LIST.encode("latin-1"))
    c = dwd_client(tmp_path, folder)
    t = T0 + timedelta(days=5)
    assert c.history(t, 48.14, 11.58).cell == "station:03379"  # Munich
    assert c.history(t, 52.38, 9.73).cell == "station:02014"   # Hannover
    with pytest.raises(WeatherUnavailableError, match=r"nearest DWD station .* km"):
        c.history(t, 50.0, 8.0)  # Frankfurt: both stations far away


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("STATIONS_ID;DATE;TT\r\n", "lacks STATIONS_ID;MESS_DATUM;TT_TU"),
        ("STATIONS_ID;MESS_DATUM;QN_9;TT_TU;RF_TU;eor\r\n 2014;2024011000;3;warm;1;eor\r\n",
         "line 2: cannot parse"),
        ("STATIONS_ID;MESS_DATUM;QN_9;TT_TU;RF_TU;eor\r\n", "no data rows"),
    ],
)
def test_bad_product_file_names_file_and_line(tmp_path: Path, content: str,
                                              message: str) -> None:
    path = tmp_path / "produkt_tu_stunde_x_02014.txt"
    path.write_text(content, newline="")
    with pytest.raises(WeatherFileError, match=message) as info:
        read_product(path)
    assert str(path) in str(info.value)


def test_zip_without_product_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "stundenwerte_TU_02014_akt.zip"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("readme.txt", "nothing")
    with pytest.raises(WeatherFileError, match="expected one produkt_tu_stunde"):
        read_product(path)


def test_dwd_provider_refuses_a_file_that_is_no_product(tmp_path: Path) -> None:
    path = tmp_path / "notes.txt"
    path.write_text("hello\r\n")
    with pytest.raises(WeatherFileError, match="not a DWD hourly TU file"):
        dwd_client(tmp_path, path).history(T0 + timedelta(days=5), 52.4, 9.7)
