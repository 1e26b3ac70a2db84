"""build_dataset on tiny sessions: layout, meta, splits, rejects, labels, weather requests."""

from __future__ import annotations

import datetime as dt
import io
import os
import shutil
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_build_fixtures import (
    OUT_HW,
    PARAMS,
    START,
    TinySession,
    manifest_checksums,
    write_tiny_flir_session,
    write_tiny_paired_session,
    write_weather_csv,
)

from sedift_data.assemble.discover import discover_captures, read_labels
from sedift_data.assemble.pipeline import BuildConfig, build_dataset
from sedift_data.assemble.rejects import read_rejects
from sedift_data.assemble.splits import assign_split
from sedift_data.capture import Position
from sedift_data.errors import DatasetError
from sedift_data.flir import write_flir_jpeg
from sedift_data.shards.dataset import open_dataset


def _config(s: TinySession, out: Path, **kw: object) -> BuildConfig:
    opts: dict[str, object] = {
        "capture_dirs": (str(s.captures),),
        "rig": str(s.rig),
        "out": str(out),
        "weather": f"csv:{s.weather_csv}",
        "store": str(s.root / "weather.sqlite"),
        "shard_size": 2,
        "workers": 1,
        "out_hw": OUT_HW,
    }
    opts.update(kw)
    return BuildConfig(**opts)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def flir_session(tmp_path_factory: pytest.TempPathFactory) -> TinySession:
    return write_tiny_flir_session(tmp_path_factory.mktemp("flir"))


@pytest.fixture(scope="module")
def built(flir_session: TinySession) -> Path:
    out = flir_session.root / "data"
    build_dataset(_config(flir_session, out))
    return out


def test_layout_manifest_and_meta(flir_session: TinySession, built: Path) -> None:
    shards = sorted(p.relative_to(built).as_posix() for p in built.glob("*/*.h5"))
    assert shards and all(
        p.split("/")[0] in ("train", "val", "test")
        and p.split("/")[1].rsplit("-", 1)[0] in ("urban", "nature", "object")
        and p.endswith(".h5")
        for p in shards
    )
    assert list(built.rglob("*.tmp")) == []
    assert sorted(manifest_checksums(built)) == shards
    assert sum(n for n, _ in manifest_checksums(built).values()) == flir_session.n
    assert read_rejects(built / "rejects.csv") == []

    ds = open_dataset(built)
    meta = ds.meta
    assert len(ds) == flir_session.n
    assert meta["sha256"].is_unique
    # categories from the folders, splits from the content hash
    for row in meta.itertuples():
        assert row.source.split("/")[1] == row.category
        assert row.split == assign_split(row.sha256)
        assert row.image_id == row.sha256[:16]
    # shard rows ordered by sha256 within a split/category
    for _, group in meta.groupby(["split", "category"]):
        assert list(group["sha256"]) == sorted(group["sha256"])
    # each shard's meta table is readable by plain pandas
    first = pd.read_hdf(built / shards[0], "meta")
    assert {"image_id", "time_utc", "lat", "lon", "parallax_bound_px"} <= set(first.columns)
    sample = ds[0]
    assert sample.rgb.shape == (*OUT_HW, 3) and sample.thermal.shape == OUT_HW
    assert sample.weather.shape == (72,)
    assert np.isfinite(sample.thermal[sample.valid]).all()
    assert np.isnan(sample.thermal[~sample.valid]).all()


def test_time_position_and_weather_come_from_the_capture(built: Path) -> None:
    meta = open_dataset(built).meta
    # the fixtures wrote capture k at START + 4 days + k hours, at 52.37 + 0.001 i, 9.73
    times = sorted(meta["time_utc"])
    expected = [pd.Timestamp(START + dt.timedelta(days=4, hours=k)) for k in range(len(times))]
    assert times == expected
    assert np.allclose(sorted(set(np.round(meta["lon"], 6))), [9.73])
    assert (meta["time_source"] == "flir-camerainfo").all()
    assert (meta["weather_provider"] == "csv").all()
    ds = open_dataset(built)
    for i in range(len(ds)):
        s = ds[i]
        hours = [
            (pd.Timestamp(s.meta["time_utc"]).floor("h") - pd.Timedelta(hours=72 - k))
            for k in range(72)
        ]
        # weather.csv holds 5 + 4 sin(2 pi i / 24) at START + i hours
        idx = np.array([(h - pd.Timestamp(START)) / pd.Timedelta(hours=1) for h in hours])
        assert np.allclose(s.weather, np.round(5 + 4 * np.sin(idx / 24 * 2 * np.pi), 2), atol=1e-4)


def test_rebuild_skips_every_shard_and_reproduces_the_checksums(
    flir_session: TinySession, built: Path
) -> None:
    before = manifest_checksums(built)
    summary = build_dataset(_config(flir_session, built, workers=2))
    assert summary.shards_built == 0 and summary.shards_skipped == len(before)
    assert manifest_checksums(built) == before


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_bars_reach_a_terminal_and_never_a_log(
    flir_session: TinySession, built: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """progress=None (the default): a log file gets no carriage-return redraws."""
    for err, drawn in ((io.StringIO(), False), (_Terminal(), True)):
        monkeypatch.setattr(sys, "stderr", err)
        build_dataset(_config(flir_session, built))  # a rebuild: the scan bar, no shard
        assert ("\r" in err.getvalue()) == drawn and ("scan" in err.getvalue()) == drawn


def test_a_fresh_build_elsewhere_gives_the_same_bytes(
    flir_session: TinySession, built: Path, tmp_path: Path
) -> None:
    time.sleep(1.1)  # another second: any timestamp in the files would change their bytes
    summary = build_dataset(_config(flir_session, tmp_path / "again", workers=2))
    assert summary.shards_built == len(manifest_checksums(built))
    assert manifest_checksums(tmp_path / "again") == manifest_checksums(built)


def test_a_damaged_shard_is_rebuilt(flir_session: TinySession, tmp_path: Path) -> None:
    out = tmp_path / "data"
    build_dataset(_config(flir_session, out))
    before = manifest_checksums(out)
    victim = out / sorted(before)[0]
    data = bytearray(victim.read_bytes())
    data[len(data) // 2] ^= 0xFF
    victim.write_bytes(bytes(data))
    summary = build_dataset(_config(flir_session, out))
    assert summary.shards_built == 1
    assert manifest_checksums(out) == before


def test_adding_captures_never_moves_assigned_ones(tmp_path: Path) -> None:
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=2, seed=3)
    build_dataset(_config(s, tmp_path / "a"))
    before = open_dataset(tmp_path / "a").meta.set_index("sha256")["split"]
    more = write_tiny_flir_session(tmp_path / "more", n_per_category=3, seed=4)
    for p in more.captures.rglob("*.jpg"):
        target = s.captures / p.parent.name / f"new-{p.name}"
        shutil.copy(p, target)
    build_dataset(_config(s, tmp_path / "a"))
    after = open_dataset(tmp_path / "a").meta.set_index("sha256")["split"]
    assert len(after) == len(before) + 9
    assert (after.loc[before.index] == before).all()


def test_group_by_folder_keeps_a_folder_in_one_split(tmp_path: Path) -> None:
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=4, seed=5)
    build_dataset(_config(s, tmp_path / "d", group_by="folder", split=(0.34, 0.33, 0.33)))
    meta = open_dataset(tmp_path / "d").meta
    per_folder = meta.groupby("category")["split"].nunique()
    assert (per_folder == 1).all()
    for category, split in meta.groupby("category")["split"].first().items():
        assert split == assign_split(f"captures/{category}", (0.34, 0.33, 0.33))


def _write_capture(
    path: Path, *, when: dt.datetime | None, position: Position | None, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    visible = rng.integers(0, 255, size=(64, 48, 3), dtype=np.uint8)
    raw = rng.integers(9000, 11000, size=(32, 24)).astype(np.uint16)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_flir_jpeg(
        path,
        raw=raw,
        visible=visible,
        params=PARAMS,
        time_utc=when,
        tz_offset_min=0,
        position=position,
    )


def test_bad_captures_are_rejected_with_reasons_and_the_build_completes(tmp_path: Path) -> None:
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=2, seed=6)
    urban = s.captures / "urban"
    good = sorted(urban.glob("*.jpg"))[0]
    (urban / "random-bytes.jpg").write_bytes(os.urandom(3000))
    (urban / "truncated.jpg").write_bytes(good.read_bytes()[:1500])
    shutil.copy(good, urban / "zz-copy.jpg")
    site = Position(52.37, 9.73, 50.0)
    _write_capture(urban / "no-gps.jpg", when=START + dt.timedelta(days=5), position=None, seed=1)
    _write_capture(urban / "no-time.jpg", when=None, position=site, seed=2)
    _write_capture(
        s.captures / "misc" / "uncategorised.jpg",
        when=START + dt.timedelta(days=5),
        position=site,
        seed=3,
    )
    # the CSV covers START .. START + 8 days: a capture 9 days later lacks its history
    _write_capture(
        s.captures / "nature" / "late.jpg", when=START + dt.timedelta(days=9), position=site, seed=4
    )

    out = tmp_path / "data"
    summary = build_dataset(_config(s, out))
    rejects = {r.source.split("/", 1)[1]: r.reason for r in read_rejects(out / "rejects.csv")}
    assert rejects == {
        "urban/random-bytes.jpg": "unreadable",
        "urban/truncated.jpg": "unreadable",
        "urban/no-gps.jpg": "no-position",
        "urban/no-time.jpg": "no-time",
        "misc/uncategorised.jpg": "no-category",
        "nature/late.jpg": "weather-gap",
        # the first by source is kept, later ones with the same bytes are duplicates
        "urban/zz-copy.jpg": "duplicate",
    }
    assert all(r.detail for r in summary.rejects)
    assert summary.exit_status == 7 and summary.reject_counts["unreadable"] == 2
    assert summary.total == s.n  # every good capture is in
    rejected = next(r for r in summary.rejects if r.reason == "duplicate")
    assert rejected.detail == f"same sha256 as captures/{good.relative_to(s.captures).as_posix()}"
    # with a default position the GPS-less capture is accepted, marked as such
    summary = build_dataset(_config(s, out, default_position=(52.0, 9.0)))
    meta = open_dataset(out).meta
    row = meta[meta["source"].str.endswith("no-gps.jpg")].iloc[0]
    assert (row["lat"], row["lon"], row["position_source"]) == (52.0, 9.0, "default")
    assert summary.exit_status == 6


def test_weather_gap_inside_the_history_is_a_reject(tmp_path: Path) -> None:
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=1, seed=7)
    # a capture 7 days after START (history: hours 96..167) and a 10-hour hole at 100..109,
    # after the other captures' histories (which end by hour 98)
    late = s.captures / "nature" / "later.jpg"
    _write_capture(late, when=START + dt.timedelta(days=7), position=Position(52.37, 9.73), seed=11)
    write_weather_csv(s.weather_csv, START, 24 * 8, gap=(100, 110))
    summary = build_dataset(_config(s, tmp_path / "d"))
    assert [(r.source, r.reason) for r in summary.rejects] == [
        ("captures/nature/later.jpg", "weather-gap")
    ]
    assert summary.total == s.n


def test_labels_csv_overrides_folders_and_accepts_aliases(tmp_path: Path) -> None:
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=1, seed=8)
    (s.captures / "urban").rename(s.captures / "buildings")
    refs = discover_captures([s.captures])
    assert {r.category for r in refs} == {"urban", "nature", "object"}
    nature = next(r for r in refs if r.category == "nature")
    labels_csv = tmp_path / "labels.csv"
    labels_csv.write_text(f"file,category\n{nature.path.name},Objects\n")
    refs = discover_captures([s.captures], labels=read_labels(labels_csv))
    assert next(r for r in refs if r.path.name == nature.path.name).category == "object"
    bad = tmp_path / "bad.csv"
    bad.write_text("file,category\nx.jpg,forest\n")
    with pytest.raises(DatasetError, match=r"bad.csv: line 2: .*'forest'"):
        read_labels(bad)
    bad.write_text("image,label\nx.jpg,urban\n")
    with pytest.raises(DatasetError, match="needs a 'category' column"):
        read_labels(bad)


def test_paired_layout_at_native_orientation(tmp_path: Path) -> None:
    s = write_tiny_paired_session(tmp_path / "p", n=5)
    out = tmp_path / "data"
    summary = build_dataset(_config(s, out, workers=2))
    assert summary.total == 5 and not summary.rejects
    meta = open_dataset(out).meta
    assert set(meta["category"]) == {"nature"}
    assert (meta["rotation"] == "none").all()  # landscape storage: no rotation
    assert (meta["time_source"] == "csv").all()


def test_every_capture_rejected_is_a_clear_error(tmp_path: Path) -> None:
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=1, seed=9)
    write_weather_csv(s.weather_csv, START + dt.timedelta(days=30), 24)
    with pytest.raises(DatasetError, match="every one of the 3 captures was rejected"):
        build_dataset(_config(s, tmp_path / "d"))
    assert len(read_rejects(tmp_path / "d" / "rejects.csv")) == 3


def test_config_validation() -> None:
    base = {"capture_dirs": ("x",), "rig": "r", "out": "o"}
    with pytest.raises(ValueError, match="weather"):
        BuildConfig(**base, weather="meteostat")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="shard_size"):
        BuildConfig(**base, shard_size=0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="split"):
        BuildConfig(**base, split=(0.5, 0.5, 0.5))  # type: ignore[arg-type]
    cfg = BuildConfig(**base, weather="csv:w.csv", default_position=(1, 2))  # type: ignore[arg-type]
    assert BuildConfig.from_dict(cfg.to_dict()) == cfg


def test_one_weather_batch_then_a_rebuild_makes_no_request(tmp_path: Path) -> None:
    from _openmeteo_server import ArchiveState, archive_server

    s = write_tiny_flir_session(tmp_path / "s", n_per_category=2, seed=12)
    with archive_server(ArchiveState()) as server:
        cfg = _config(s, tmp_path / "d", weather="open-meteo", open_meteo_url=server.url)
        first = build_dataset(cfg)
        # six captures within a few hours at one site: one grid cell, one span, one request
        assert first.weather_requests == server.n_requests == 1
        assert first.total == s.n
        again = build_dataset(cfg)
        assert again.weather_requests == 0 and server.n_requests == 1
        assert again.shards_built == 0
        # a new output folder with the same store fetches nothing either
        other = build_dataset(
            _config(
                s, tmp_path / "d2", weather="open-meteo", open_meteo_url=server.url, offline=True
            )
        )
        assert other.weather_requests == 0 and server.n_requests == 1
    assert manifest_checksums(tmp_path / "d") == manifest_checksums(tmp_path / "d2")
    meta = open_dataset(tmp_path / "d").meta
    assert (meta["weather_provider"] == "open-meteo").all()


def test_rejects_found_while_building_survive_a_rerun(tmp_path: Path) -> None:
    """A capture without a visible image passes the scan and fails in the worker."""
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=1, seed=13)
    rng = np.random.default_rng(0)
    write_flir_jpeg(
        s.captures / "urban" / "thermal-only.jpg",
        raw=rng.integers(9000, 11000, size=(32, 24)).astype(np.uint16),
        visible=None,
        params=PARAMS,
        time_utc=START + dt.timedelta(days=4),
        tz_offset_min=0,
        position=Position(52.37, 9.73),
    )
    out = tmp_path / "d"
    first = build_dataset(_config(s, out))
    assert [(r.source, r.reason) for r in first.rejects] == [
        ("captures/urban/thermal-only.jpg", "registration")
    ]
    again = build_dataset(_config(s, out))
    assert again.shards_built == 0
    assert again.rejects == first.rejects
    assert read_rejects(out / "rejects.csv") == list(first.rejects)


def test_plane_depth_is_applied_and_recorded(
    flir_session: TinySession, built: Path, tmp_path: Path
) -> None:
    out = tmp_path / "plane"
    build_dataset(_config(flir_session, out, plane_depth_m=3.0, min_depth_m=2.0))
    plane = open_dataset(out).meta.set_index("sha256")
    infinite = open_dataset(built).meta.set_index("sha256")
    assert (plane["plane_depth_m"] == 3.0).all() and infinite["plane_depth_m"].isna().all()
    assert (plane["min_depth_m"] == 2.0).all()
    # fixture rig: t = 1 cm along x, no rotation; thermal fx = 0.8 * 24 px at 24 px wide.
    # Plane at 3 m, points from 2 m to infinity: worst error at infinity, f_out * t / 3 m
    f_out = 0.9 * 48 * (OUT_HW[0] / 48)  # rgb fx scaled to the stored grid (24 px wide)
    assert plane["parallax_bound_px"].iloc[0] == pytest.approx(f_out * 0.01 / 3.0, rel=1e-3)
    # the thermal images differ (the plane moves the sampling positions)
    a = open_dataset(out)
    b = open_dataset(built)
    row_a = int(np.flatnonzero(a.meta["sha256"] == infinite.index[0])[0])
    row_b = int(np.flatnonzero(b.meta["sha256"] == infinite.index[0])[0])
    assert not np.allclose(a[row_a].thermal, b[row_b].thermal, equal_nan=True)


def test_a_second_build_into_the_same_folder_is_refused(tmp_path: Path) -> None:
    fcntl = pytest.importorskip("fcntl")
    s = write_tiny_flir_session(tmp_path / "s", n_per_category=1, seed=14)
    out = tmp_path / "d"
    (out / ".build").mkdir(parents=True)
    with open(out / ".build" / "lock", "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)  # what a running build holds
        with pytest.raises(DatasetError, match="another build-dataset is writing this folder"):
            build_dataset(_config(s, out))
    assert build_dataset(_config(s, out)).total == s.n  # released: it runs


def test_paired_float_celsius_with_nan_pixels(tmp_path: Path) -> None:
    """A float-°C thermal TIFF with NaN pixels: those pixels are not valid, the build succeeds."""
    import cv2

    folder = tmp_path / "captures" / "object" / "bench"
    (folder / "rgb").mkdir(parents=True)
    (folder / "thermal").mkdir()
    rng = np.random.default_rng(2)
    rows = ["name,time_utc,lat,lon,alt_m"]
    for i in range(2):
        cv2.imwrite(
            str(folder / "rgb" / f"p{i}.png"), rng.integers(0, 255, (48, 64, 3), dtype=np.uint8)
        )
        temp = (18 + 4 * rng.random((24, 32))).astype(np.float32)
        temp[:6, :8] = np.nan  # the radiometric model had no answer there
        cv2.imwrite(str(folder / "thermal" / f"p{i}.tiff"), temp)
        rows.append(f"p{i},{START + dt.timedelta(days=4, hours=i):%Y-%m-%dT%H:%M:%SZ},52.4,9.7,50")
    (folder / "pairs.csv").write_text("\n".join(rows) + "\n")
    from test_build_fixtures import tiny_rig

    from sedift_data.rig import write_rig

    s = TinySession(
        root=tmp_path,
        captures=tmp_path / "captures",
        rig=write_rig(tiny_rig((64, 48), (32, 24)), tmp_path / "rig.json"),
        weather_csv=write_weather_csv(tmp_path / "w.csv", START, 24 * 8),
        n=2,
    )
    summary = build_dataset(_config(s, tmp_path / "d"))
    assert summary.total == 2 and not summary.rejects
    ds = open_dataset(tmp_path / "d")
    for i in range(len(ds)):
        sample = ds[i]
        assert 0.5 < sample.valid.mean() < 1.0  # the NaN corner is masked out
        assert np.isfinite(sample.thermal[sample.valid]).all()
        assert (sample.raw[~sample.valid] == 0).all()


def test_a_shard_published_before_its_state_file_is_kept(
    flir_session: TinySession, built: Path, tmp_path: Path
) -> None:
    """A kill between publishing a shard and recording it: the rerun verifies and keeps it."""
    out = tmp_path / "copy"
    shutil.copytree(built, out)
    before = manifest_checksums(out)
    state = sorted((out / ".build").rglob("*.json"))[0]
    recorded = state.read_text()
    state.unlink()
    summary = build_dataset(_config(flir_session, out))
    assert summary.shards_built == 0
    assert state.read_text() == recorded
    assert manifest_checksums(out) == before
