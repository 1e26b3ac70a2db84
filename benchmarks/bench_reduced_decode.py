"""Reduced visible decode (``IMREAD_REDUCED_COLOR_2``): its error and its cost, per capture.

Run by hand (never from the test suite)::

    .venv/bin/python benchmarks/bench_reduced_decode.py            # 12 synthetic captures
    .venv/bin/python benchmarks/bench_reduced_decode.py --captures 24

A FLIR One Pro visible image is 1080x1440 and the output grid 480x640: a JPEG decoded at half
size (540x720, the DCT scaled in the decoder) still covers the grid, and the area resize then
has 2.3x fewer pixels to average. For every capture (synthetic FLIR One Pro session, plus the
real ``flir_one_example.jpg`` of ../shared/samples when present) this registers the capture
twice, once from the full decode and once from the reduced one, and reports:

* the stored RGB's PSNR (dB) and largest absolute difference (grey levels) of reduced vs full;
* registration: whether ``thermal``, ``raw`` and ``valid`` are identical (they depend only on
  the geometry, which the pixel-centre scaling keeps);
* matching: SIFT keypoints of the full-decode RGB found again within 1 px in the reduced one
  (repeatability), and the share of mutual nearest-neighbour descriptor matches that land
  within 1 px;
* CPU ms per capture of decode + register, full vs reduced.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import time
from pathlib import Path

import cv2
import numpy as np


def _psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return float("inf") if mse == 0 else 10.0 * np.log10(255.0**2 / mse)


def _sift_stats(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    sift = cv2.SIFT_create(nfeatures=1000)  # type: ignore[attr-defined]  # not in the stubs
    ga, gb = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY), cv2.cvtColor(b, cv2.COLOR_RGB2GRAY)
    ka, da = sift.detectAndCompute(ga, None)
    kb, db = sift.detectAndCompute(gb, None)
    if not ka or not kb:
        return float("nan"), float("nan")
    pa = np.array([k.pt for k in ka])
    pb = np.array([k.pt for k in kb])
    dist = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
    repeat = float(np.mean(dist.min(axis=1) <= 1.0))
    matches = cv2.BFMatcher(cv2.NORM_L2, crossCheck=True).match(da, db)
    good = [m for m in matches if dist[m.queryIdx, m.trainIdx] <= 1.0]
    return repeat, len(good) / max(len(matches), 1)


def _reencoded(rgb: np.ndarray, quality: int = 95) -> np.ndarray:
    """The image after one more JPEG round trip: a baseline for how fragile SIFT is."""
    _ok, buf = cv2.imencode(".jpg", rgb[..., ::-1], [cv2.IMWRITE_JPEG_QUALITY, quality])
    decoded = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if decoded is None:
        raise RuntimeError("OpenCV could not decode the JPEG it had just encoded")
    return decoded[..., ::-1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--captures", type=int, default=12)
    parser.add_argument("--out", default="bench-out/reduced")
    args = parser.parse_args(argv)

    from sedift_data.capture import find_captures, read_capture
    from sedift_data.registration import Registrar
    from sedift_data.rig import Rig, read_rig
    from sedift_data.synth import SynthConfig, synth_session

    root = Path(args.out)
    session = root / "session"
    if not (session / "truth.json").is_file() or len(
        find_captures(session / "captures")
    ) != args.captures:
        shutil.rmtree(root, ignore_errors=True)
        root.mkdir(parents=True)
        synth_session(session, SynthConfig(captures=args.captures, boards=0, seed=0),
                      progress=False)
    rig = Rig.from_dict(json.loads((session / "truth.json").read_text())["rig"])
    files = [(c.path, rig) for c in find_captures(session / "captures")]
    real = Path(__file__).resolve().parents[1].parent / "shared/samples/flir/flir_one_example.jpg"
    if real.is_file():
        files.append((real, read_rig("flir-one-pro")))

    rows = []
    cpu_full: list[float] = []
    cpu_red: list[float] = []
    for path, r in files:
        registrar = Registrar(r)
        head = read_capture(path, decode_visible=False)
        grid_wh = (640, 480)
        red_cap = read_capture(path, visible_min_size_wh=grid_wh)
        full_cap = read_capture(path)
        if red_cap.visible_size_wh == full_cap.visible_size_wh:
            print(f"{Path(path).name}: visible {full_cap.visible_size_wh} is too small to halve "
                  "for the 640x480 grid: decoded at full size")
            continue
        for min_wh, bucket in ((None, cpu_full), (grid_wh, cpu_red)):
            # warm the maps of this size, then time
            registrar.register(read_capture(path, visible_min_size_wh=min_wh))
            c0 = time.process_time()
            for _ in range(3):
                registrar.register(read_capture(path, visible_min_size_wh=min_wh))
            bucket.append((time.process_time() - c0) / 3)
        del head
        full, red = registrar.register(full_cap), registrar.register(red_cap)
        diff = red.rgb.astype(int) - full.rgb.astype(int)
        same = all(
            np.array_equal(getattr(full, n), getattr(red, n), equal_nan=(n == "thermal"))
            for n in ("thermal", "raw", "valid")
        )
        repeat, match = _sift_stats(full.rgb, red.rgb)
        base_repeat, base_match = _sift_stats(full.rgb, _reencoded(full.rgb))
        rows.append((Path(path).name, _psnr(full.rgb, red.rgb), int(np.abs(diff).max()),
                     float(np.mean(np.abs(diff))), float(np.mean(diff)), same, repeat, match,
                     base_repeat, base_match))

    print(f"# reduced visible decode, {len(rows)} captures, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f}\n")
    print("| capture | PSNR dB | max / mean abs diff | mean diff | thermal, raw, valid "
          "identical | SIFT repeatability (1 px) | SIFT matches within 1 px | baseline: one "
          "JPEG q95 round trip (repeatability, matches) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, psnr, mx, mean, bias, same, rep, match, brep, bmatch in rows:
        print(f"| {name} | {psnr:.1f} | {mx} / {mean:.2f} | {bias:+.2f} | {same} | {rep:.3f} "
              f"| {match:.3f} | {brep:.3f}, {bmatch:.3f} |")
    psnrs = [r[1] for r in rows]
    print(f"\nPSNR min {min(psnrs):.1f} dB, median {statistics.median(psnrs):.1f} dB")
    print(f"decode + register CPU ms per capture: full {1000 * statistics.median(cpu_full):.1f}, "
          f"reduced {1000 * statistics.median(cpu_red):.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
