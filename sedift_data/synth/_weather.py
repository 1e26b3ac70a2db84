"""The site's synthetic hourly 2 m air temperature (and cloudiness) for a session.

A deterministic series for a seed: a seasonal mean from latitude and day of year, a diurnal
cycle peaking mid-afternoon local solar time whose amplitude shrinks on cloudy days, slow
multi-day variation, and one or two weather fronts (a few kelvin over about half a day).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

import numpy as np
import numpy.typing as npt

__all__ = ["HISTORY_HOURS", "WeatherSeries", "make_weather_series", "solar_elevation_deg"]

HISTORY_HOURS = 72


@dataclass(frozen=True, kw_only=True, eq=False)
class WeatherSeries:
    """Hourly series on the UTC hour.

    Attributes:
        start_utc: Aware UTC datetime of the first value (on the hour).
        temp_c: (N,) float64 air temperature, °C.
        clearness: (N,) float64 in [0, 1], 1 = clear sky (drives the solar and sky terms).
    """

    start_utc: datetime
    temp_c: npt.NDArray[np.float64]
    clearness: npt.NDArray[np.float64]

    def __post_init__(self) -> None:
        if self.start_utc.tzinfo is None or self.start_utc.utcoffset() != timedelta(0):
            raise ValueError(f"start_utc must be an aware UTC datetime, got {self.start_utc!r}")
        if self.temp_c.shape != self.clearness.shape or self.temp_c.ndim != 1:
            raise ValueError("temp_c and clearness must be 1-D arrays of the same length")

    @property
    def times_utc(self) -> list[datetime]:
        """The hour of every value (aware UTC)."""
        return [self.start_utc + timedelta(hours=i) for i in range(len(self.temp_c))]

    def index_of(self, time_utc: datetime) -> int:
        """Index of ``floor_hour(time_utc)``.

        Raises:
            ValueError: If the time lies outside the series.
        """
        k = math.floor((time_utc - self.start_utc).total_seconds() / 3600.0)
        if not 0 <= k < len(self.temp_c):
            raise ValueError(f"{time_utc.isoformat()} outside the weather series")
        return k

    def history(self, time_utc: datetime) -> npt.NDArray[np.float32]:
        """The 72 hourly values before the capture hour, oldest first, float32 °C.

        The window of :mod:`sedift_data.weather` (``hour_start_before_capture``): with
        ``h0 = floor_hour(time_utc)`` the values at ``h0 - 72 h, ..., h0 - 1 h``; exactly what
        a dataset build stores for this capture from ``weather.csv``.

        Raises:
            ValueError: If the window is not inside the series.
        """
        k = self.index_of(time_utc)
        if k < HISTORY_HOURS:
            raise ValueError(f"{time_utc.isoformat()}: fewer than 72 hours of history")
        return self.temp_c[k - HISTORY_HOURS : k].astype(np.float32)

    def clearness_at(self, time_utc: datetime) -> float:
        """Sky clearness at ``floor_hour(time_utc)``."""
        return float(self.clearness[self.index_of(time_utc)])

    def to_csv_text(self) -> str:
        """``time_utc,temp_c`` lines, ISO 8601 with ``Z``, temperatures to 0.01 °C."""
        lines = ["time_utc,temp_c"]
        for t, v in zip(self.times_utc, self.temp_c, strict=True):
            lines.append(f"{t.strftime('%Y-%m-%dT%H:%M:%SZ')},{v:.2f}")
        return "\n".join(lines) + "\n"


def solar_elevation_deg(time_utc: datetime, lat: float, lon: float) -> float:
    """Approximate solar elevation (degrees; declination + hour angle, no equation of time)."""
    doy = time_utc.timetuple().tm_yday
    hours = time_utc.hour + time_utc.minute / 60.0 + time_utc.second / 3600.0
    decl = math.radians(23.44) * math.sin(2.0 * math.pi * (284 + doy) / 365.0)
    hour_angle = math.radians(15.0 * (hours + lon / 15.0 - 12.0))
    phi = math.radians(lat)
    s = math.sin(phi) * math.sin(decl) + math.cos(phi) * math.cos(decl) * math.cos(hour_angle)
    return math.degrees(math.asin(max(-1.0, min(1.0, s))))


def _smooth_noise(rng: np.random.Generator, n: int, scale_h: float) -> npt.NDArray[np.float64]:
    """Unit-variance noise, smoothed with a Gaussian of ``scale_h`` hours."""
    pad = int(4 * scale_h)
    white = rng.standard_normal(n + 2 * pad)
    k = np.arange(-pad, pad + 1, dtype=np.float64)
    kern = np.exp(-0.5 * (k / scale_h) ** 2)
    out = np.convolve(white, kern / kern.sum(), mode="valid")[:n]
    return out / max(float(out.std()), 1e-9)


def make_weather_series(
    *, start_utc: datetime, hours: int, lat: float, lon: float, seed: int
) -> WeatherSeries:
    """The synthetic hourly series from ``start_utc`` for ``hours`` hours.

    Args:
        start_utc: Aware UTC datetime on the hour.
        hours: Number of hourly values.
        lat: Site latitude (degrees, signed).
        lon: Site longitude (degrees, signed, east positive).
        seed: Any integer; the same arguments give the same series.

    Returns:
        The :class:`WeatherSeries`.

    Raises:
        ValueError: If ``start_utc`` is not an aware UTC time on the hour or ``hours`` < 1.
    """
    if start_utc.tzinfo is None:
        raise ValueError("start_utc must be timezone-aware (UTC)")
    start_utc = start_utc.astimezone(UTC)
    if start_utc.minute or start_utc.second or start_utc.microsecond:
        raise ValueError(f"start_utc must be on the hour, got {start_utc.isoformat()}")
    if hours < 1:
        raise ValueError(f"hours must be >= 1, got {hours}")
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 7003])
    times = [start_utc + timedelta(hours=i) for i in range(hours)]
    doy = np.array([t.timetuple().tm_yday for t in times], dtype=np.float64)
    utc_h = np.array([t.hour for t in times], dtype=np.float64)
    # seasonal mean: warmest about day 200 (mid July) in the north, amplitude grows with latitude
    hemi = 1.0 if lat >= 0 else -1.0
    annual_mean = 27.0 - 0.33 * abs(lat)
    annual_amp = 2.0 + 0.13 * min(abs(lat), 70.0)
    seasonal = annual_mean + hemi * annual_amp * np.cos(2.0 * np.pi * (doy - 200.0) / 365.0)
    # cloudiness: slow random process in [0, 1]; clear days have large diurnal swings
    clear = 1.0 / (1.0 + np.exp(-1.6 * _smooth_noise(rng, hours, 14.0) - 0.3))
    solar_h = (utc_h + lon / 15.0) % 24.0
    diurnal_amp = 2.0 + 5.0 * clear
    diurnal = diurnal_amp * np.cos(2.0 * np.pi * (solar_h - 15.0) / 24.0)
    slow = 2.5 * _smooth_noise(rng, hours, 30.0)
    # fronts: logistic steps of 4-8 K over about 8 hours, alternating warm/cold
    fronts = np.zeros(hours)
    n_fronts = 1 + int(rng.integers(0, 2)) + hours // (24 * 10)
    x = np.arange(hours, dtype=np.float64)
    sign = rng.choice([-1.0, 1.0])
    for _ in range(n_fronts):
        centre = rng.uniform(0.15, 0.9) * hours
        size = rng.uniform(4.0, 8.0) * sign
        fronts += size / (1.0 + np.exp(-(x - centre) / 4.0))
        sign = -sign
    fronts -= fronts.mean()
    temp = seasonal + diurnal + slow + fronts + 0.3 * rng.standard_normal(hours)
    temp = np.round(temp, 2)  # what weather.csv holds, so the renderer and a reader agree
    return WeatherSeries(start_utc=start_utc, temp_c=temp, clearness=clear)
