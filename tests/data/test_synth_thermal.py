"""The synthetic thermal model: inertia, solar term, sky, and the weather dependence."""

from __future__ import annotations

import math
from datetime import UTC, datetime

import numpy as np
import pytest

from sedift_data.synth import (
    MATERIALS,
    make_scene,
    make_true_rig,
    material_terms,
    render_scene_thermal,
)
from sedift_data.synth._render import RigRenderer
from sedift_data.synth._thermal import air_response_c, material_temperatures_c

SITE = {"lat": 52.37, "lon": 9.73}
NOON = datetime(2024, 3, 5, 11, 30, tzinfo=UTC)
NIGHT = datetime(2024, 3, 5, 1, 30, tzinfo=UTC)


def test_air_response_known_answers() -> None:
    assert air_response_c(np.full(72, 7.5), 22.0) == pytest.approx(7.5)
    step = np.r_[np.zeros(36), np.full(36, 10.0)]
    for tau in (0.7, 2.0, 22.0):
        # exact response of dy/dt = (T - y)/tau to the hourly step, 36 h after it
        assert air_response_c(step, tau) == pytest.approx(10 * (1 - math.exp(-36 / tau)))
    assert air_response_c(step, 0.0) == 10.0


@pytest.mark.parametrize("bad", [np.zeros(71), np.r_[np.zeros(71), np.nan]])
def test_air_response_rejects_bad_history(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match="72 finite"):
        air_response_c(bad, 1.0)


def test_sun_warms_absorbing_materials_by_day_only() -> None:
    hist = np.full(72, 8.0)
    day = material_temperatures_c(hist, time_utc=NOON, clearness=1.0, **SITE)
    night = material_temperatures_c(hist, time_utc=NIGHT, clearness=1.0, **SITE)
    overcast = material_temperatures_c(hist, time_utc=NOON, clearness=0.0, **SITE)
    assert day["asphalt"] - night["asphalt"] > 5.0
    assert day["car"] - night["car"] > 3.0
    assert abs(day["vegetation"] - night["vegetation"]) < 1.5
    assert day["asphalt"] - overcast["asphalt"] > 2.0
    # the clear sky is far colder than the air, an overcast one much less so
    assert night["sky"] < 8.0 - 30.0 and overcast["sky"] > 8.0 - 10.0


def test_material_terms_validate_clearness() -> None:
    with pytest.raises(ValueError, match="clearness"):
        material_terms(np.zeros(72), time_utc=NOON, clearness=1.5, **SITE)


def _interior(material: np.ndarray, mid: int) -> np.ndarray:
    """Pixels of a material at least ~2 native pixels from any other (blur cannot reach)."""
    import cv2

    mask = (material == mid).astype(np.uint8)
    return cv2.erode(mask, np.ones((11, 11), np.uint8)).astype(bool)


def _material_means(render, ids):  # type: ignore[no-untyped-def]
    return {
        name: float(render.stored[_interior(render.material, i)].mean()) for name, i in ids.items()
    }


def test_weather_history_changes_the_thermal_image_in_the_direction_of_inertia() -> None:
    """Same scene, same time, same final air temperature; different 72-hour histories."""
    rig = make_true_rig(0)
    renderer = RigRenderer(rig)
    scene = make_scene("urban", np.random.default_rng(5))  # a street with sky and every material
    warming = np.linspace(-2.0, 10.0, 72)  # a cold spell ending at 10 °C
    cooling = np.linspace(22.0, 10.0, 72)  # a warm spell ending at 10 °C
    assert warming[-1] == cooling[-1]
    kw = {"time_utc": NOON, "clearness": 0.6, "noise_k": 0.07, "renderer": renderer, **SITE}
    a = render_scene_thermal(scene, rig, warming, seed=1, **kw)
    b = render_scene_thermal(scene, rig, cooling, seed=2, **kw)
    assert np.array_equal(a.material, b.material)
    diff = b.stored - a.stored
    noise_only = render_scene_thermal(scene, rig, warming, seed=3, **kw).stored - a.stored
    assert np.abs(diff).mean() > 10 * np.abs(noise_only).mean()
    ids = {
        n: m.id for n, m in MATERIALS.items() if np.count_nonzero(_interior(a.material, m.id)) > 300
    }
    assert {"facade", "asphalt", "sky", "glass"} <= set(ids)
    ma, mb = _material_means(a, ids), _material_means(b, ids)
    delta = {n: mb[n] - ma[n] for n in ids}
    # slow materials remember the warm spell, fast ones follow the air, the sky has no memory
    assert delta["asphalt"] > 3.0 and delta["facade"] > 3.0
    assert delta["asphalt"] > delta["glass"] > 0.2
    assert abs(delta["sky"]) < 0.05
    if "vegetation" in delta:
        assert 0.0 < delta["vegetation"] < delta["glass"]
    by_tau = sorted((MATERIALS[n].tau_h, delta[n]) for n in delta if n != "sky")
    assert [d for _, d in by_tau] == sorted(d for _, d in by_tau)
