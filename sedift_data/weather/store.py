"""The local weather store: one SQLite file that is both the cache and the offline source.

Rows are keyed by ``(provider, model, cell, hour)`` where ``hour = unix_seconds // 3600``
(UTC). ``temp_c`` NULL means the provider reported the hour as missing (a DWD ``-999``, an
interior Open-Meteo ``null`` in old data); an hour that was never fetched has no row at all.
``final = 1`` marks values that will not change any more; ``final = 0`` rows (recent data) are
used but refetched once older than the client's TTL, and a final row is never overwritten by a
non-final one.

Concurrency: WAL journal mode and a busy timeout, so several worker processes can read while
one process writes. A :class:`WeatherStore` opens its connection lazily and reopens it after a
fork or unpickling (one connection per process); it is not meant to be shared between threads.
"""

from __future__ import annotations

import logging
import os
import sqlite3
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.errors import WeatherUnavailableError

__all__ = ["CellInfo", "CellSeries", "StoreSummary", "WeatherStore"]

logger = logging.getLogger(__name__)

SCHEMA = 1

_DDL = """
CREATE TABLE IF NOT EXISTS meta(key TEXT PRIMARY KEY, value TEXT) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS series(
    provider TEXT NOT NULL, model TEXT NOT NULL, cell TEXT NOT NULL, hour INTEGER NOT NULL,
    temp_c REAL, final INTEGER NOT NULL, fetched_at INTEGER NOT NULL,
    PRIMARY KEY(provider, model, cell, hour)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS cells(
    provider TEXT NOT NULL, model TEXT NOT NULL, cell TEXT NOT NULL,
    lat REAL, lon REAL, grid_lat REAL, grid_lon REAL, elevation_m REAL, name TEXT,
    PRIMARY KEY(provider, model, cell)) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS fetch_log(
    id INTEGER PRIMARY KEY, provider TEXT, model TEXT, cell TEXT, url TEXT, status INTEGER,
    reason TEXT, at INTEGER, n_hours INTEGER);
CREATE TABLE IF NOT EXISTS imports(
    sha256 TEXT PRIMARY KEY, path TEXT, provider TEXT, model TEXT, at INTEGER,
    n_rows INTEGER) WITHOUT ROWID;
"""

ABSENT, FINAL, VOLATILE = 0, 1, 2


@dataclass(frozen=True)
class CellInfo:
    """What the store knows about one location key.

    Attributes:
        cell: The key (``"52.4000,9.7500"``, ``"station:02014"``, ``"any"``).
        lat: Requested / station latitude in degrees, or None (``"any"``).
        lon: Requested / station longitude in degrees, or None.
        grid_lat: Latitude of the grid cell the provider answered with, or None.
        grid_lon: Longitude of that grid cell, or None.
        elevation_m: Elevation the provider used, or None.
        name: Station name, or None.
    """

    cell: str
    lat: float | None = None
    lon: float | None = None
    grid_lat: float | None = None
    grid_lon: float | None = None
    elevation_m: float | None = None
    name: str | None = None


@dataclass(frozen=True)
class CellSeries:
    """All stored hours of one cell as dense arrays starting at ``first_hour``.

    Attributes:
        first_hour: Hour index of element 0.
        temp_c: float64 (N,), NaN where missing or absent.
        state: int8 (N,): 0 absent (never stored), 1 final, 2 non-final.
        fetched_at: int64 (N,) unix seconds the row was stored (0 where absent).
    """

    first_hour: int
    temp_c: npt.NDArray[np.float64]
    state: npt.NDArray[np.int8]
    fetched_at: npt.NDArray[np.int64]

    def window(
        self, first: int, last: int
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int8], npt.NDArray[np.int64]]:
        """Values, states and fetch times for hours ``first..last`` (inclusive), padded absent."""
        n = last - first + 1
        lo = first - self.first_hour
        hi = lo + n
        size = self.temp_c.shape[0]
        if lo >= 0 and hi <= size:
            return self.temp_c[lo:hi], self.state[lo:hi], self.fetched_at[lo:hi]
        temp = np.full(n, np.nan)
        state = np.zeros(n, dtype=np.int8)
        fetched = np.zeros(n, dtype=np.int64)
        a, b = max(lo, 0), min(hi, size)
        if a < b:
            temp[a - lo : b - lo] = self.temp_c[a:b]
            state[a - lo : b - lo] = self.state[a:b]
            fetched[a - lo : b - lo] = self.fetched_at[a:b]
        return temp, state, fetched


@dataclass(frozen=True)
class StoreSummary:
    """One line of ``weather status``: what the store holds for one cell."""

    provider: str
    model: str
    cell: str
    first_hour: int
    last_hour: int
    n_hours: int
    n_missing: int
    n_final: int


class WeatherStore:
    """SQLite series store (see module docstring).

    Args:
        path: The database file; its folder is created when missing.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)
        self._conn: sqlite3.Connection | None = None
        self._pid = -1

    # -- connection handling ------------------------------------------------------------------
    def __getstate__(self) -> dict[str, Any]:
        return {"path": self.path}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.path = state["path"]
        self._conn = None
        self._pid = -1

    @property
    def conn(self) -> sqlite3.Connection:
        """The connection of this process (opened on first use, reopened after a fork)."""
        if self._conn is None or self._pid != os.getpid():
            self._conn = self._open()
            self._pid = os.getpid()
        return self._conn

    def _open(self) -> sqlite3.Connection:
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            conn.execute("PRAGMA busy_timeout=30000")
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA synchronous=NORMAL")
            conn.executescript(_DDL)
            conn.execute("INSERT OR IGNORE INTO meta VALUES('schema', ?)", (str(SCHEMA),))
        except sqlite3.Error as err:
            raise WeatherUnavailableError(f"cannot open the weather store: {err}",
                                          path=self.path) from err
        row = conn.execute("SELECT value FROM meta WHERE key='schema'").fetchone()
        if row is None or row[0] != str(SCHEMA):
            conn.close()
            raise WeatherUnavailableError(
                f"weather store schema {row and row[0]}, this version needs {SCHEMA}; "
                "use another --store path", path=self.path)
        return conn

    def close(self) -> None:
        """Close this process's connection (it reopens on next use)."""
        if self._conn is not None and self._pid == os.getpid():
            self._conn.close()
        self._conn = None

    def _transaction(self) -> _Tx:
        return _Tx(self.conn)

    # -- series -------------------------------------------------------------------------------
    def put_series(
        self,
        provider: str,
        model: str,
        cell: str,
        hours: Iterable[int],
        temp_c: Iterable[float],
        final: Iterable[bool],
        *,
        fetched_at: int | None = None,
    ) -> int:
        """Insert or update hours of one cell in one transaction.

        A final row is never replaced by a non-final one.

        Args:
            provider: Provider name.
            model: Model / variable name.
            cell: Location key.
            hours: Hour indices (``unix_seconds // 3600``).
            temp_c: Values in degrees Celsius; NaN stores a "provider says missing" row.
            final: Per hour, whether the value is final.
            fetched_at: Unix seconds; defaults to now.

        Returns:
            Number of rows given.
        """
        at = int(time.time()) if fetched_at is None else int(fetched_at)
        rows = [
            (provider, model, cell, int(h), None if not np.isfinite(v) else float(v),
             1 if f else 0, at)
            for h, v, f in zip(hours, temp_c, final, strict=True)
        ]
        with self._transaction() as conn:
            conn.executemany(
                "INSERT INTO series VALUES(?,?,?,?,?,?,?) "
                "ON CONFLICT(provider, model, cell, hour) DO UPDATE SET "
                "temp_c=excluded.temp_c, final=excluded.final, fetched_at=excluded.fetched_at "
                "WHERE series.final = 0 OR excluded.final = 1",
                rows,
            )
        return len(rows)

    def read_cell(self, provider: str, model: str, cell: str) -> CellSeries:
        """All stored hours of one cell as dense arrays (see :class:`CellSeries`)."""
        rows = self.conn.execute(
            "SELECT hour, temp_c, final, fetched_at FROM series "
            "WHERE provider=? AND model=? AND cell=? ORDER BY hour",
            (provider, model, cell),
        ).fetchall()
        if not rows:
            return CellSeries(0, np.zeros(0), np.zeros(0, np.int8), np.zeros(0, np.int64))
        arr = np.array([(r[0], np.nan if r[1] is None else r[1], r[2], r[3]) for r in rows],
                       dtype=np.float64)
        hours = arr[:, 0].astype(np.int64)
        first = int(hours[0])
        n = int(hours[-1]) - first + 1
        temp = np.full(n, np.nan)
        state = np.zeros(n, dtype=np.int8)
        fetched = np.zeros(n, dtype=np.int64)
        idx = hours - first
        temp[idx] = arr[:, 1]
        state[idx] = np.where(arr[:, 2] > 0, FINAL, VOLATILE).astype(np.int8)
        fetched[idx] = arr[:, 3].astype(np.int64)
        return CellSeries(first, temp, state, fetched)

    def iter_rows(
        self, provider: str, model: str, cell: str | None = None
    ) -> Iterator[tuple[str, int, float | None, int]]:
        """``(cell, hour, temp_c or None, final)`` rows in key order."""
        sql = "SELECT cell, hour, temp_c, final FROM series WHERE provider=? AND model=?"
        args: tuple[Any, ...] = (provider, model)
        if cell is not None:
            sql += " AND cell=?"
            args += (cell,)
        yield from self.conn.execute(sql + " ORDER BY cell, hour", args)

    # -- cells --------------------------------------------------------------------------------
    def put_cell(self, provider: str, model: str, info: CellInfo) -> None:
        """Record (or update) what is known about a location key."""
        with self._transaction() as conn:
            conn.execute(
                "INSERT OR REPLACE INTO cells VALUES(?,?,?,?,?,?,?,?,?)",
                (provider, model, info.cell, info.lat, info.lon, info.grid_lat, info.grid_lon,
                 info.elevation_m, info.name),
            )

    def cells(self, provider: str, model: str) -> list[CellInfo]:
        """Every location key recorded for a provider and model."""
        rows = self.conn.execute(
            "SELECT cell, lat, lon, grid_lat, grid_lon, elevation_m, name FROM cells "
            "WHERE provider=? AND model=? ORDER BY cell", (provider, model)).fetchall()
        return [CellInfo(*r) for r in rows]

    # -- bookkeeping --------------------------------------------------------------------------
    def log_fetch(self, provider: str, model: str, cell: str, url: str, status: int | None,
                  reason: str, n_hours: int) -> None:
        """Append one request to the fetch log (also failed ones)."""
        with self._transaction() as conn:
            conn.execute(
                "INSERT INTO fetch_log(provider, model, cell, url, status, reason, at, n_hours) "
                "VALUES(?,?,?,?,?,?,?,?)",
                (provider, model, cell, url, status, reason, int(time.time()), n_hours))

    def has_import(self, sha256: str) -> bool:
        """Whether a file with these bytes was imported before."""
        row = self.conn.execute("SELECT 1 FROM imports WHERE sha256=?", (sha256,)).fetchone()
        return row is not None

    def log_import(self, sha256: str, path: str, provider: str, model: str, n_rows: int) -> None:
        """Remember an imported file (by its bytes) so it is not imported twice."""
        with self._transaction() as conn:
            conn.execute("INSERT OR REPLACE INTO imports VALUES(?,?,?,?,?,?)",
                         (sha256, path, provider, model, int(time.time()), n_rows))

    def summary(self) -> list[StoreSummary]:
        """Per cell: hour range, counts of hours, missing hours and final hours."""
        rows = self.conn.execute(
            "SELECT provider, model, cell, MIN(hour), MAX(hour), COUNT(*), "
            "SUM(temp_c IS NULL), SUM(final) FROM series GROUP BY provider, model, cell "
            "ORDER BY provider, model, cell").fetchall()
        return [StoreSummary(*r) for r in rows]

    def n_requests(self) -> int:
        """Requests recorded in the fetch log."""
        return int(self.conn.execute("SELECT COUNT(*) FROM fetch_log").fetchone()[0])


class _Tx:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (or ``ROLLBACK`` on error) on an autocommit connection."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self.conn = conn

    def __enter__(self) -> sqlite3.Connection:
        self.conn.execute("BEGIN IMMEDIATE")
        return self.conn

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.conn.execute("COMMIT")
        else:
            self.conn.execute("ROLLBACK")
