"""Our SURF beside OpenCV's SIFT on the same 640x480 images (run by hand; prints a table).

    .venv/bin/python benchmarks/bench_surf.py [--repeats 5] [--images 8]

Images: the 640x480 visible and thermal images of ``../shared/samples/aligned/msrs`` (others
resized to 640x480 with INTER_AREA), or, without the samples, synthetic textured scenes. Each
detector runs ``detectAndCompute`` on every image with its defaults (SURF: Hessian threshold
100, 4 octaves, 64 values; SIFT: OpenCV's defaults), and ``--keep`` also the evaluation's case
(the 100 strongest, as ``detect_features`` keeps them). Figures: CPU milliseconds per image
(``time.process_time``, the median over repeats, detectors interleaved; robust on a shared
machine), wall milliseconds, keypoints per image and keypoints per CPU second, and the SURF /
SIFT time ratio (the issue's aim: at most 2). OpenCV runs on one thread, as numpy does.
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
SAMPLES = ROOT.parent / "shared" / "samples" / "aligned"


def _images(n: int) -> tuple[list[np.ndarray], str]:
    import cv2

    paths = (
        sorted((SAMPLES / "msrs" / "vi").glob("*.png"))
        + sorted((SAMPLES / "msrs" / "ir").glob("*.png"))
        + sorted((SAMPLES / "vifb" / "input" / "VI").glob("*.jpg"))
    )
    images = []
    for p in paths:
        img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
        if img is None or img.std() < 5:  # skip unreadable or blank files
            continue
        if img.shape != (480, 640):
            img = cv2.resize(img, (640, 480), interpolation=cv2.INTER_AREA)
        images.append(img)
        if len(images) == n:
            return images, f"{len(images)} sample images from {SAMPLES}"
    if images:
        return images, f"{len(images)} sample images from {SAMPLES}"
    rng = np.random.default_rng(0)
    for _ in range(n):
        img = np.full((480, 640), 128, np.uint8)
        for _ in range(300):
            x, y, r = (int(v) for v in rng.integers((0, 0, 3), (640, 480, 30)))
            cv2.circle(img, (x, y), r, int(rng.integers(0, 256)), -1)
        images.append(cv2.GaussianBlur(img, (0, 0), 1.0))
    return images, f"{n} synthetic 640x480 scenes (no samples at {SAMPLES})"


def _run(
    cases: dict[str, Callable[[np.ndarray], int]], images: list[np.ndarray], repeats: int
) -> dict[str, dict[str, float]]:
    """Per case: median CPU and wall ms per image and keypoints per image."""
    for fn in cases.values():
        fn(images[0])  # warm-up
    cpu: dict[str, list[float]] = {k: [] for k in cases}
    wall: dict[str, list[float]] = {k: [] for k in cases}
    count: dict[str, list[int]] = {k: [] for k in cases}
    for _ in range(repeats):
        for name, fn in cases.items():
            c0, w0 = time.process_time(), time.perf_counter()
            n = sum(fn(img) for img in images)
            cpu[name].append((time.process_time() - c0) / len(images))
            wall[name].append((time.perf_counter() - w0) / len(images))
            count[name].append(n)
    return {
        k: {
            "cpu_ms": 1000 * statistics.median(cpu[k]),
            "wall_ms": 1000 * statistics.median(wall[k]),
            "keypoints": count[k][0] / len(images),
        }
        for k in cases
    }


def main() -> None:
    import cv2

    from sedift_model.evaluate.matching import detect_features
    from sedift_model.surf import Surf

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--images", type=int, default=8)
    ap.add_argument(
        "--keep",
        action="store_true",
        help="also time the evaluation's case: the 100 strongest, described",
    )
    args = ap.parse_args()
    cv2.setNumThreads(1)
    images, source = _images(args.images)
    sift = cv2.SIFT_create()  # type: ignore[attr-defined]  # missing from the cv2 stubs
    surf = Surf()

    def run_sift(img: np.ndarray) -> int:
        kps, _ = sift.detectAndCompute(img, None)
        return len(kps)

    def run_surf(img: np.ndarray) -> int:
        kps, _ = surf.detectAndCompute(img)
        return len(kps)

    cases: dict[str, Callable[[np.ndarray], int]] = {
        "SIFT (OpenCV)": run_sift,
        "SURF (sedift)": run_surf,
    }
    if args.keep:

        def keep(feature: Any) -> Callable[[np.ndarray], int]:
            return lambda img: len(
                detect_features(img, feature, n_keypoints=100, surf_impl="sedift").xy
            )

        cases["SIFT, 100 kept"] = keep("sift")
        cases["SURF, 100 kept"] = keep("surf")
    res = _run(cases, images, args.repeats)
    print(f"{source}, {args.repeats} repeats, OpenCV {cv2.__version__} on 1 thread")
    print("| detector | CPU ms / image | wall ms / image | keypoints / image | keypoints / CPU s |")
    print("|---|---|---|---|---|")
    for name, r in res.items():
        print(
            f"| {name} | {r['cpu_ms']:.1f} | {r['wall_ms']:.1f} | {r['keypoints']:.0f} | "
            f"{1000 * r['keypoints'] / r['cpu_ms']:.0f} |"
        )
    ratio = res["SURF (sedift)"]["cpu_ms"] / res["SIFT (OpenCV)"]["cpu_ms"]
    print(f"\nSURF / SIFT CPU time per image: {ratio:.2f} (aim: <= 2)")
    if args.keep:
        keep_ratio = res["SURF, 100 kept"]["cpu_ms"] / res["SIFT, 100 kept"]["cpu_ms"]
        print(f"SURF / SIFT with the 100 strongest kept: {keep_ratio:.2f}")


if __name__ == "__main__":
    main()
