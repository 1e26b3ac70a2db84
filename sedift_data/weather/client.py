"""``WeatherClient``: prefetch weather for many captures, then answer ``history`` from the store.

Flow: every provider feeds the SQLite store (:mod:`sedift_data.weather.store`); ``history``
always answers from the store (through an in-memory copy per cell, so a warm lookup costs
microseconds). Open-Meteo data is fetched in spans: queries are grouped by snapped grid cell,
the hours they need (72 + a margin of ``max_gap_hours`` on each side) minus what the store
already holds are turned into whole UTC days, days less than two days apart are merged, and
each span (at most ``max_span_days``) is one request, made one at a time. DWD and CSV files
are imported into the store once (recognised by their bytes).

Processes: a config is a frozen dataclass of plain values and a client pickles as its config;
each process opens its own SQLite connection (WAL mode allows concurrent readers). The
recommended pattern for a pool is: ``prefetch`` in the parent, then workers build their own
``WeatherClient(config)`` (``offline=True`` makes sure a worker never hits the network) and
only call ``history``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np

from sedift_data.errors import WeatherUnavailableError
from sedift_data.weather._cells import ANY_CELL, cell_key, haversine_km, snap
from sedift_data.weather._fetch import ProgressCallback, SpanFailure, SpanFetcher
from sedift_data.weather._files import export_weather_csv, import_weather_file
from sedift_data.weather._plan import day_spans, hour_runs, merge_ranges
from sedift_data.weather.config import WeatherConfig
from sedift_data.weather.history import (
    HOURS,
    WeatherHistory,
    WeatherQuery,
    fill_gaps,
    history_hours,
    hour_to_datetime,
)
from sedift_data.weather.store import (
    ABSENT,
    FINAL,
    VOLATILE,
    CellInfo,
    CellSeries,
    WeatherStore,
)

__all__ = ["PrefetchStats", "SpanFailure", "WeatherClient"]

logger = logging.getLogger(__name__)

@dataclass(frozen=True)
class PrefetchStats:
    """What one ``prefetch`` did.

    Attributes:
        queries: Captures asked for.
        cells: Distinct location keys among them.
        spans: Spans that had to be fetched (0 when the store already had everything).
        requests: HTTP requests made (retries included).
        hours_stored: Hour rows written to the store.
        imported_rows: Rows imported from a DWD/CSV file.
        failures: Spans the provider refused.
        hours_missing: Needed hours (72 + margins, per cell) the store lacked or held only as
            stale non-final values before this prefetch (offline: what a connected prefetch
            would fetch).
    """

    queries: int = 0
    cells: int = 0
    spans: int = 0
    requests: int = 0
    hours_stored: int = 0
    imported_rows: int = 0
    failures: tuple[SpanFailure, ...] = field(default_factory=tuple)
    hours_missing: int = 0


class WeatherClient:
    """Weather histories for captures, from one provider through the local store.

    Args:
        config: The options.
        sleep: Injected ``time.sleep`` (tests pass a recorder to skip real waits).
        clock: Injected ``time.time`` (decides which hours are recent, i.e. non-final).
    """

    def __init__(
        self,
        config: WeatherConfig,
        *,
        sleep: Callable[[float], None] = time.sleep,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.config = config
        self.store = WeatherStore(str(config.store_path))
        self._sleep = sleep
        self._clock = clock
        self._reset()

    def _reset(self) -> None:
        self._cache: dict[str, CellSeries] = {}
        self._imported = False
        self._known_cells: list[CellInfo] | None = None
        self._fetcher = SpanFetcher(self.config, self.store, sleep=self._sleep,
                                    clock=self._clock)

    @property
    def requests_made(self) -> int:
        """HTTP requests this client made so far (retries included)."""
        return self._fetcher.requests_made

    def __getstate__(self) -> dict[str, Any]:
        return {"config": self.config}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["config"])  # type: ignore[misc]

    def close(self) -> None:
        """Close the store connection and the HTTP session of this process."""
        self.store.close()
        self._fetcher.close()

    def __enter__(self) -> WeatherClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def provider(self) -> str:
        """The provider name (``open-meteo``, ``dwd`` or ``csv``)."""
        return self.config.provider

    @property
    def model(self) -> str:
        """The model key used in the store."""
        return str(self.config.model)

    # -- cells --------------------------------------------------------------------------------
    def _cells(self) -> list[CellInfo]:
        if self._known_cells is None:
            self._known_cells = self.store.cells(self.provider, self.model)
        return self._known_cells

    def cell_for(self, lat: float, lon: float) -> str:
        """The location key that answers for a position.

        Raises:
            WeatherUnavailableError: No station / CSV cell covers the position.
        """
        cfg = self.config
        if cfg.provider == "open-meteo":
            return cell_key(*snap(lat, lon, cfg.grid_deg))
        self._ensure_imported()
        cells = self._cells()
        if cfg.provider == "csv":
            key = cell_key(*snap(lat, lon, cfg.grid_deg))
            if any(c.cell == key for c in cells):
                return key
            if any(c.cell == ANY_CELL for c in cells):
                return ANY_CELL
            raise WeatherUnavailableError(
                f"the weather CSV has no rows for cell {key} (lat {lat}, lon {lon}) and no "
                "location-free rows", path=cfg.path)
        located = [c for c in cells if c.lat is not None and c.lon is not None]
        if not located:
            if len(cells) == 1:
                logger.info("DWD station %s has no coordinates; using it for every capture",
                            cells[0].cell)
                return cells[0].cell
            raise WeatherUnavailableError(
                "no DWD station with known coordinates in the store; give the station list "
                "(TU_Stundenwerte_Beschreibung_Stationen.txt) or the full zip", path=cfg.path)
        dists = [haversine_km(lat, lon, float(c.lat), float(c.lon))  # type: ignore[arg-type]
                 for c in located]
        i_best = min(range(len(located)), key=dists.__getitem__)
        best, dist = located[i_best], dists[i_best]
        if dist > cfg.max_station_km:
            raise WeatherUnavailableError(
                f"nearest DWD station {best.cell} ({best.name}) is {dist:.0f} km from "
                f"{lat:.4f},{lon:.4f}, more than max_station_km={cfg.max_station_km:g}",
                path=cfg.path)
        return best.cell

    def _series(self, cell: str) -> CellSeries:
        series = self._cache.get(cell)
        if series is None:
            series = self.store.read_cell(self.provider, self.model, cell)
            self._cache[cell] = series
        return series

    # -- file providers -----------------------------------------------------------------------
    def _ensure_imported(self) -> int:
        if self._imported or self.config.provider == "open-meteo":
            return 0
        n = self.import_file(str(self.config.path))
        self._imported = True
        return n

    def import_file(self, path: str | Path) -> int:
        """Import a CSV series or DWD file (zip, ``produkt_tu_stunde_*.txt``, or a folder of
        them) into the store, under this client's provider and model. A file whose bytes were
        imported before is skipped.

        Returns:
            Rows written (0 when skipped).

        Raises:
            InputNotFoundError: The path does not exist.
            WeatherFileError: The file is malformed.
        """
        n = import_weather_file(self.store, self.provider, self.model, Path(path),
                                grid_deg=self.config.grid_deg,
                                station_list=self.config.station_list)
        self._cache.clear()
        self._known_cells = None
        return n

    # -- fetching (Open-Meteo) ----------------------------------------------------------------
    def _needed_hours(self, cell: str, first: int, last: int, now_h: int) -> list[int]:
        """Hours in ``first..last`` (not in the future) that must be (re)fetched."""
        _, state, fetched = self._series(cell).window(first, last)
        stale_before = self._clock() - self.config.volatile_ttl_h * 3600
        need = (state == ABSENT) | ((state == VOLATILE) & (fetched < stale_before))
        hours = np.arange(first, last + 1)
        need &= hours <= now_h
        return [int(h) for h in hours[need]]

    def _plan(self, needs: dict[str, set[int]]) -> list[tuple[str, int, int]]:
        plan: list[tuple[str, int, int]] = []
        for cell in sorted(needs):
            asked = {d for c, d in self._fetcher.attempted if c == cell}
            days = {h // 24 for h in needs[cell]} - asked
            spans = day_spans(days, merge_gap_days=2, max_span_days=self.config.max_span_days)
            plan += [(cell, a, b) for a, b in spans]
        return plan

    def _run_plan(self, plan: list[tuple[str, int, int]],
                  on_span: ProgressCallback | None) -> tuple[int, list[SpanFailure]]:
        try:
            return self._fetcher.run_plan(plan, on_span)
        finally:
            for cell in {c for c, _, _ in plan}:
                self._cache.pop(cell, None)  # the store may hold more of it now

    # -- public API ---------------------------------------------------------------------------
    def prefetch(self, queries: Iterable[WeatherQuery],
                 *, on_span: ProgressCallback | None = None) -> PrefetchStats:
        """Fill the store with everything ``history`` will need for these captures.

        Open-Meteo: groups the queries by grid cell, subtracts what the store holds, and makes
        one request per span (sequentially). DWD/CSV: imports the file once. Offline: only
        checks nothing (no request is made; ``history`` reports what is missing).

        Args:
            queries: The captures.
            on_span: Called as ``on_span(done_spans, total_spans)`` after each span
                (progress).

        Returns:
            A :class:`PrefetchStats`.

        Raises:
            WeatherRateLimitError: An hourly/daily limit was hit (what was fetched is kept; a
                rerun resumes).
            WeatherUnavailableError: The service stayed unreachable after the retries.
        """
        queries = list(queries)
        requests_before = self.requests_made
        if self.config.provider != "open-meteo":
            imported = self._ensure_imported()
            cells = set()
            for q in queries:
                try:
                    cells.add(self.cell_for(q.lat, q.lon))
                except WeatherUnavailableError:
                    continue  # no station / CSV cell here: history() reports it per capture
            return PrefetchStats(queries=len(queries), cells=len(cells), imported_rows=imported)
        margin = self.config.max_gap_hours
        now_h = int(self._clock() // 3600)
        windows: dict[str, list[tuple[int, int]]] = {}
        for q in queries:
            first, last = history_hours(q.time_utc)
            windows.setdefault(self.cell_for(q.lat, q.lon), []).append(
                (first - margin, last + margin))
        needs: dict[str, set[int]] = {}
        for cell, ranges in windows.items():
            hours: set[int] = set()
            for a, b in merge_ranges(ranges):
                hours.update(self._needed_hours(cell, a, b, now_h))
            if hours:
                needs[cell] = hours
        plan = [] if self.config.offline else self._plan(needs)
        stored, failures = self._run_plan(plan, on_span)
        return PrefetchStats(queries=len(queries), cells=len(windows), spans=len(plan),
                             requests=self.requests_made - requests_before, hours_stored=stored,
                             failures=tuple(failures),
                             hours_missing=sum(len(h) for h in needs.values()))

    def history(self, time_utc: datetime, lat: float, lon: float) -> WeatherHistory:
        """The 72 hourly temperatures before a capture (convention:
        :mod:`sedift_data.weather.history`).

        Args:
            time_utc: Capture instant, timezone-aware.
            lat: Latitude, signed degrees.
            lon: Longitude, signed degrees.

        Returns:
            A :class:`WeatherHistory`.

        Raises:
            WeatherGapError: Missing hours that cannot be interpolated (unless ``allow_gaps``).
            WeatherUnavailableError: Offline and the store lacks hours (names them and the
                prefetch command), or the provider refused the span, or no station/cell covers
                the position.
            WeatherRateLimitError: Fetching the missing hours hit an hourly/daily limit.
        """
        q = WeatherQuery(time_utc, lat, lon)
        cfg = self.config
        cell = self.cell_for(q.lat, q.lon)
        first, last = history_hours(q.time_utc)
        margin = cfg.max_gap_hours
        lo, hi = first - margin, last + margin
        temp, state, _ = self._series(cell).window(lo, hi)
        if cfg.provider == "open-meteo" and (state != FINAL).any():
            if cfg.offline:
                temp, state = self._offline_window(q, cell, first)
            else:
                temp, state = self._fetch_window(q, cell, first)
        values, interpolated, complete = fill_gaps(
            temp, first_hour=lo, margin=margin, max_gap_hours=cfg.max_gap_hours,
            allow_gaps=cfg.allow_gaps,
            what=f"capture {q.time_utc:%Y-%m-%dT%H:%M:%SZ} at {q.lat:.5f},{q.lon:.5f} "
                 f"({cfg.provider} {cell})")
        return WeatherHistory(values, interpolated, cfg.provider, cell, self.model,
                              hour_to_datetime(first), complete)

    def _offline_window(self, q: WeatherQuery, cell: str, first: int) -> tuple[Any, Any]:
        """Offline: reread the cell (another process may have filled the store), then
        insist that every one of the 72 hours is stored."""
        margin = self.config.max_gap_hours
        lo, hi = first - margin, first + HOURS - 1 + margin
        temp, state, _ = self._series(cell).window(lo, hi)
        if (state[margin : margin + HOURS] == ABSENT).any():
            self._cache.pop(cell, None)
            temp, state, _ = self._series(cell).window(lo, hi)
        core = np.flatnonzero(state[margin : margin + HOURS] == ABSENT)
        if core.size:
            missing = [first + int(i) for i in core]
            raise WeatherUnavailableError(
                f"offline, and the weather store lacks {len(missing)} of the 72 hours before "
                f"{q.time_utc:%Y-%m-%dT%H:%M:%SZ} for {self.provider} cell {cell}: "
                f"{hour_runs(missing)}; run 'sedift-data weather prefetch' on a connected "
                "machine (same --store) first", path=self.config.store_path)
        return temp, state

    def _fetch_window(self, q: WeatherQuery, cell: str, first: int) -> tuple[Any, Any]:
        """Online: fetch what the window lacks (or holds only as stale non-final values)."""
        margin = self.config.max_gap_hours
        lo, hi = first - margin, first + HOURS - 1 + margin
        needed = self._needed_hours(cell, lo, hi, int(self._clock() // 3600))
        if needed:
            self._run_plan(self._plan({cell: set(needed)}), None)
        temp, state, _ = self._series(cell).window(lo, hi)
        failed = self._fetcher.failed
        refused = sorted({failed[(cell, (first + i) // 24)] for i in range(HOURS)
                          if state[margin + i] == ABSENT and (cell, (first + i) // 24) in failed})
        if refused:
            raise WeatherUnavailableError(
                f"Open-Meteo refused the data for {q.time_utc:%Y-%m-%dT%H:%M:%SZ} at cell "
                f"{cell}: {'; '.join(refused)}")
        return temp, state

    def export_csv(self, path: str | Path, *, cell: str | None = None) -> int:
        """Write this provider/model's stored hours as a weather CSV (``time_utc,temp_c``
        plus ``lat,lon`` for located cells), readable by the ``csv`` provider and ``import``.

        Returns:
            Rows written.
        """
        return export_weather_csv(self.store, self.provider, self.model, Path(path), cell=cell)

    def with_options(self, **changes: Any) -> WeatherClient:
        """A new client with some config fields changed (e.g. ``offline=True``)."""
        return WeatherClient(replace(self.config, **changes), sleep=self._sleep,
                             clock=self._clock)

