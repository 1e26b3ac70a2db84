"""``synth_session``: write a synthetic FLIR One Pro session with known truth.

Layout of ``OUT`` (``layout="flir"``)::

    OUT/truth.json                 the rig, site, board, every capture's truth (docs/synth.md)
    OUT/rig-truth.json             the true rig as a rig file (``--rig`` of build-dataset)
    OUT/weather.csv                time_utc,temp_c hourly (UTC, Z), 3 days before to the end
    OUT/boards/board_NNN.jpg       heated-chessboard views (FLIR radiometric JPEGs)
    OUT/captures/<category>/<category>_NNNN.jpg    urban, nature, object scene captures

``layout="paired"`` writes each of those folders as a paired layout instead
(``rgb/NAME.jpg`` 1080x1440, ``thermal/NAME.tiff`` 120x160 uint16 counts, ``pairs.csv``).

Every capture is a function of ``(seed, index)`` only, so the output does not depend on the
number of worker processes.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import multiprocessing
import os
import re
import shutil
import sys
import time
from collections.abc import Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, date, datetime, timedelta
from pathlib import Path
from typing import Any, Literal
from zoneinfo import ZoneInfo

import numpy as np

from sedift_data import __version__
from sedift_data.atomic import atomic_write_text
from sedift_data.errors import SynthOutputError
from sedift_data.progress import tqdm_disable
from sedift_data.rig import Rig, write_rig
from sedift_data.serde import from_mapping, to_jsonable
from sedift_data.synth import _worker
from sedift_data.synth._constants import BOARD_AIR_C, EMISSIVITY, PLANCK, RELATIVE_HUMIDITY
from sedift_data.synth._rig_truth import UPSAMPLE, make_true_rig
from sedift_data.synth._scene import BoardSpec
from sedift_data.synth._thermal import MATERIALS
from sedift_data.synth._weather import make_weather_series

__all__ = ["SynthConfig", "SynthResult", "synth_session"]

logger = logging.getLogger(__name__)

Layout = Literal["flir", "paired"]
CATEGORIES = ("urban", "nature", "object")
TRUTH_SCHEMA = 1
GENERATOR = "sedift-data synth"
MARKER = ".sedift-synth"  # written first, so an interrupted run can be replaced too
RIG_FILE = "rig-truth.json"  # the true rig as a rig file, for --rig
_OWNED = ("truth.json", RIG_FILE, "weather.csv", "boards", "captures")


@dataclass(frozen=True, kw_only=True)
class SynthConfig:
    """What ``synth_session`` renders.

    Attributes:
        captures: Number of scene captures (spread evenly over urban, nature, object).
        boards: Number of chessboard views.
        seed: Seed of everything (rig, scenes, weather, noise).
        start: First local day of the session.
        days: Number of days the captures are spread over (local 07:30-18:30).
        lat: Site latitude (degrees, signed).
        lon: Site longitude (degrees, signed, east positive).
        alt_m: Site altitude (m).
        layout: ``"flir"`` (radiometric JPEGs) or ``"paired"`` (rgb/ + thermal/ + pairs.csv).
        workers: Worker processes; 0 = one per CPU core (1 renders in this process).
        noise_k: Thermal sensor noise per native pixel (kelvin).
    """

    captures: int = 24
    boards: int = 15
    seed: int = 0
    start: date = date(2024, 3, 1)
    days: int = 7
    lat: float = 52.37
    lon: float = 9.73
    alt_m: float = 55.0
    layout: Layout = "flir"
    workers: int = 0
    noise_k: float = 0.07

    def __post_init__(self) -> None:
        if self.captures < 0 or self.boards < 0:
            raise ValueError(
                f"captures and boards must be >= 0, got {self.captures}, {self.boards}"
            )
        if self.captures + self.boards == 0:
            raise ValueError("nothing to render: captures and boards are both 0")
        if self.days < 1:
            raise ValueError(f"days must be >= 1, got {self.days}")
        if not (-90.0 <= self.lat <= 90.0 and -180.0 <= self.lon <= 180.0):
            raise ValueError(f"site {self.lat},{self.lon} is not a valid lat,lon")
        if self.layout not in ("flir", "paired"):
            raise ValueError(f"layout must be 'flir' or 'paired', got {self.layout!r}")
        if self.workers < 0:
            raise ValueError(f"workers must be >= 0 (0 = all cores), got {self.workers}")
        if not 0.0 <= self.noise_k <= 2.0:
            raise ValueError(f"noise_k must be in [0, 2] kelvin, got {self.noise_k}")
        if not isinstance(self.start, date):
            raise ValueError(f"start must be a date, got {self.start!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (``start`` as ISO date)."""
        return to_jsonable(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> SynthConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``."""
        return from_mapping(cls, data)


@dataclass(frozen=True, kw_only=True)
class SynthResult:
    """What ``synth_session`` wrote.

    Attributes:
        out_dir: The session folder.
        layout: ``"flir"`` or ``"paired"``.
        truth_path: ``OUT/truth.json``.
        weather_path: ``OUT/weather.csv``.
        files: Every capture file written (the thermal file for pairs), boards first.
        by_category: Number of scene captures per category.
        n_boards: Number of board views.
        first_utc: Earliest scene capture time (None without scene captures).
        last_utc: Latest scene capture time.
        depth_range_m: Smallest and largest scene depth over all captures.
        elapsed_s: Wall time.
    """

    out_dir: Path
    layout: Layout
    truth_path: Path
    weather_path: Path
    files: tuple[Path, ...]
    by_category: dict[str, int]
    n_boards: int
    first_utc: datetime | None
    last_utc: datetime | None
    depth_range_m: tuple[float, float] | None
    elapsed_s: float
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def n_captures(self) -> int:
        """Number of scene captures."""
        return sum(self.by_category.values())


def _is_session(out: Path) -> bool:
    """True when ``out`` holds a synthetic session (finished: truth.json; or begun: marker)."""
    if (out / MARKER).is_file():
        return True
    try:
        previous = json.loads((out / "truth.json").read_text(encoding="utf-8")).get("generator")
    except (OSError, ValueError, AttributeError):
        return False
    return bool(previous == GENERATOR)


def _prepare_out(out: Path) -> None:
    """Create ``out``; replace a previous (or interrupted) synthetic session there, refuse
    anything else; mark the folder as a session before writing into it."""
    if out.exists() and not out.is_dir():
        raise SynthOutputError("exists and is not a folder", path=out)
    if out.is_dir() and any(out.iterdir()):
        if not _is_session(out):
            raise SynthOutputError(
                "folder is not empty and holds no earlier synthetic session (truth.json); "
                "choose a new or empty folder",
                path=out,
            )
        logger.info("replacing the synthetic session in %s", out)
        for name in _OWNED:
            p = out / name
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text(f"{GENERATOR}: this folder is a synthetic session\n")


def _zone(lat: float, lon: float) -> str:
    import tzfpy  # lazy: keeps `import sedift_data...` cheap (CLI --help, workers)

    return str(tzfpy.get_tz(lon, lat) or "UTC")


def _plan(config: SynthConfig, tz_name: str) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Board and capture jobs (times, positions, categories), in time order."""
    zone = ZoneInfo(tz_name)
    rng = np.random.default_rng([config.seed & 0xFFFFFFFF, 11])
    cats = [CATEGORIES[i % 3] for i in range(config.captures)]
    cats = [cats[i] for i in rng.permutation(len(cats))]
    captures: list[dict[str, Any]] = []
    for cat in cats:
        day = int(rng.integers(config.days))
        seconds = int(rng.uniform(7.5, 18.5) * 3600)
        local = datetime.combine(config.start, datetime.min.time()) + timedelta(
            days=day, seconds=seconds
        )
        aware = local.replace(tzinfo=zone)
        captures.append(
            {
                "kind": "capture",
                "category": cat,
                "time_utc": aware.astimezone(UTC),
                "lat": float(np.clip(config.lat + rng.normal(0, 0.01), -90, 90)),
                "lon": float(config.lon + rng.normal(0, 0.015)),
                "alt_m": float(config.alt_m + rng.normal(0, 3.0)),
            }
        )
    captures.sort(key=lambda j: j["time_utc"])
    first_day = datetime.combine(config.start, datetime.min.time()).replace(tzinfo=zone)
    boards: list[dict[str, Any]] = []
    for i in range(config.boards):
        t = first_day + timedelta(hours=9, seconds=40 * i)
        boards.append(
            {
                "kind": "board",
                "category": "board",
                "time_utc": t.astimezone(UTC),
                "lat": config.lat,
                "lon": config.lon,
                "alt_m": config.alt_m,
            }
        )
    for k, job in enumerate(boards):
        job.update(index=k, name=f"board_{k:03d}")
    per_category: dict[str, int] = {}
    for k, job in enumerate(captures):
        n = per_category.get(job["category"], 0)
        per_category[job["category"]] = n + 1
        job.update(index=k, name=f"{job['category']}_{n:04d}")
    return boards, captures


def _weather_span(config: SynthConfig, captures: list[dict[str, Any]]) -> tuple[datetime, int]:
    """Series start (UTC hour) and length: 3 days before the first day to the end."""
    start = datetime.combine(config.start, datetime.min.time(), tzinfo=UTC)
    first = start - timedelta(hours=72)
    end = start + timedelta(days=config.days + 1)
    for job in captures:
        h0 = job["time_utc"].replace(minute=0, second=0, microsecond=0)
        first = min(first, h0 - timedelta(hours=72))
        end = max(end, h0 + timedelta(hours=2))
    return first, int((end - first).total_seconds() // 3600)


def synth_session(
    out_dir: str | os.PathLike[str], config: SynthConfig, *, progress: bool | None = None
) -> SynthResult:
    """Render and write a synthetic session (see the module docstring and docs/synth.md).

    Args:
        out_dir: The session folder; created, or an earlier synthetic session there replaced.
        config: What to render.
        progress: A tqdm progress bar on stderr: None = only when stderr is a terminal,
            True = always, False = never (:mod:`sedift_data.progress`).

    Returns:
        The :class:`SynthResult`.

    Raises:
        SynthOutputError: If ``out_dir`` is a file, or a non-empty folder that is not an
            earlier synthetic session.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    out = Path(out_dir)
    _prepare_out(out)
    tz_name = _zone(config.lat, config.lon)
    boards, captures = _plan(config, tz_name)
    w_start, w_hours = _weather_span(config, captures)
    weather = make_weather_series(
        start_utc=w_start, hours=w_hours, lat=config.lat, lon=config.lon, seed=config.seed
    )
    for job in captures:
        job["history_c"] = weather.history(job["time_utc"]).astype(float).tolist()
        job["clearness"] = weather.clearness_at(job["time_utc"])
    jobs = [_worker.job_dict(j, config, out, tz_name) for j in [*boards, *captures]]
    n_workers = config.workers or (os.cpu_count() or 1)
    n_workers = max(1, min(n_workers, len(jobs)))
    if n_workers > 1 and not _spawn_can_import_main():
        logger.warning(
            "the main module cannot be re-imported by worker processes "
            "(e.g. a script read from stdin); rendering in this process"
        )
        n_workers = 1
    records: list[dict[str, Any]] = []
    off = tqdm_disable(progress)
    with tqdm(total=len(jobs), desc="synth", unit="capture", disable=off) as bar:
        for rec in _run(jobs, n_workers):
            records.append(rec)
            bar.update(1)
    board_recs = [r for r in records if r["kind"] == "board"]
    cap_recs = [r for r in records if r["kind"] == "capture"]
    if config.layout == "paired":
        _write_pairs_csvs(out, records)
    atomic_write_text(out / "weather.csv", weather.to_csv_text())
    truth = _truth(config, tz_name, board_recs, cap_recs)
    _write_rig_file(out / RIG_FILE, truth["rig"])
    truth_path = out / "truth.json"
    atomic_write_text(truth_path, _compact_json(truth))
    by_cat = {c: sum(r["category"] == c for r in cap_recs) for c in CATEGORIES}
    depths = [d for r in cap_recs for d in r["depth_range_m"]]
    return SynthResult(
        out_dir=out,
        layout=config.layout,
        truth_path=truth_path,
        weather_path=out / "weather.csv",
        files=tuple(out / r["file"] for r in records),
        by_category=by_cat,
        n_boards=len(board_recs),
        first_utc=min((r["_time"] for r in cap_recs), default=None),
        last_utc=max((r["_time"] for r in cap_recs), default=None),
        depth_range_m=(min(depths), max(depths)) if depths else None,
        elapsed_s=time.perf_counter() - t0,
        extra={"workers": n_workers, "timezone": tz_name},
    )


def _run(jobs: list[dict[str, Any]], n_workers: int) -> Iterator[dict[str, Any]]:
    if n_workers == 1:
        for job in jobs:
            yield _worker.render_job(job)
        return
    # spawn: no fork of a process that may hold OpenCV/BLAS threads; each worker builds its
    # renderer (rays) once
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=n_workers, mp_context=ctx, initializer=_worker.init_worker
    ) as pool:
        yield from pool.map(_worker.render_job, jobs, chunksize=1)


def _write_rig_file(path: Path, rig: dict[str, Any]) -> None:
    write_rig(Rig.from_dict(rig), path)


def _compact_json(data: dict[str, Any]) -> str:
    """Indented JSON with every list of plain numbers on one line (points, K rows, ...)."""
    text = json.dumps(data, indent=1)
    number_list = re.compile(r"\[\s*(-?[0-9][-+0-9.eE]*(?:,\s*-?[0-9][-+0-9.eE]*)*)\s*\]")
    return (
        number_list.sub(
            lambda m: "[" + ", ".join(x.strip() for x in m.group(1).split(",")) + "]", text
        )
        + "\n"
    )


def _spawn_can_import_main() -> bool:
    """Spawned workers re-run ``__main__`` from its file; a pseudo-file (``<stdin>``) fails."""
    main_file = getattr(sys.modules.get("__main__"), "__file__", None)
    return main_file is None or os.path.exists(main_file)


def _write_pairs_csvs(out: Path, records: list[dict[str, Any]]) -> None:
    folders: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        folders.setdefault(r["folder"], []).append(r["pairs_row"])
    for folder, rows in folders.items():
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(out / folder / "pairs.csv", buf.getvalue())


def _truth(
    config: SynthConfig, tz_name: str, boards: list[dict[str, Any]], captures: list[dict[str, Any]]
) -> dict[str, Any]:
    import cv2

    rig = make_true_rig(config.seed)
    board = BoardSpec()
    rvec, _ = cv2.Rodrigues(rig.R)
    clean = [
        {
            k: v
            for k, v in r.items()
            if not k.startswith("_") and k not in ("folder", "pairs_row", "kind")
        }
        for r in captures
    ]
    clean_boards = [
        {
            k: v
            for k, v in r.items()
            if not k.startswith("_") and k not in ("folder", "pairs_row", "kind", "category")
        }
        for r in boards
    ]
    return {
        "generator": GENERATOR,
        "schema": TRUTH_SCHEMA,
        "sedift_version": __version__,
        "config": config.to_dict(),
        "layout": config.layout,
        "conventions": {
            "frames": "X_thermal = R @ X_rgb + t (metres); camera x right, y down, z forward",
            "pixels": "OpenCV pixel centres: integer xy = pixel centre, x = column",
            "orientation": "stored portrait (FLIR One Pro held upright)",
            "thermal_upsampling": (
                f"native sensor {rig.thermal_native.size_wh[0]}x{rig.thermal_native.size_wh[1]} "
                f"(W x H), stored {UPSAMPLE}x by bilinear resize with half-pixel centres: "
                f"x_stored = {UPSAMPLE} x_native + {(UPSAMPLE - 1) / 2}"
            ),
            "depth_m": "z in the rgb camera frame",
            "weather_window": "72 hourly values at h0-72h .. h0-1h, h0 = capture hour (UTC)",
        },
        "rig": _worker.rig_dict(rig, config.layout, board),
        "rig_native": _worker.rig_dict(rig, "paired", board),
        "rig_rotation_deg": float(np.degrees(np.linalg.norm(rvec))),
        "radiometry": {
            **PLANCK,
            "emissivity": EMISSIVITY,
            "relative_humidity": RELATIVE_HUMIDITY,
            "noise_k_per_native_pixel": config.noise_k,
            "psf_sigma_native_px": 0.5,
        },
        "site": {"lat": config.lat, "lon": config.lon, "alt_m": config.alt_m, "timezone": tz_name},
        "weather": {"file": "weather.csv", "columns": "time_utc,temp_c"},
        "materials": {
            k: {"tau_h": m.tau_h, "solar_k": m.solar_k, "offset_k": m.offset_k}
            for k, m in MATERIALS.items()
        },
        "board": {
            **board.to_dict(),
            "object_points_m": np.round(board.object_points(), 9).tolist(),
            "air_temp_c": BOARD_AIR_C,
        },
        "boards": clean_boards,
        "captures": clean,
    }
