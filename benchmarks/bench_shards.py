"""Shard compression benchmark: write speed, random-read speed, size, byte-reproducibility.

Run by hand (never from the test suite)::

    .venv/bin/python benchmarks/bench_shards.py            # 32 samples of 480x640 per option
    .venv/bin/python benchmarks/bench_shards.py --n 64 --repeat 5 --only lzf "gzip 1"

For each filter option it writes one shard of N realistic 480x640 samples through the real
``ShardWriter`` (meta table and fsync included), reads N samples in random order through the
real reader (a fresh ``open_shards``, after one warm-up pass), and writes the same shard again
in two fresh processes to see whether the bytes repeat (a resumed build, whose shards come
from other worker processes, reproduces the checksums of an uninterrupted one only when they
do). Prints a Markdown table: wall-clock speeds (best of ``--repeat``) and the CPU time of the
benchmarking process per sample, which other jobs on a shared machine disturb much less.

The samples imitate build-dataset output: RGB with smooth texture, edges and sensor noise;
thermal resampled from a 120x160 sensor image (bilinear, so the floats are interpolated, as after
registration) plus 0.05 K noise; raw counts derived from it; a valid mask with a border band.
"""

from __future__ import annotations

import argparse
import datetime as dt
import hashlib
import os
import pathlib
import subprocess
import sys
import tempfile
import time
from typing import Any

import numpy as np

# the codecs of ``--compression`` (sedift_data.shards.codecs; zstd and lz4 need hdf5plugin),
# then hand-made filter sets for comparison
CODECS = {"gzip": "gzip", "zstd": "zstd", "lz4": "lz4", "none": "none"}

OPTIONS: dict[str, str | dict[str, dict[str, Any]]] = {
    **CODECS,
    "none": {k: {} for k in ("rgb", "thermal", "raw", "valid")},
    "lzf": {k: {"compression": "lzf"} for k in ("rgb", "thermal", "raw", "valid")},
    "lzf + shuffle(raw)": {
        "rgb": {"compression": "lzf"},
        "thermal": {"compression": "lzf"},
        "raw": {"compression": "lzf", "shuffle": True},
        "valid": {"compression": "lzf"},
    },
    "gzip 1": {k: {"compression": "gzip", "compression_opts": 1}
               for k in ("rgb", "thermal", "raw", "valid")},
    "gzip 1 + shuffle(raw)": {
        "rgb": {"compression": "gzip", "compression_opts": 1},
        "thermal": {"compression": "gzip", "compression_opts": 1},
        "raw": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
        "valid": {"compression": "gzip", "compression_opts": 1},
    },
    "gzip 1 + shuffle(raw, thermal)": {
        "rgb": {"compression": "gzip", "compression_opts": 1},
        "thermal": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
        "raw": {"compression": "gzip", "compression_opts": 1, "shuffle": True},
        "valid": {"compression": "gzip", "compression_opts": 1},
    },
    "gzip 4 + shuffle(raw)": {
        "rgb": {"compression": "gzip", "compression_opts": 4},
        "thermal": {"compression": "gzip", "compression_opts": 4},
        "raw": {"compression": "gzip", "compression_opts": 4, "shuffle": True},
        "valid": {"compression": "gzip", "compression_opts": 4},
    },
}


def realistic_sample(rng: np.random.Generator, index: int, h: int = 480, w: int = 640) -> dict:
    """One sample shaped like build-dataset output (see the module docstring)."""
    import cv2

    from sedift_data.testing import make_sample

    low = rng.random((h // 16, w // 16)).astype(np.float32)
    texture = cv2.resize(low, (w, h), interpolation=cv2.INTER_CUBIC)
    mid = cv2.resize(rng.random((h // 4, w // 4)).astype(np.float32), (w, h),
                     interpolation=cv2.INTER_LINEAR)
    gray = np.clip(0.6 * texture + 0.25 * mid, 0, 1)
    edges = (np.add.outer(np.arange(h) // 60, np.arange(w) // 80) % 2) * 0.15
    tint = rng.uniform(0.6, 1.0, 3)
    rgb = 255 * np.clip((gray + edges)[..., None] * tint, 0, 1) + rng.normal(0, 3, (h, w, 3))
    rgb = np.clip(rgb, 0, 255).astype(np.uint8)

    sensor = 15 + 12 * cv2.resize(gray, (160, 120), interpolation=cv2.INTER_AREA)
    sensor = sensor + rng.normal(0, 0.05, sensor.shape)
    thermal = cv2.resize(sensor.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    valid = np.ones((h, w), bool)
    valid[:, :24] = False
    valid[-12:, :] = False
    thermal = np.where(valid, thermal, np.nan).astype(np.float32)
    raw = np.where(valid, np.round(8000 + 120 * np.nan_to_num(thermal)), 0).astype(np.uint16)

    tiny = make_sample(0, index=index, size_hw=(8, 8))
    meta = dict(tiny["meta"], image_id=f"bench-{index:05d}",
                sha256=hashlib.sha256(f"bench-{index}".encode()).hexdigest(),
                time_utc=dt.datetime(2024, 6, 1, tzinfo=dt.UTC) + dt.timedelta(minutes=index),
                thermal_min_c=float(np.nanmin(thermal)), thermal_max_c=float(np.nanmax(thermal)))
    return {
        "rgb": rgb, "thermal": thermal, "raw": raw, "valid": valid,
        "weather": tiny["weather"], "weather_interpolated": tiny["weather_interpolated"],
        "meta": meta,
    }


def _write(
    path: pathlib.Path, samples: list[dict], option: str | dict
) -> tuple[float, float]:
    """Write one shard with a codec name or filter dicts; return (wall s, CPU s of this process)."""
    from sedift_data.shards.writer import ShardWriter
    from sedift_data.testing import tiny_rig_dict

    kwargs: dict[str, Any] = {"codec": option} if isinstance(option, str) else {
        "compression": option
    }
    start, cpu = time.perf_counter(), time.process_time()
    with ShardWriter(path, rig_json=tiny_rig_dict((480, 640)), split="train", category="urban",
                     height=480, width=640, **kwargs) as writer:
        for sample in samples:
            writer.add(**sample)
    return time.perf_counter() - start, time.process_time() - cpu


def _read(path: pathlib.Path, n: int, rng: np.random.Generator) -> tuple[float, float]:
    """Read every sample in random order; return (wall seconds, CPU seconds)."""
    from sedift_data.shards.dataset import open_shards

    order = rng.permutation(n)
    start, cpu = time.perf_counter(), time.process_time()
    ds = open_shards([path])
    total = 0
    for i in order:
        total += ds[int(i)].raw.size
    ds.close()
    return time.perf_counter() - start, time.process_time() - cpu


def _filters(option: str | dict) -> str | dict:
    """The write filters of an :data:`OPTIONS` entry (its per-dataset dict with the small
    weather datasets left at the default)."""
    if isinstance(option, str):
        return option
    return {**option, "weather": {}, "weather_interpolated": {}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=32, help="samples per shard (default 32)")
    parser.add_argument("--keep", type=pathlib.Path, help="write the shards here (kept)")
    parser.add_argument("--repeat", type=int, default=3,
                        help="time each write and read this many times, report the best")
    parser.add_argument("--only", nargs="*",
                        help="option names to run (default all; the codecs: gzip zstd lz4 none)")
    parser.add_argument("--rewrite", nargs=2, metavar=("OPTION", "PATH"),
                        help=argparse.SUPPRESS)  # internal: the fresh-process write
    args = parser.parse_args()

    rng = np.random.default_rng(0)
    samples = [realistic_sample(rng, i) for i in range(args.n)]
    if args.rewrite:
        name, path = args.rewrite
        filters = _filters(OPTIONS[name])
        # give this process another history first, as a build worker has: here, a small
        # indexed PyTables table and another shard (they leave other data on the C stack,
        # where liblzf keeps its uninitialised hash table)
        with tempfile.TemporaryDirectory() as scratch:
            import pandas as pd

            from sedift_data.testing import write_tiny_shard

            frame = pd.DataFrame({"x": np.arange(50.0), "s": ["a"] * 50})
            frame.to_hdf(pathlib.Path(scratch) / "t.h5", key="t", format="table")
            write_tiny_shard(pathlib.Path(scratch) / "urban-00000.h5", n=3, size_hw=(96, 128),
                             seed=len(path))
        _write(pathlib.Path(path), samples, filters)
        return
    print(f"{args.n} samples of 480x640 per shard; one image per chunk; single process; "
          f"best of {args.repeat}; {os.cpu_count()} CPUs, load average "
          f"{os.getloadavg()[0]:.1f}\n")
    print("| compression | MB/sample | write samples/s | write CPU ms/sample "
          "| random read samples/s | read CPU ms/sample | same bytes in fresh processes |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or pathlib.Path(tmp)
        for name, option in OPTIONS.items():
            if args.only and name not in args.only:
                continue
            filters = _filters(option)
            slug = name.replace(" ", "").replace("+", "_").replace("(", "_").replace(")", "")
            slug = slug.replace(",", "_")
            first = root / slug / "a" / "urban-00000.h5"
            second = root / slug / "b" / "urban-00000.h5"
            # best of --repeat: on a shared machine the minimum is the least disturbed run
            writes = [_write(first, samples, filters) for _ in range(args.repeat)]
            _read(first, args.n, np.random.default_rng(1))  # warm the page cache
            reads = [_read(first, args.n, np.random.default_rng(2 + k))
                     for k in range(args.repeat)]
            t_write, c_write = min(w for w, _ in writes), min(c for _, c in writes)
            t_read, c_read = min(r for r, _ in reads), min(c for _, c in reads)
            same = True
            for _ in range(2):
                subprocess.run([sys.executable, __file__, "--n", str(args.n), "--rewrite",
                                name, str(second)], check=True)
                same &= first.read_bytes() == second.read_bytes()
            mb = first.stat().st_size / 1e6 / args.n
            chosen = " (default)" if filters == "gzip" else ""
            print(f"| {name}{chosen} | {mb:.2f} | {args.n / t_write:.0f} | "
                  f"{1000 * c_write / args.n:.1f} | {args.n / t_read:.0f} | "
                  f"{1000 * c_read / args.n:.1f} | {'yes' if same else 'NO'} |", flush=True)


if __name__ == "__main__":
    main()
