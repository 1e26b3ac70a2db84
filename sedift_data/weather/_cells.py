"""Location keys: snapped grid cells, DWD stations, and distances."""

from __future__ import annotations

import math

__all__ = ["ANY_CELL", "cell_key", "haversine_km", "snap"]

ANY_CELL = "any"


def snap(lat: float, lon: float, grid_deg: float) -> tuple[float, float]:
    """Snap a position to the centre of its ``grid_deg`` cell (degrees, rounded to 1e-6)."""
    return (round(round(lat / grid_deg) * grid_deg, 6), round(round(lon / grid_deg) * grid_deg, 6))


def cell_key(lat: float, lon: float) -> str:
    """The store key of a snapped position, e.g. ``"52.4000,9.7500"``."""
    # '+ 0.0' turns -0.0 into 0.0 so the key is unique
    return f"{lat + 0.0:.4f},{lon + 0.0:.4f}"


def haversine_km(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Great-circle distance in kilometres (mean Earth radius 6371 km)."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * 6371.0 * math.asin(min(1.0, math.sqrt(a)))
