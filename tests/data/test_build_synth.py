"""Known answer on a synthetic session: registered thermal images match the renderer's truth.

The session (``synth_session``) knows every sample point's true position in both stored
images (``truth.json``: ``rgb_xy``, ``thermal_xy``, ``temp_c``). After building the dataset
with the session's weather CSV and its true rig, for each point beyond 10 m:

* the registration maps the point's RGB position (through the output grid) to within 1
  thermal pixel of its true thermal position, and
* the shard's registered temperature at the point's output position equals the point's true
  temperature up to sensor noise.

The same with a rig calibrated from the session's own boards (the demo's path) is in
test_calibration_synth.py, beside that calibration.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from _sampling import sample_bilinear

from sedift_data.assemble.pipeline import BuildConfig, build_dataset
from sedift_data.registration import Registrar
from sedift_data.rig import Rig, write_rig
from sedift_data.shards.dataset import open_dataset
from sedift_data.synth import SynthConfig, synth_session

FAR_M = 10.0


@pytest.fixture(scope="module", params=["flir", "paired"])
def session(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory) -> dict:
    layout = request.param
    root = tmp_path_factory.mktemp(f"synth-{layout}")
    result = synth_session(
        root / "session",
        SynthConfig(captures=6, boards=0, seed=2, layout=layout, workers=1),
        progress=False,
    )
    truth = json.loads(result.truth_path.read_text())
    rig = Rig.from_dict(truth["rig"] if layout == "flir" else truth["rig_native"])
    rig_path = write_rig(rig, root / "true-rig.json")
    out = root / "data"
    summary = build_dataset(
        BuildConfig(
            capture_dirs=(str(root / "session" / "captures"),),
            rig=str(rig_path),
            out=str(out),
            weather=f"csv:{result.weather_path}",
            store=str(root / "weather.sqlite"),
            shard_size=4,
            workers=1,
        )
    )
    return {"truth": truth, "rig": rig, "out": out, "summary": summary, "layout": layout}


def test_every_synthetic_capture_is_in_the_dataset(session: dict) -> None:
    summary = session["summary"]
    assert summary.rejects == () and summary.total == len(session["truth"]["captures"])
    meta = open_dataset(session["out"]).meta
    by_name = {c["name"]: c for c in session["truth"]["captures"]}
    for row in meta.itertuples():
        name = Path(row.source).stem
        cap = by_name[name]
        assert row.category == cap["category"]
        assert row.time_utc == pd.Timestamp(cap["time_utc"])
        assert row.lat == pytest.approx(cap["position"]["lat"], abs=1e-6)


def test_registered_thermal_matches_the_truth_beyond_10_m(session: dict) -> None:
    ds = open_dataset(session["out"])
    meta = ds.meta
    registrar = Registrar(session["rig"])
    n_points = 0
    for cap in session["truth"]["captures"]:
        far = [p for p in cap["points"] if p["depth_m"] > FAR_M]
        if not far:
            continue
        row = meta.index[meta["source"].str.endswith(Path(cap["file"]).name)][0]
        sample = ds[int(row)]
        rgb_wh = tuple(session["rig"].rgb.size_wh)
        th_wh = tuple(session["rig"].thermal.size_wh)
        maps = registrar.maps_for(rgb_wh, th_wh)  # type: ignore[arg-type]
        rgb_xy = np.array([p["rgb_xy"] for p in far])
        thermal_xy = np.array([p["thermal_xy"] for p in far])
        temp_c = np.array([p["temp_c"] for p in far])
        out_xy = maps.output_from_rgb_xy(rgb_xy)
        mapped = np.column_stack(
            [sample_bilinear(m, out_xy) for m in (maps.thermal_map_x, maps.thermal_map_y)]
        )
        err_px = np.hypot(*(mapped - thermal_xy).T)
        assert np.all(err_px < 1.0), (cap["name"], err_px.max())
        registered = sample_bilinear(sample.thermal, out_xy)
        assert np.isfinite(registered).all()
        err_c = np.abs(registered - temp_c)
        assert np.median(err_c) < 0.15 and err_c.max() < 0.6, (cap["name"], err_c)
        n_points += len(far)
    assert n_points >= 20
