"""The local CSV series format: ``time_utc,temp_c[,lat,lon]``, one row per UTC hour.

``time_utc`` is ISO 8601 with ``Z`` or an offset (zone-less times are refused: they are
ambiguous) and must lie on a whole hour. An empty ``temp_c`` (or ``nan``) is a missing hour.
Without ``lat``/``lon`` columns the series is valid for any location (cell ``"any"``); with them
every row belongs to the grid cell of its coordinates.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from sedift_data.atomic import atomic_path
from sedift_data.errors import InputNotFoundError, WeatherFileError
from sedift_data.weather._cells import ANY_CELL, cell_key, snap

__all__ = ["CsvSeries", "read_weather_csv", "write_weather_csv"]

_MIN_C, _MAX_C = -90.0, 60.0  # beyond the recorded extremes of Earth: a unit mix-up


@dataclass(frozen=True)
class CsvSeries:
    """The hours of one cell read from a CSV file.

    Attributes:
        cell: Location key (``"any"`` without coordinates).
        lat: Snapped latitude, or None.
        lon: Snapped longitude, or None.
        hours: Hour indices (``unix_seconds // 3600``), ascending.
        temp_c: Values in degrees Celsius, NaN = missing.
    """

    cell: str
    lat: float | None
    lon: float | None
    hours: list[int]
    temp_c: list[float]


def _parse_time(text: str, path: Path, line: int) -> int:
    try:
        t = datetime.fromisoformat(text.strip())
    except ValueError as err:
        raise WeatherFileError(f"line {line}: time_utc {text!r} is not ISO 8601",
                               path=path) from err
    if t.tzinfo is None or t.utcoffset() is None:
        raise WeatherFileError(f"line {line}: time_utc {text!r} has no zone; write it with 'Z' "
                               "or an offset such as +01:00", path=path)
    seconds = t.astimezone(UTC).timestamp()
    if seconds % 3600:
        raise WeatherFileError(f"line {line}: time_utc {text!r} is not on a whole hour",
                               path=path)
    return int(seconds // 3600)


def _parse_float(text: str | None, what: str, path: Path, line: int) -> float:
    text = (text or "").strip()
    if text == "" or text.lower() in ("nan", "null", "na"):
        return math.nan
    try:
        return float(text)
    except ValueError as err:
        raise WeatherFileError(f"line {line}: {what} {text!r} is not a number", path=path) from err


def read_weather_csv(path: str | os.PathLike[str], *, grid_deg: float = 0.05) -> list[CsvSeries]:
    """Read a weather CSV into one series per cell.

    Args:
        path: The CSV file (UTF-8, optional BOM).
        grid_deg: Grid the ``lat``/``lon`` columns are snapped to.

    Returns:
        One :class:`CsvSeries` per cell, ordered by cell key.

    Raises:
        InputNotFoundError: The file does not exist.
        WeatherFileError: Missing columns, bad times or numbers, duplicate hours, implausible
            temperatures.
    """
    p = Path(path)
    if not p.is_file():
        raise InputNotFoundError("weather CSV not found", path=p)
    text = p.read_bytes().decode("utf-8-sig", errors="replace")
    reader = csv.DictReader(io.StringIO(text, newline=""))
    columns = [c.strip() for c in (reader.fieldnames or [])]
    reader.fieldnames = columns
    if "time_utc" not in columns or "temp_c" not in columns:
        raise WeatherFileError(f"needs columns time_utc,temp_c; found {columns}", path=p)
    has_pos = "lat" in columns and "lon" in columns
    series: dict[str, tuple[float | None, float | None, dict[int, float]]] = {}
    for row in reader:
        line = reader.line_num
        if not any((v or "").strip() for v in row.values() if isinstance(v, str)):
            continue
        hour = _parse_time(row.get("time_utc") or "", p, line)
        value = _parse_float(row.get("temp_c"), "temp_c", p, line)
        if not math.isnan(value) and not (_MIN_C <= value <= _MAX_C):
            raise WeatherFileError(f"line {line}: temp_c {value} is outside [{_MIN_C}, "
                                   f"{_MAX_C}] degrees Celsius (Kelvin or Fahrenheit?)", path=p)
        lat = lon = None
        cell = ANY_CELL
        if has_pos:
            la = _parse_float(row.get("lat"), "lat", p, line)
            lo = _parse_float(row.get("lon"), "lon", p, line)
            if not (math.isnan(la) and math.isnan(lo)):
                if not (-90 <= la <= 90 and -180 <= lo <= 180):
                    raise WeatherFileError(f"line {line}: lat/lon {la},{lo} out of range", path=p)
                lat, lon = snap(la, lo, grid_deg)
                cell = cell_key(lat, lon)
        entry = series.setdefault(cell, (lat, lon, {}))
        if hour in entry[2]:
            raise WeatherFileError(f"line {line}: hour {row.get('time_utc')} appears twice "
                                   f"for cell {cell}", path=p)
        entry[2][hour] = value
    if not series:
        raise WeatherFileError("no data rows", path=p)
    out = []
    for cell in sorted(series):
        lat, lon, values = series[cell]
        hours = sorted(values)
        out.append(CsvSeries(cell, lat, lon, hours, [values[h] for h in hours]))
    return out


def _iso_hour(hour: int) -> str:
    return datetime.fromtimestamp(hour * 3600, tz=UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def write_weather_csv(
    path: str | os.PathLike[str],
    rows: Iterable[tuple[int, float, float | None, float | None]],
) -> int:
    """Write ``(hour, temp_c, lat, lon)`` rows in the format :func:`read_weather_csv` reads.

    The file is written atomically (temp file, then rename). ``lat``/``lon`` columns are
    written when any row has them.

    Returns:
        Number of rows written.
    """
    p = Path(path)
    rows = list(rows)
    with_pos = any(r[2] is not None for r in rows)
    with atomic_path(p) as tmp, open(tmp, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(["time_utc", "temp_c", "lat", "lon"] if with_pos else ["time_utc", "temp_c"])
        for hour, value, lat, lon in rows:
            v = "" if value is None or math.isnan(value) else repr(float(value))
            if with_pos:
                w.writerow([_iso_hour(hour), v, "" if lat is None else lat,
                            "" if lon is None else lon])
            else:
                w.writerow([_iso_hour(hour), v])
    return len(rows)
