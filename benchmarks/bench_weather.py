"""Weather benchmark: ``history`` for one capture from a warm store, and the cold paths.

Run by hand: ``.venv/bin/python benchmarks/bench_weather.py``. Prints a small table.

Setup: a CSV-provider store with one year of hourly values at one site (8,784 hours), then
- cold: first ``history`` of a new client (opens SQLite, loads the cell into memory);
- warm: ``history`` for random captures of that year (the in-memory per-cell copy);
- store read: ``WeatherStore.read_cell`` (what a cold lookup pays per cell);
- prefetch no-op: ``prefetch`` of 1,000 captures that are all in the store (open-meteo
  provider over the same values stored as final: planning only, zero requests; the URL points
  at a closed local port, so a request would fail loudly).
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from sedift_data.weather import WeatherClient, WeatherConfig, WeatherQuery


def _timeit(fn: Callable[[], object], n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def main() -> None:
    start = datetime(2023, 1, 1, tzinfo=UTC)
    hours = 366 * 24
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "year.csv"
        lines = ["time_utc,temp_c"]
        for h in range(hours):
            t = start + timedelta(hours=h)
            lines.append(f"{t:%Y-%m-%dT%H:%M:%SZ},{8 + 7 * math.sin(2 * math.pi * h / 24):.2f}")
        csv.write_text("\n".join(lines) + "\n")
        store = str(Path(tmp) / "store.sqlite")
        cfg = WeatherConfig(provider="csv", path=str(csv), store_path=store)
        t0 = time.perf_counter()
        WeatherClient(cfg).prefetch([])
        import_s = time.perf_counter() - t0

        rng = np.random.default_rng(0)
        times = [start + timedelta(hours=float(x)) for x in rng.uniform(80, hours - 10, 2000)]

        t0 = time.perf_counter()
        client = WeatherClient(cfg)
        client.history(times[0], 52.4, 9.75)
        cold_s = time.perf_counter() - t0

        it = iter(times * 10)
        warm_s = _timeit(lambda: client.history(next(it), 52.4, 9.75), 10000)
        read_s = _timeit(lambda: client.store.read_cell("csv", "csv", "any"), 20)

        # the open-meteo planning path over a full store: copy the year into its key
        om = WeatherClient(WeatherConfig(provider="open-meteo", store_path=store,
                                         open_meteo_url="http://127.0.0.1:9", max_retries=0),
                           clock=lambda: datetime(2025, 1, 1, tzinfo=UTC).timestamp())
        series = client.store.read_cell("csv", "csv", "any")
        hrs = list(range(series.first_hour, series.first_hour + series.temp_c.size))
        om.store.put_series("open-meteo", "best_match", "52.4000,9.7500", hrs,
                            series.temp_c.tolist(), [True] * len(hrs))
        queries = [WeatherQuery(t, 52.4, 9.75) for t in times[:1000]]
        t0 = time.perf_counter()
        stats = om.prefetch(queries)
        plan_s = time.perf_counter() - t0
        om_warm_s = _timeit(lambda: om.history(next(it), 52.4, 9.75), 10000)

    rows = [
        ("import 1 year CSV (8,784 h)", import_s * 1e3, "ms"),
        ("history, cold client (open + load cell)", cold_s * 1e3, "ms"),
        ("history, warm store, csv provider", warm_s * 1e6, "us"),
        ("history, warm store, open-meteo provider", om_warm_s * 1e6, "us"),
        ("store.read_cell (1 year)", read_s * 1e3, "ms"),
        (f"prefetch 1,000 stored captures ({stats.requests} requests)", plan_s * 1e3, "ms"),
    ]
    print(f"{'what':<52}{'time':>10}")
    for what, value, unit in rows:
        print(f"{what:<52}{value:>8.2f} {unit}")


if __name__ == "__main__":
    main()
