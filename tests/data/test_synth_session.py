"""A tiny synthetic session end to end: every file reads back with its truth."""

from __future__ import annotations

import hashlib
import json
import pathlib
from datetime import UTC, datetime, timedelta

import cv2
import numpy as np
import pytest

from sedift_data.capture import read_capture
from sedift_data.errors import SynthOutputError
from sedift_data.rig import Rig, read_rig
from sedift_data.synth import SynthConfig, synth_session
from sedift_data.synth._capture import sample_bilinear

NOISE_K = 0.07


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[pathlib.Path, dict, object]:
    out = tmp_path_factory.mktemp("synth") / "session"
    result = synth_session(
        out, SynthConfig(captures=4, boards=3, seed=3, workers=1), progress=False
    )
    return out, json.loads((out / "truth.json").read_text()), result


@pytest.fixture(scope="module")
def paired(tmp_path_factory: pytest.TempPathFactory) -> tuple[pathlib.Path, dict]:
    out = tmp_path_factory.mktemp("synth") / "paired"
    synth_session(
        out, SynthConfig(captures=4, boards=1, seed=3, workers=1, layout="paired"), progress=False
    )
    return out, json.loads((out / "truth.json").read_text())


def test_layout_and_summary(session) -> None:  # type: ignore[no-untyped-def]
    out, truth, result = session
    assert result.n_captures == 4 and result.n_boards == 3
    assert sorted(p.name for p in (out / "boards").iterdir()) == [
        "board_000.jpg",
        "board_001.jpg",
        "board_002.jpg",
    ]
    cats = [c["category"] for c in truth["captures"]]
    assert set(cats) == {"urban", "nature", "object"}
    for c in truth["captures"]:
        assert c["file"] == f"captures/{c['category']}/{c['name']}.jpg"
        assert c["name"].startswith(c["category"] + "_")
        assert (out / c["file"]).is_file()
    for cat in ("urban", "nature", "object"):  # a stable first file per category (make demo)
        assert (out / "captures" / cat / f"{cat}_0000.jpg").is_file()
    # published files get the mode of a plain open(), not mkstemp's 0600
    import os

    umask = os.umask(0o022)
    os.umask(umask)
    for p in (out / "truth.json", out / "rig-truth.json", out / "weather.csv", *result.files):
        assert p.stat().st_mode & 0o777 == 0o666 & ~umask, p
    assert len(result.files) == 7 and all(p.is_file() for p in result.files)
    times = [c["time_utc"] for c in truth["captures"]]
    assert times == sorted(times)


def test_every_capture_reads_back_with_its_truth(session) -> None:  # type: ignore[no-untyped-def]
    out, truth, _ = session
    for c in truth["captures"]:
        cap = read_capture(out / c["file"])
        assert cap.visible is not None and cap.visible.shape == (1440, 1080, 3)
        assert cap.raw.shape == (640, 480) and cap.raw.dtype == np.uint16
        assert cap.time_utc == datetime.fromisoformat(c["time_utc"])
        assert cap.time_source == "flir-camerainfo"
        assert cap.tz_offset_min == c["tz_offset_min"] == 60  # Hannover in March: CET
        assert cap.position is not None
        assert cap.position.lat == pytest.approx(c["position"]["lat"], abs=1e-9)
        assert cap.position.lon == pytest.approx(c["position"]["lon"], abs=1e-9)
        assert cap.params is not None and cap.params.emissivity == pytest.approx(0.95)
        # known answer: the file's temperatures at the truth points are the true surface
        # temperatures, up to the sensor noise
        pts = c["points"]
        assert len(pts) >= 20
        assert sum(p["depth_m"] > 10 for p in pts) >= 5
        txy = np.array([p["thermal_xy"] for p in pts])
        want = np.array([p["temp_c"] for p in pts])
        err = sample_bilinear(cap.temp_c, txy) - want
        assert np.abs(err).max() < 5 * NOISE_K, c["file"]
        assert np.abs(err).mean() < 1.5 * NOISE_K
        lo, hi = c["depth_range_m"]
        assert 2.5 <= lo < 10.0 and 20.0 < hi <= 50.5
        assert all(lo - 1e-3 <= p["depth_m"] <= hi + 1e-3 for p in pts)


def test_truth_points_are_consistent_with_the_rig(session) -> None:  # type: ignore[no-untyped-def]
    out, truth, _ = session
    rig = Rig.from_dict(truth["rig"])
    from_file = read_rig(out / "rig-truth.json")
    assert from_file.source == "truth"
    assert np.array_equal(from_file.thermal.K, rig.thermal.K) and np.array_equal(from_file.t, rig.t)
    assert rig.source == "truth"
    assert rig.rgb.size_wh == (1080, 1440) and rig.thermal.size_wh == (480, 640)
    assert 0.009 < np.linalg.norm(rig.t) < 0.013
    for c in truth["captures"]:
        xyz = np.array([p["xyz_m"] for p in c["points"]])
        rgb_xy = np.array([p["rgb_xy"] for p in c["points"]])
        th_xy = np.array([p["thermal_xy"] for p in c["points"]])
        r1, _ = cv2.projectPoints(xyz, np.zeros(3), np.zeros(3), rig.rgb.K, rig.rgb.dist)
        rvec, _ = cv2.Rodrigues(rig.R)
        r2, _ = cv2.projectPoints(xyz, rvec, rig.t, rig.thermal.K, rig.thermal.dist)
        assert np.abs(r1.reshape(-1, 2) - rgb_xy).max() < 1e-3
        assert np.abs(r2.reshape(-1, 2) - th_xy).max() < 1e-3
        assert np.allclose(xyz[:, 2], [p["depth_m"] for p in c["points"]], atol=1e-4)


def test_near_points_show_the_parallax_of_the_baseline(session) -> None:  # type: ignore[no-untyped-def]
    # the residual of the infinite homography at depth Z is f * |t| / Z (paper, eq. remainingerror)
    _, truth, _ = session
    rig = Rig.from_dict(truth["rig"])
    H = rig.thermal_from_rgb()
    for c in truth["captures"]:
        for p in c["points"]:
            n = cv2.undistortPoints(
                np.array([[p["rgb_xy"]]]), rig.rgb.K, rig.rgb.dist, P=rig.rgb.K
            ).reshape(2)
            m = H @ np.array([n[0], n[1], 1.0])
            d = cv2.undistortPoints(
                np.array([[p["thermal_xy"]]]), rig.thermal.K, rig.thermal.dist, P=rig.thermal.K
            ).reshape(2)
            residual = np.linalg.norm(m[:2] / m[2] - d)
            expected = rig.thermal.K[0, 0] * np.linalg.norm(rig.t[:2]) / p["depth_m"]
            assert residual == pytest.approx(expected, rel=0.2, abs=0.05)


def test_boards_are_detected_in_both_modalities(session) -> None:  # type: ignore[no-untyped-def]
    out, truth, _ = session
    assert truth["board"]["inner_corners"] == [9, 6]
    found_rgb = found_th = 0
    for b in truth["boards"]:
        cap = read_capture(out / b["file"])
        assert cap.raw.shape == (640, 480)
        assert 15.0 <= b["tilt_deg"] <= 40.0 and 0.5 <= b["distance_m"] <= 2.0
        gray = cv2.cvtColor(cap.visible, cv2.COLOR_RGB2GRAY)
        ok, corners = cv2.findChessboardCornersSB(gray, (9, 6))
        if ok:
            found_rgb += 1
            assert _match_px(corners, b["corners_rgb_xy"]) < 1.5
        t = cap.temp_c
        lo, hi = np.percentile(t, [1, 99])
        g = np.clip((t - lo) / (hi - lo) * 255, 0, 255).astype(np.uint8)
        ok, corners = cv2.findChessboardCornersSB(g, (9, 6))
        if ok:
            found_th += 1
            assert _match_px(corners, b["corners_thermal_xy"]) < 3.0
    assert found_rgb >= 2 and found_th >= 2


def test_board_squares_have_the_documented_temperatures(session) -> None:  # type: ignore[no-untyped-def]
    """Known answer: square centres read air + heat_k (+ contrast_k on black squares).

    The squares are only 3-9 native pixels wide, so the sensor blur takes a little of the
    contrast even at their centres (about 0.2 K of 2.5 K at 1.5 m).
    """
    out, truth, _ = session
    spec = truth["board"]
    rig = Rig.from_dict(truth["rig"])
    rvec, _ = cv2.Rodrigues(rig.R)
    cols, rows = spec["inner_corners"]
    s = spec["square_m"]
    centres, black = [], []
    for j in range(rows - 1):
        for i in range(cols - 1):
            centres.append([(i + 0.5) * s, (j + 0.5) * s, 0.0])
            black.append((i + j) % 2 == 0)
    centres_b, is_black = np.array(centres), np.array(black)
    for b in truth["boards"]:
        cap = read_capture(out / b["file"])
        X = centres_b @ np.array(b["R_board"]).T + np.array(b["t_board"])
        xy, _ = cv2.projectPoints(X, rvec, rig.t, rig.thermal.K, rig.thermal.dist)
        got = sample_bilinear(cap.temp_c, xy.reshape(-1, 2))
        base = b["air_temp_c"] + spec["heat_k"]
        want = base + spec["contrast_k"] * is_black
        assert np.median(np.abs(got - want)) < 0.3, b["file"]
        assert np.abs(got - want).max() < 0.8, b["file"]
        contrast = got[is_black].mean() - got[~is_black].mean()
        assert 0.8 * spec["contrast_k"] < contrast <= spec["contrast_k"] + 0.05
        assert (
            abs(
                (got[is_black].mean() + got[~is_black].mean()) / 2 - (base + spec["contrast_k"] / 2)
            )
            < 0.1
        )


def _match_px(found: np.ndarray, truth: list) -> float:  # type: ignore[type-arg]
    f = found.reshape(-1, 2)
    t = np.asarray(truth)
    return float(np.linalg.norm(f[:, None] - t[None], axis=2).min(axis=1).max())


def test_weather_csv_covers_the_session_and_matches_the_histories(session) -> None:  # type: ignore[no-untyped-def]
    from sedift_data.weather._csv import read_weather_csv

    out, truth, _ = session
    lines = (out / "weather.csv").read_text().splitlines()
    assert lines[0] == "time_utc,temp_c"
    first = datetime.fromisoformat(lines[1].split(",")[0])
    last = datetime.fromisoformat(lines[-1].split(",")[0])
    assert first <= datetime(2024, 3, 1, tzinfo=UTC) - timedelta(days=3)
    assert last >= datetime(2024, 3, 8, tzinfo=UTC)
    (series,) = read_weather_csv(out / "weather.csv")
    values = np.asarray(series.temp_c)
    for c in truth["captures"]:
        t = datetime.fromisoformat(c["time_utc"])
        h0 = int((t.replace(minute=0, second=0) - first).total_seconds() // 3600)
        assert values[h0 - 1] == pytest.approx(c["air_temp_c"], abs=0.006)


def test_paired_layout_reads_back(paired) -> None:  # type: ignore[no-untyped-def]
    out, truth = paired
    assert truth["layout"] == "paired"
    rig = Rig.from_dict(truth["rig"])
    assert rig.thermal.size_wh == (120, 160)
    assert (out / "boards" / "pairs.csv").is_file()
    board = read_capture(out / truth["boards"][0]["file"])
    assert board.raw.shape == (160, 120) and board.visible is not None
    assert board.time_utc == datetime.fromisoformat(truth["boards"][0]["time_utc"])
    for c in truth["captures"]:
        folder = out / "captures" / c["category"]
        assert (folder / "pairs.csv").is_file()
        cap = read_capture(out / c["file"])
        assert cap.visible is not None and cap.visible.shape == (1440, 1080, 3)
        assert cap.raw.shape == (160, 120) and cap.raw.dtype == np.uint16
        assert cap.time_utc == datetime.fromisoformat(c["time_utc"])
        assert cap.position is not None
        assert cap.position.lat == pytest.approx(c["position"]["lat"], abs=1e-9)
        txy = np.array([p["thermal_xy"] for p in c["points"]])
        want = np.array([p["temp_c"] for p in c["points"]])
        err = sample_bilinear(cap.temp_c, txy) - want
        assert np.abs(err).max() < 5 * NOISE_K and np.abs(err).mean() < 1.5 * NOISE_K


def test_paired_and_flir_layouts_render_the_same_scenes(session, paired) -> None:  # type: ignore[no-untyped-def]
    _, t_flir, _ = session
    _, t_pair = paired
    a, b = t_flir["captures"][0], t_pair["captures"][0]
    assert a["time_utc"] == b["time_utc"] and a["category"] == b["category"]
    assert a["depth_range_m"] == b["depth_range_m"]


def test_same_seed_same_bytes(tmp_path: pathlib.Path) -> None:
    cfg = SynthConfig(captures=1, boards=1, seed=11, workers=1)
    digests = []
    for name in ("a", "b"):
        res = synth_session(tmp_path / name, cfg, progress=False)
        digests.append([hashlib.sha256(p.read_bytes()).hexdigest() for p in res.files])
        digests.append(hashlib.sha256(res.weather_path.read_bytes()).hexdigest())
    assert digests[0] == digests[2] and digests[1] == digests[3]
    other = synth_session(
        tmp_path / "c", SynthConfig(captures=1, boards=1, seed=12, workers=1), progress=False
    )
    assert [hashlib.sha256(p.read_bytes()).hexdigest() for p in other.files] != digests[0]


@pytest.mark.slow
def test_worker_count_does_not_change_the_output(tmp_path: pathlib.Path) -> None:
    files = {}
    for workers in (1, 2):
        res = synth_session(
            tmp_path / str(workers),
            SynthConfig(captures=3, boards=1, seed=5, workers=workers),
            progress=False,
        )
        files[workers] = [hashlib.sha256(p.read_bytes()).hexdigest() for p in res.files]
    assert files[1] == files[2]


def test_refuses_a_folder_that_is_not_a_session(tmp_path: pathlib.Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(SynthOutputError, match="not empty") as info:
        synth_session(tmp_path, SynthConfig(captures=0, boards=1, workers=1), progress=False)
    assert str(tmp_path) in str(info.value)
    assert (tmp_path / "notes.txt").read_text() == "mine"
    f = tmp_path / "afile"
    f.write_text("x")
    with pytest.raises(SynthOutputError, match="not a folder"):
        synth_session(f, SynthConfig(captures=0, boards=1, workers=1), progress=False)


def test_replaces_an_earlier_session(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "s"
    synth_session(out, SynthConfig(captures=0, boards=2, workers=1), progress=False)
    synth_session(out, SynthConfig(captures=0, boards=1, workers=1), progress=False)
    assert sorted(p.name for p in (out / "boards").iterdir()) == ["board_000.jpg"]


def test_replaces_an_interrupted_session(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "s"
    synth_session(out, SynthConfig(captures=0, boards=2, workers=1), progress=False)
    (out / "truth.json").unlink()  # as if killed before the end: only the marker tells
    synth_session(out, SynthConfig(captures=0, boards=1, workers=1), progress=False)
    assert sorted(p.name for p in (out / "boards").iterdir()) == ["board_000.jpg"]


@pytest.mark.parametrize(
    "bad",
    [
        {"days": 0},
        {"captures": -1},
        {"captures": 0, "boards": 0},
        {"lat": 95.0},
        {"layout": "tiff"},
        {"workers": -2},
    ],
)
def test_config_validation(bad: dict) -> None:  # type: ignore[type-arg]
    with pytest.raises(ValueError):
        SynthConfig(**bad)


def test_config_round_trip() -> None:
    cfg = SynthConfig(captures=7, seed=3, layout="paired")
    assert SynthConfig.from_dict(cfg.to_dict()) == cfg
    with pytest.raises(ValueError, match="unknown"):
        SynthConfig.from_dict({"captures": 1, "colour": "red"})


def test_importing_the_package_stays_light() -> None:
    import subprocess
    import sys

    code = (
        "import sys, sedift_data.synth; "
        "print(sorted(m for m in ('cv2', 'pandas', 'h5py', 'torch', 'tqdm') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
