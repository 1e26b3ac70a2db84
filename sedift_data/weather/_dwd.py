"""DWD Climate Data Center hourly air temperature (``TU``) station files (weather.md 2.2).

- Product file ``produkt_tu_stunde_{von}_{bis}_{SSSSS}.txt`` (alone or inside
  ``stundenwerte_TU_{SSSSS}_*.zip``): ``;``-separated, space-padded, CRLF, an ``eor`` column;
  ``MESS_DATUM`` is ``YYYYMMDDHH`` in **UTC**; ``TT_TU`` is the 2 m air temperature in degrees
  Celsius, an instantaneous reading (SYNOP: hour x is the reading at (x-1):50); ``-999`` means
  missing. Rows can be absent: the series is reindexed to every hour between its first and last
  row, absent hours becoming missing.
- ``Metadaten_Geographie_{SSSSS}.txt`` in the zip: the station position over time (last row used).
- Station list ``TU_Stundenwerte_Beschreibung_Stationen.txt``: fixed width, ISO-8859-1, CRLF, a
  header and a dashed line; names contain spaces, so it is parsed by pattern, not by splitting.

Everything is decoded as latin-1 (the data files are ASCII; the lists are ISO-8859-1).
"""

from __future__ import annotations

import io
import math
import re
import zipfile
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sedift_data.errors import InputNotFoundError, WeatherFileError

__all__ = ["DwdProduct", "Station", "is_product", "is_station_list", "read_product",
           "read_station_list"]

MISSING = -999.0
_MIN_C, _MAX_C = -90.0, 60.0
_PRODUCT_RE = re.compile(r"produkt_tu_stunde_.*\.txt$", re.IGNORECASE)
_STATION_ROW = re.compile(
    r"^\s*(\d+)\s+(\d{8})\s+(\d{8})\s+(-?\d+(?:\.\d+)?)\s+(-?\d+\.\d+)\s+(-?\d+\.\d+)\s+(.*?)\s*$")


@dataclass(frozen=True)
class Station:
    """A DWD station.

    Attributes:
        station_id: Five-digit id, e.g. ``"02014"``.
        lat: Latitude, degrees north.
        lon: Longitude, degrees east.
        elevation_m: Station height in metres, or None.
        name: Station name (e.g. ``"Hannover"``), or None.
        state: Federal state, or None.
    """

    station_id: str
    lat: float
    lon: float
    elevation_m: float | None = None
    name: str | None = None
    state: str | None = None


@dataclass(frozen=True)
class DwdProduct:
    """One station's hourly series.

    Attributes:
        station_id: Five-digit id.
        hours: Hour indices (``unix_seconds // 3600``, UTC), every hour from first to last.
        temp_c: TT_TU in degrees Celsius, NaN where ``-999`` or absent.
        quality: QN_9 per hour (-1 where absent).
        station: Position from the zip's ``Metadaten_Geographie`` file, or None.
    """

    station_id: str
    hours: list[int]
    temp_c: list[float]
    quality: list[int]
    station: Station | None


def _station_id(text: str) -> str:
    return f"{int(text):05d}"


def is_station_list(path: Path) -> bool:
    """Whether a file looks like ``TU_Stundenwerte_Beschreibung_Stationen.txt``."""
    if "beschreibung_stationen" in path.name.lower():
        return True
    if path.suffix.lower() != ".txt" or _PRODUCT_RE.search(path.name):
        return False
    with open(path, "rb") as fh:
        return fh.read(40).decode("latin-1").lstrip().lower().startswith("stations_id von_datum")


def is_product(path: Path) -> bool:
    """Whether a file is a product file or a zip holding one."""
    if _PRODUCT_RE.search(path.name):
        return True
    if path.suffix.lower() == ".zip" and zipfile.is_zipfile(path):
        with zipfile.ZipFile(path) as zf:
            return any(_PRODUCT_RE.search(n) for n in zf.namelist())
    return False


def read_station_list(path: str | Path) -> list[Station]:
    """Parse a DWD station list (latin-1, fixed width, CRLF).

    Raises:
        InputNotFoundError: The file does not exist.
        WeatherFileError: No station row could be parsed.
    """
    p = Path(path)
    if not p.is_file():
        raise InputNotFoundError("DWD station list not found", path=p)
    text = p.read_bytes().decode("latin-1")
    stations = []
    for line in text.splitlines():
        m = _STATION_ROW.match(line)
        if m is None:
            continue
        sid, _von, _bis, height, lat, lon, rest = m.groups()
        parts = re.split(r"\s{2,}", rest) if rest else []
        name = parts[0] if parts else None
        state = parts[1] if len(parts) > 1 else None
        stations.append(Station(_station_id(sid), float(lat), float(lon), float(height), name,
                                state))
    if not stations:
        raise WeatherFileError("no station rows (expected 'Stations_id von_datum bis_datum "
                               "Stationshoehe geoBreite geoLaenge Stationsname ...')", path=p)
    return stations


def _split(line: str) -> list[str]:
    return [f.strip() for f in line.split(";")]


def _parse_geography(text: str) -> Station | None:
    rows = [_split(line) for line in text.splitlines() if line.strip()]
    if len(rows) < 2:
        return None
    header = [h.lower() for h in rows[0]]
    try:
        i_id = header.index("stations_id")
        i_h = header.index("stationshoehe")
        i_lat = next(i for i, h in enumerate(header) if "breite" in h)
        i_lon = next(i for i, h in enumerate(header) if "laenge" in h)
    except (ValueError, StopIteration):
        return None
    last = rows[-1]
    try:
        name = last[header.index("stationsname")] if "stationsname" in header else None
        return Station(_station_id(last[i_id]), float(last[i_lat]), float(last[i_lon]),
                       float(last[i_h]), name or None)
    except (ValueError, IndexError):
        return None


def _parse_product(text: str, path: Path) -> tuple[str, dict[int, tuple[float, int]]]:
    lines = text.splitlines()
    if not lines:
        raise WeatherFileError("empty DWD product file", path=path)
    header = [h.upper() for h in _split(lines[0])]
    try:
        i_id, i_t, i_v = (header.index(c) for c in ("STATIONS_ID", "MESS_DATUM", "TT_TU"))
    except ValueError as err:
        raise WeatherFileError(f"header {lines[0]!r} lacks STATIONS_ID;MESS_DATUM;TT_TU",
                               path=path) from err
    i_q = header.index("QN_9") if "QN_9" in header else None
    values: dict[int, tuple[float, int]] = {}
    station = None
    for n, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        f = _split(line)
        if len(f) < len(header) - 1:  # tolerate a missing trailing 'eor'
            raise WeatherFileError(f"line {n}: {len(f)} fields, header has {len(header)}",
                                   path=path)
        try:
            sid = _station_id(f[i_id])
            t = datetime.strptime(f[i_t], "%Y%m%d%H").replace(tzinfo=UTC)
            v = float(f[i_v])
            q = int(f[i_q]) if i_q is not None and f[i_q] not in ("", "-999") else -1
        except ValueError as err:
            raise WeatherFileError(f"line {n}: cannot parse {line.strip()!r} ({err})",
                                   path=path) from err
        if station is None:
            station = sid
        elif sid != station:
            raise WeatherFileError(f"line {n}: station {sid} in a file of station {station}",
                                   path=path)
        if v == MISSING or not (_MIN_C <= v <= _MAX_C):
            v = math.nan
        hour = int(t.timestamp() // 3600)
        if hour in values:
            raise WeatherFileError(f"line {n}: MESS_DATUM {f[i_t]} appears twice", path=path)
        values[hour] = (v, q)
    if station is None:
        raise WeatherFileError("DWD product file has no data rows", path=path)
    return station, values


def read_product(path: str | Path) -> DwdProduct:
    """Read a ``stundenwerte_TU_*.zip`` or a ``produkt_tu_stunde_*.txt``.

    Raises:
        InputNotFoundError: The file does not exist.
        WeatherFileError: Not a DWD TU product, or a malformed row (named by line).
    """
    p = Path(path)
    if not p.is_file():
        raise InputNotFoundError("DWD file not found", path=p)
    geo = None
    if p.suffix.lower() == ".zip":
        try:
            with zipfile.ZipFile(p) as zf:
                names = zf.namelist()
                product = [n for n in names if _PRODUCT_RE.search(n)]
                if len(product) != 1:
                    raise WeatherFileError(
                        f"expected one produkt_tu_stunde_*.txt in the zip, found {product}",
                        path=p)
                text = zf.read(product[0]).decode("latin-1")
                geo_names = [n for n in names if "metadaten_geographie" in n.lower()
                             and n.lower().endswith(".txt")]
                if geo_names:
                    geo = _parse_geography(zf.read(geo_names[0]).decode("latin-1"))
        except zipfile.BadZipFile as err:
            raise WeatherFileError(f"not a readable zip ({err})", path=p) from err
        where = p / product[0]
    else:
        text = io.TextIOWrapper(io.BytesIO(p.read_bytes()), encoding="latin-1").read()
        where = p
    station, values = _parse_product(text, where)
    first, last = min(values), max(values)
    hours = list(range(first, last + 1))
    temp = [values[h][0] if h in values else math.nan for h in hours]
    quality = [values[h][1] if h in values else -1 for h in hours]
    if geo is not None and geo.station_id != station:
        geo = None
    return DwdProduct(station, hours, temp, quality, geo)
