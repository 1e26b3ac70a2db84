"""Tiny capture sessions for the build tests (no tests here; imported by test_build*.py).

A session is a few FLIR One Pro-style radiometric JPEGs (portrait, small sizes) under
``urban/``, ``nature/``, ``object/`` (or one paired-layout folder), a weather CSV covering them,
and a rig file with the geometry they were rendered with.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sedift_data.capture import Position
from sedift_data.flir import write_flir_jpeg
from sedift_data.radiometry import RadiometricParams, temp_c_to_raw
from sedift_data.rig import Camera, Rig, write_rig

PARAMS = RadiometricParams(
    planck_r1=17096.45,
    planck_r2=0.046,
    planck_b=1428.0,
    planck_f=1.0,
    planck_o=-341.0,
    emissivity=0.95,
    object_distance_m=5.0,
    reflected_temp_c=20.0,
    atmospheric_temp_c=20.0,
    relative_humidity=0.5,
)
START = dt.datetime(2024, 3, 4, 9, 0, tzinfo=dt.UTC)
SITE = (52.37, 9.73)
OUT_HW = (24, 32)


@dataclass(frozen=True)
class TinySession:
    root: Path
    captures: Path
    rig: Path
    weather_csv: Path
    n: int


def tiny_rig(rgb_wh: tuple[int, int], th_wh: tuple[int, int]) -> Rig:
    def cam(wh: tuple[int, int], f: float) -> Camera:
        w, h = wh
        return Camera(K=[[f, 0, (w - 1) / 2], [0, f, (h - 1) / 2], [0, 0, 1]], size_wh=wh)

    return Rig(
        rgb=cam(rgb_wh, 0.9 * rgb_wh[0]),
        thermal=cam(th_wh, 0.8 * th_wh[0]),
        t=np.array([0.01, 0.0, 0.0]),
        source="nominal",
    )


def _images(rng: np.random.Generator, rgb_wh: tuple[int, int], th_wh: tuple[int, int]):
    w, h = rgb_wh
    base = rng.integers(0, 255, size=(h // 4 + 1, w // 4 + 1, 3), dtype=np.uint8)
    visible = np.kron(base, np.ones((4, 4, 1), dtype=np.uint8))[:h, :w].copy()
    tw, th = th_wh
    temp = (15.0 + 10.0 * rng.random((th, tw))).astype(np.float32)
    raw = np.clip(np.rint(temp_c_to_raw(temp, PARAMS)), 0, 65535).astype(np.uint16)
    return visible, raw


def write_weather_csv(
    path: Path, start: dt.datetime, hours: int, *, gap: tuple[int, int] | None = None
) -> Path:
    lines = ["time_utc,temp_c"]
    for i in range(hours):
        t = start + dt.timedelta(hours=i)
        if gap is not None and gap[0] <= i < gap[1]:
            continue
        lines.append(f"{t:%Y-%m-%dT%H:%M:%SZ},{5 + 4 * np.sin(i / 24 * 2 * np.pi):.2f}")
    path.write_text("\n".join(lines) + "\n")
    return path


def write_tiny_flir_session(
    root: Path,
    *,
    n_per_category: int = 3,
    rgb_wh: tuple[int, int] = (48, 64),
    th_wh: tuple[int, int] = (24, 32),
    seed: int = 0,
) -> TinySession:
    """FLIR JPEGs (portrait) in urban/nature/object, one hour apart, with GPS and zone."""
    rng = np.random.default_rng(seed)
    captures = root / "captures"
    k = 0
    for category in ("urban", "nature", "object"):
        folder = captures / category
        folder.mkdir(parents=True, exist_ok=True)
        for i in range(n_per_category):
            visible, raw = _images(rng, rgb_wh, th_wh)
            write_flir_jpeg(
                folder / f"FLIR{k:04d}.jpg",
                raw=raw,
                visible=visible,
                params=PARAMS,
                time_utc=START + dt.timedelta(days=4, hours=k),
                tz_offset_min=60,
                position=Position(SITE[0] + 0.001 * i, SITE[1], 55.0),
            )
            k += 1
    rig_path = write_rig(tiny_rig(rgb_wh, th_wh), root / "rig.json")
    csv = write_weather_csv(root / "weather.csv", START, 24 * 8)
    return TinySession(root=root, captures=captures, rig=Path(rig_path), weather_csv=csv, n=k)


def write_tiny_paired_session(
    root: Path,
    *,
    n: int = 6,
    rgb_wh: tuple[int, int] = (64, 48),
    th_wh: tuple[int, int] = (32, 24),
    seed: int = 1,
) -> TinySession:
    """A paired-layout folder (landscape, 16-bit counts) under captures/nature/walk."""
    import cv2

    rng = np.random.default_rng(seed)
    folder = root / "captures" / "nature" / "walk"
    (folder / "rgb").mkdir(parents=True)
    (folder / "thermal").mkdir()
    fields = [
        "planck_r1",
        "planck_r2",
        "planck_b",
        "planck_f",
        "planck_o",
        "emissivity",
        "object_distance_m",
        "reflected_temp_c",
        "atmospheric_temp_c",
        "relative_humidity",
    ]
    rows = ["name,time_utc,lat,lon,alt_m," + ",".join(fields)]
    for i in range(n):
        visible, raw = _images(rng, rgb_wh, th_wh)
        name = f"pair{i:03d}"
        cv2.imwrite(str(folder / "rgb" / f"{name}.png"), visible[..., ::-1])
        cv2.imwrite(str(folder / "thermal" / f"{name}.png"), raw)
        when = START + dt.timedelta(days=4, hours=i)
        values = ",".join(str(getattr(PARAMS, f)) for f in fields)
        rows.append(f"{name},{when:%Y-%m-%dT%H:%M:%SZ},{SITE[0]},{SITE[1]},50,{values}")
    (folder / "pairs.csv").write_text("\n".join(rows) + "\n")
    rig_path = write_rig(tiny_rig(rgb_wh, th_wh), root / "rig.json")
    csv = write_weather_csv(root / "weather.csv", START, 24 * 8)
    return TinySession(
        root=root, captures=root / "captures", rig=Path(rig_path), weather_csv=csv, n=n
    )


def manifest_checksums(data: Path) -> dict[str, tuple[int, str]]:
    manifest = json.loads((data / "manifest.json").read_text())
    return {s["path"]: (s["count"], s["sha256"]) for s in manifest["shards"]}
