"""Milliseconds per file for reading FLIR radiometric JPEGs (run by hand; prints a table).

    .venv/bin/python benchmarks/bench_flir.py [--repeats 30]

Measures ``read_flir`` on a FLIR One Pro-sized file written by ``write_flir_jpeg`` (visible
1080x1440 JPEG, raw 480x640 PNG, temperatures in °C) and on the real samples in
``../shared/samples/flir`` when present, with the median over repeats, next to the floor of
perf-notes.md (about 9 ms for visible + raw + °C on this kind of machine) and the pieces of the
floor measured here in the same run.
"""

from __future__ import annotations

import argparse
import functools
import pathlib
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import UTC, datetime

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
SAMPLES = ROOT.parent / "shared" / "samples" / "flir"
FLOOR_MS = 9.0  # perf-notes.md: visible + raw + °C
PIECE = "  piece: "


def _medians_ms(cases: dict[str, Callable[[], object]], repeats: int) -> dict[str, float]:
    """Median ms per case, the cases interleaved in every repeat (fair on a noisy machine)."""
    for fn in cases.values():
        fn()  # warm-up
    times: dict[str, list[float]] = {name: [] for name in cases}
    for _ in range(repeats):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: 1000.0 * statistics.median(ts) for name, ts in times.items()}


def _one_pro_file(folder: pathlib.Path) -> pathlib.Path:
    import cv2

    from sedift_data.capture import PipInfo, Position
    from sedift_data.flir import write_flir_jpeg
    from sedift_data.radiometry import RadiometricParams, temp_c_to_raw

    rng = np.random.default_rng(0)
    params = RadiometricParams.nominal()
    yy, xx = np.mgrid[0:640, 0:480]
    temp = 18.0 + 12.0 * np.exp(-((xx - 240) ** 2 + (yy - 300) ** 2) / 8000.0) + yy / 80.0
    temp += rng.normal(0.0, 0.07, temp.shape)  # sensor noise (NETD ~ 70 mK)
    raw = temp_c_to_raw(temp, params, as_uint16=True)
    # a photo-like visible image: smooth gradients, edges and mild texture (not pure noise)
    vy, vx = np.mgrid[0:1440, 0:1080]
    vis = np.stack([(vx / 1080 * 200), (vy / 1440 * 180), np.full(vx.shape, 90.0)], axis=-1)
    vis[400:900, 300:800] = (200, 60, 40)
    vis += rng.normal(0.0, 6.0, vis.shape)
    vis = cv2.GaussianBlur(np.clip(vis, 0, 255).astype(np.uint8), (3, 3), 0)
    return write_flir_jpeg(
        folder / "one_pro.jpg",
        raw=raw,
        params=params,
        visible=vis,
        time_utc=datetime(2024, 6, 1, 12, 0, tzinfo=UTC),
        tz_offset_min=120,
        position=Position(52.52, 13.405, 40.0),
        pip=PipInfo(real2ir=1.65, offset_x=0, offset_y=0, x1=0, x2=479, y1=0, y2=639),
    )


def _decoded(buf: np.ndarray) -> np.ndarray:
    """``cv2.imdecode(buf, IMREAD_UNCHANGED)``; raises when OpenCV cannot decode it."""
    import cv2

    image = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    if image is None:
        raise RuntimeError("OpenCV could not decode the raw PNG")
    return image


def _cases(path: pathlib.Path) -> dict[str, Callable[[], object]]:
    """read_flir, and the floor's steps done with OpenCV/numpy directly on the same file."""
    import cv2

    from sedift_data.flir import _container as C
    from sedift_data.flir import read_flir
    from sedift_data.radiometry import raw_to_temp_c

    data = path.read_bytes()
    stream = C.parse_fff(C.join_chunks(C.scan_jpeg(data).flir_chunks))
    raw_rec, jpg_rec = stream.first(C.RAW_DATA), stream.first(C.EMBEDDED_IMAGE)
    if raw_rec is None or jpg_rec is None:
        raise SystemExit(f"{path}: no raw data or no embedded image record")
    png = np.frombuffer(stream.payload(raw_rec)[32:], np.uint8)
    jpg = np.frombuffer(stream.payload(jpg_rec)[32:], np.uint8)
    im = read_flir(path)
    return {
        "read_flir: visible + raw + °C": lambda: read_flir(path),
        "read_flir(decode_visible=False): raw + °C": lambda: read_flir(path, decode_visible=False),
        PIECE + "read + join APP1 chunks + FFF directory": lambda: C.parse_fff(
            C.join_chunks(C.scan_jpeg(path.read_bytes()).flir_chunks)
        ),
        PIECE + "cv2.imdecode embedded JPEG": lambda: cv2.imdecode(jpg, cv2.IMREAD_COLOR),
        PIECE + "cv2.imdecode raw PNG + byteswap": lambda: _decoded(png).byteswap(),
        PIECE + "raw -> °C (float32)": lambda: raw_to_temp_c(im.raw, im.params),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30, help="timed repeats per case (median)")
    args = ap.parse_args(argv)
    import cv2

    from sedift_data.flir import read_flir

    rows: list[tuple[str, str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        one_pro = _one_pro_file(pathlib.Path(tmp))
        label = f"synthetic FLIR One Pro ({one_pro.stat().st_size / 1000:.0f} kB)"
        medians = _medians_ms(_cases(one_pro), args.repeats)
        rows += [(label, case, ms) for case, ms in medians.items()]
        floor = sum(ms for case, ms in medians.items() if case.startswith(PIECE))
        rows.append((label, PIECE + "sum of the pieces (this run's floor)", floor))
        if SAMPLES.is_dir():
            paths = sorted(SAMPLES.glob("*.jpg"))
            medians = _medians_ms({p.name: functools.partial(read_flir, p) for p in paths},
                                  args.repeats)
            rows += [(name, "read_flir: visible + raw + °C", ms) for name, ms in medians.items()]

    width = max(len(r[0]) for r in rows)
    wcase = max(len(r[1]) for r in rows)
    print(
        f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} threads, numpy {np.__version__}, "
        f"median of {args.repeats}; perf-notes.md floor for visible + raw + °C: "
        f"~{FLOOR_MS:.0f} ms"
    )
    print(f"{'file'.ljust(width)}  {'case'.ljust(wcase)}  {'ms/file':>8}")
    for name, case, ms in rows:
        print(f"{name.ljust(width)}  {case.ljust(wcase)}  {ms:8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
