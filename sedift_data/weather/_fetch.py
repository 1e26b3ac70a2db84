"""The HTTP half of :class:`~sedift_data.weather.WeatherClient`: Open-Meteo spans into the store.

:class:`RetrySession` is a ``requests.Session`` with urllib3's :class:`~urllib3.util.Retry`
mounted for the transient failures (timeouts, connection errors, HTTP 500/502/503/504,
``Retry-After`` honoured), sleeping through the injected ``sleep`` so tests need no real waits,
and reporting every failed attempt (the store's fetch log counts retries too).
:mod:`sedift_data.weather._openmeteo` keeps what urllib3 cannot know: the 429 reasons (minutely
vs hourly/daily, read from the body) and the retry of a broken 200 body.
:class:`SpanFetcher` makes the requests of a plan one at a time and writes what they bring.
"""

from __future__ import annotations

import logging
import random
from collections.abc import Callable
from dataclasses import dataclass
from datetime import date
from typing import Any

import numpy as np
import requests
from requests.adapters import HTTPAdapter
from urllib3.util.retry import Retry

from sedift_data.errors import WeatherRateLimitError
from sedift_data.weather import _openmeteo
from sedift_data.weather.config import WeatherConfig
from sedift_data.weather.store import CellInfo, WeatherStore

__all__ = ["RetrySession", "SpanFailure", "SpanFetcher"]

logger = logging.getLogger(__name__)

USER_AGENT = "sedift (https://github.com/sedift)"
EPOCH_ORDINAL = date(1970, 1, 1).toordinal()
RetryHook = Callable[[int | None, str], None]
ProgressCallback = Callable[[int, int], None]


@dataclass(frozen=True)
class SpanFailure:
    """A span the provider refused (e.g. a 400 "out of allowed range"); its captures fail later.

    Attributes:
        cell: Location key.
        start_day: First UTC day of the span.
        end_day: Last UTC day (inclusive).
        reason: The provider's reason text.
    """

    cell: str
    start_day: date
    end_day: date
    reason: str


class _Hooks:
    """Shared by a session's Retry and every copy urllib3 makes of it (``Retry.new``)."""

    def __init__(self, sleep: Callable[[float], None], backoff_s: float) -> None:
        self.sleep = sleep
        self.backoff_s = backoff_s
        self.on_retry: RetryHook | None = None


class _Retry(Retry):
    """urllib3's Retry with sedift's schedule (``backoff_s * 2**(n-1)`` plus up to 10 %
    jitter, from the first retry on), an injected sleep and a hook per failed attempt."""

    hooks: _Hooks

    def new(self, **kw: Any) -> _Retry:
        retry = super().new(**kw)
        retry.hooks = self.hooks
        return retry

    def get_backoff_time(self) -> float:
        n = len(self.history)
        if n == 0:
            return 0.0
        return float(self.hooks.backoff_s * 2 ** (n - 1) * (1.0 + 0.1 * random.random()))

    def sleep(self, response: Any = None) -> None:
        if self.respect_retry_after_header and response is not None:
            after = self.get_retry_after(response)
            if after is not None:
                self.hooks.sleep(after)
                return
        delay = self.get_backoff_time()
        logger.info("Open-Meteo attempt %d failed; retrying in %.1f s", len(self.history), delay)
        if delay > 0:
            self.hooks.sleep(delay)

    def increment(self, method: str | None = None, url: str | None = None,
                  response: Any = None, error: Exception | None = None,
                  _pool: Any = None, _stacktrace: Any = None) -> _Retry:
        retry = super().increment(method, url, response, error, _pool, _stacktrace)
        # reached only when urllib3 will try again (the last failure raises MaxRetryError and
        # is reported by the caller, with the response or the exception it ends with)
        hook = self.hooks.on_retry
        if hook is not None:
            if response is not None:
                hook(int(response.status), f"HTTP {response.status} (retried by urllib3)")
            else:
                hook(None, f"{type(error).__name__}: {error}"[:300])
        return retry


class RetrySession:
    """A ``requests.Session`` that retries transient failures with urllib3's ``Retry``.

    Args:
        max_retries: Retries of a timeout, connection error or HTTP 500/502/503/504.
        backoff_s: First retry delay; doubles per retry, plus up to 10 % jitter.
        sleep: ``time.sleep`` or a test double.

    After the last retry a 5xx comes back as the response (``raise_on_status=False``), a
    connection failure or timeout as ``requests.ConnectionError``/``requests.Timeout``.
    """

    def __init__(self, *, max_retries: int, backoff_s: float,
                 sleep: Callable[[float], None]) -> None:
        self._hooks = _Hooks(sleep, backoff_s)
        retry = _Retry(
            total=max_retries, connect=max_retries, read=max_retries, status=max_retries,
            other=0, redirect=5, allowed_methods=frozenset({"GET"}),
            status_forcelist=_openmeteo.TRANSIENT_STATUS, raise_on_status=False,
        )
        retry.hooks = self._hooks
        self.session = requests.Session()
        self.session.headers["User-Agent"] = USER_AGENT
        adapter = HTTPAdapter(max_retries=retry)
        self.session.mount("http://", adapter)
        self.session.mount("https://", adapter)

    def get(self, url: str, *, params: dict[str, str], timeout_s: float,
            on_retry: RetryHook | None = None) -> requests.Response:
        """``GET url?params``; ``on_retry(status or None, reason)`` for each retried attempt."""
        self._hooks.on_retry = on_retry
        try:
            return self.session.get(url, params=params, timeout=(timeout_s, timeout_s))
        finally:
            self._hooks.on_retry = None

    def close(self) -> None:
        """Close the connection pool."""
        self.session.close()


class SpanFetcher:
    """Fetches Open-Meteo spans (whole UTC days of one cell) into the store, one at a time.

    Remembers the days it asked for in this run (``attempted``) and the reasons of refused days
    (``failed``), so a client never asks twice; ``requests_made`` counts every HTTP attempt.
    """

    def __init__(self, config: WeatherConfig, store: WeatherStore, *,
                 sleep: Callable[[float], None], clock: Callable[[], float]) -> None:
        self.config = config
        self.store = store
        self._sleep = sleep
        self._clock = clock
        self._session: RetrySession | None = None
        self.requests_made = 0
        self.attempted: set[tuple[str, int]] = set()
        self.failed: dict[tuple[str, int], str] = {}

    def close(self) -> None:
        """Close the HTTP session of this process."""
        if self._session is not None:
            self._session.close()
            self._session = None

    def _http(self) -> RetrySession:
        if self._session is None:
            self._session = RetrySession(max_retries=self.config.max_retries,
                                         backoff_s=self.config.backoff_s, sleep=self._sleep)
        return self._session

    def fetch_span(self, cell: str, first_day: int, last_day: int) -> int:
        """Fetch days ``first_day..last_day`` (days since 1970-01-01) of ``cell`` and store
        them; returns the hour rows written."""
        lat, lon = (float(x) for x in cell.split(","))
        cfg = self.config
        provider, model = cfg.provider, str(cfg.model)

        def on_request(url: str, status: int | None, reason: str, n_hours: int) -> None:
            self.requests_made += 1
            self.store.log_fetch(provider, model, cell, url, status, reason, n_hours)

        result = _openmeteo.fetch_archive(
            self._http(), str(cfg.open_meteo_url), lat=lat, lon=lon,
            start_day=date.fromordinal(first_day + EPOCH_ORDINAL),
            end_day=date.fromordinal(last_day + EPOCH_ORDINAL), model=model,
            timeout_s=cfg.timeout_s, max_retries=cfg.max_retries, backoff_s=cfg.backoff_s,
            minutely_wait_s=cfg.minutely_wait_s, sleep=self._sleep, on_request=on_request)
        for d in range(first_day, last_day + 1):
            self.attempted.add((cell, d))
        now_h = int(self._clock() // 3600)
        cutoff = now_h - int(cfg.final_after_days * 24)
        hours, values = result.hours, result.temp_c
        inside = (hours >= first_day * 24) & (hours < (last_day + 1) * 24) & (hours <= now_h)
        hours, values = hours[inside], values[inside]
        valid = ~np.isnan(values)
        if not valid.any():
            return 0
        keep = np.arange(hours.shape[0]) <= np.flatnonzero(valid)[-1]  # drop trailing nulls
        final = hours <= cutoff
        keep &= valid | final  # a recent null is "not yet known", not "missing"
        self.store.put_cell(provider, model, CellInfo(
            cell, lat, lon, result.grid_lat, result.grid_lon, result.elevation_m))
        return self.store.put_series(provider, model, cell, hours[keep].tolist(),
                                     values[keep].tolist(), final[keep].tolist(),
                                     fetched_at=int(self._clock()))

    def run_plan(self, plan: list[tuple[str, int, int]],
                 on_span: ProgressCallback | None) -> tuple[int, list[SpanFailure]]:
        """Fetch every ``(cell, first_day, last_day)`` span; a refused span is a failure.

        Raises:
            WeatherRateLimitError: An hourly/daily limit was hit (says how much is left).
            WeatherUnavailableError: The service stayed unreachable after the retries.
        """
        stored = 0
        failures = []
        for i, (cell, a, b) in enumerate(plan):
            if i and self.config.request_spacing_s:
                self._sleep(self.config.request_spacing_s)
            try:
                stored += self.fetch_span(cell, a, b)
            except _openmeteo.RejectedRequestError as err:
                for d in range(a, b + 1):
                    self.attempted.add((cell, d))
                    self.failed[(cell, d)] = err.message
                failures.append(SpanFailure(cell, date.fromordinal(a + EPOCH_ORDINAL),
                                            date.fromordinal(b + EPOCH_ORDINAL), err.message))
                logger.warning("Open-Meteo refused %s days %d..%d: %s", cell, a, b, err.message)
            except WeatherRateLimitError as err:
                left = len(plan) - i
                raise WeatherRateLimitError(
                    f"{err.message} Stopped with {left} of {len(plan)} spans left to fetch; "
                    "everything fetched so far is in the store, so rerun the same command "
                    "later to resume.") from err
            if on_span is not None:
                on_span(i + 1, len(plan))
        return stored, failures
