"""Material surface temperatures from the air-temperature history, the sun and the sky.

Each material's surface temperature is the first-order (exponential) response of the last 72
hourly air temperatures with the material's time constant, plus a daytime solar term (by solar
elevation, cloudiness and the material's absorptivity) and a constant offset (evaporative
cooling of vegetation, sky reflection of glass). The sky is very cold (clear-sky radiative
temperature well below the air). The history is the 72-vector the dataset stores, so a model
that sees it can learn the inertia; one that does not cannot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from datetime import datetime

import numpy as np
import numpy.typing as npt

from sedift_data.synth._weather import HISTORY_HOURS, solar_elevation_deg

__all__ = [
    "MATERIALS",
    "Material",
    "air_response_c",
    "material_temperatures_c",
    "material_terms",
    "solar_irradiance",
]


@dataclass(frozen=True, kw_only=True)
class Material:
    """Thermal and visible properties of a synthetic material.

    Attributes:
        name: Material name.
        id: Integer id used in rendered material maps.
        tau_h: Time constant of the response to air temperature (hours); 0 = no inertia.
        solar_k: Surface warming at full clear-sky sun, normal incidence (kelvin), already
            multiplied by the absorptivity.
        offset_k: Constant offset from the air response (kelvin).
    """

    name: str
    id: int
    tau_h: float
    solar_k: float
    offset_k: float


# Time constants: thin metal and glass respond within hours, a masonry facade and an asphalt
# layer in about a day; leaves track the air (transpiration keeps them close to it).
MATERIALS: dict[str, Material] = {
    "sky": Material(name="sky", id=0, tau_h=0.0, solar_k=0.0, offset_k=0.0),
    "facade": Material(name="facade", id=1, tau_h=22.0, solar_k=7.0, offset_k=0.5),
    "glass": Material(name="glass", id=2, tau_h=2.0, solar_k=2.0, offset_k=-3.0),
    "asphalt": Material(name="asphalt", id=3, tau_h=28.0, solar_k=16.0, offset_k=0.8),
    "vegetation": Material(name="vegetation", id=4, tau_h=0.7, solar_k=1.5, offset_k=-1.0),
    "car": Material(name="car", id=5, tau_h=1.5, solar_k=11.0, offset_k=0.0),
    "board": Material(name="board", id=6, tau_h=0.0, solar_k=0.0, offset_k=0.0),
}
MATERIAL_BY_ID: dict[int, Material] = {m.id: m for m in MATERIALS.values()}


def air_response_c(history_c: npt.ArrayLike, tau_h: float) -> float:
    """First-order response to an hourly air-temperature history, at its last hour.

    ``y_0 = T_0``, ``y_k = y_{k-1} + (1 - exp(-1/tau)) (T_k - y_{k-1})``: the exact step
    response of ``dy/dt = (T - y) / tau`` to hourly samples; ``tau = 0`` returns the last value.

    Args:
        history_c: (72,) hourly air temperature, °C, oldest first.
        tau_h: Time constant in hours (>= 0).

    Returns:
        The response at the last hour, °C.

    Raises:
        ValueError: If the history is not 72 finite values or ``tau_h`` < 0.
    """
    hist = np.asarray(history_c, dtype=np.float64).reshape(-1)
    if hist.shape != (HISTORY_HOURS,) or not np.all(np.isfinite(hist)):
        raise ValueError(f"history must be {HISTORY_HOURS} finite values, got shape {hist.shape}")
    if tau_h < 0:
        raise ValueError(f"tau_h must be >= 0, got {tau_h}")
    if tau_h == 0:
        return float(hist[-1])
    alpha = 1.0 - math.exp(-1.0 / tau_h)
    y = float(hist[0])
    for value in hist[1:]:
        y += alpha * (float(value) - y)
    return y


def solar_irradiance(time_utc: datetime, lat: float, lon: float, clearness: float) -> float:
    """Relative global irradiance in [0, 1] (1 = clear sky, sun at zenith)."""
    elev = solar_elevation_deg(time_utc, lat, lon)
    if elev <= 0.0:
        return 0.0
    return float(math.sin(math.radians(elev)) ** 1.15 * (0.25 + 0.75 * clearness))


def material_terms(
    history_c: npt.ArrayLike,
    *,
    time_utc: datetime,
    lat: float,
    lon: float,
    clearness: float,
) -> dict[str, tuple[float, float]]:
    """The two parts of every material's surface temperature at a capture time.

    Args:
        history_c: (72,) hourly air temperature, °C, oldest first: the 72 hours before the
            capture hour (the window of ``sedift_data.weather``).
        time_utc: Capture time (aware UTC), for the solar term.
        lat: Latitude (degrees).
        lon: Longitude (degrees, east positive).
        clearness: Sky clearness in [0, 1] (1 = clear).

    Returns:
        ``{material name: (base_c, solar_c)}``: ``base_c`` is the inertial response to the air
        history plus the material's offset, ``solar_c`` the solar warming of a fully sunlit
        face (a face receives ``sun_factor * solar_c``). The sky's base is its radiative
        temperature at the zenith.

    Raises:
        ValueError: If the history is malformed or ``clearness`` is outside [0, 1].
    """
    if not 0.0 <= clearness <= 1.0:
        raise ValueError(f"clearness must be in [0, 1], got {clearness}")
    sun = solar_irradiance(time_utc, lat, lon, clearness)
    hist = np.asarray(history_c, dtype=np.float64).reshape(-1)
    air_now = air_response_c(hist, 0.0)
    out: dict[str, tuple[float, float]] = {}
    for name, mat in MATERIALS.items():
        if name == "sky":
            # a clear sky radiates like a body 20-45 K below the air; an overcast one ~8 K
            out[name] = (air_now - (8.0 + 37.0 * clearness), 0.0)
        elif name == "board":
            out[name] = (air_now, 0.0)
        else:
            out[name] = (air_response_c(hist, mat.tau_h) + mat.offset_k, mat.solar_k * sun)
    return out


def material_temperatures_c(
    history_c: npt.ArrayLike,
    *,
    time_utc: datetime,
    lat: float,
    lon: float,
    clearness: float,
) -> dict[str, float]:
    """Every material's surface temperature (°C) for a fully sunlit face.

    The sum of the two parts of :func:`material_terms` (same arguments and errors).
    """
    terms = material_terms(history_c, time_utc=time_utc, lat=lat, lon=lon, clearness=clearness)
    return {name: base + solar for name, (base, solar) in terms.items()}
