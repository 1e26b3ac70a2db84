"""build-dataset benchmark: CPU ms per capture by stage against the floor; 1 vs 2 workers;
the local pool vs a Dask LocalCluster.

Run by hand (never from the test suite)::

    .venv/bin/python benchmarks/bench_build.py                      # 24 captures, gzip
    .venv/bin/python benchmarks/bench_build.py --captures 48 --compression zstd
    .venv/bin/python benchmarks/bench_build.py --skip-builds        # the stages only

It renders a synthetic session (``synth_session``, full FLIR One Pro sizes: visible 1080x1440,
raw 480x640) once under ``bench-out/build/``, then measures, in this process, the CPU time per
capture of each stage of a build as the workers and the driver run them:

* **scan**: :func:`~sedift_data.assemble.tasks.scan_chunk` (metadata, sha256; no pixels);
* **read**: ``read_capture`` as the build reads it (visible JPEG at half size where the grid
  allows it, raw PNG, raw -> °C), beside the **decode floor**, ``read_capture`` at full size;
* **register**: ``Registrar.register`` (maps precomputed);
* **encode**: :func:`~sedift_data.shards.encode.encode_sample` with the chosen codec (checks,
  one NaN pass, compression: the codec's write cost);
* **store**: ``ShardWriter.add_encoded`` plus its share of ``close`` (the driver's part);

and then full ``build_dataset`` runs into fresh folders (1 and 2 local workers, and a Dask
``LocalCluster`` of 2), each with the CPU time of the build process and all its workers per
capture (wall time beside: the machine is shared, so CPU time is the steadier figure). The goal
of issue 17 is a build at most 1.3x the floor: decode floor + the codec's write cost.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

_In = TypeVar("_In")
_Out = TypeVar("_Out")


def _cpu_s() -> float:
    """CPU seconds of this process and of its reaped descendants (workers, nannies)."""
    me = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def _median_ms(values: list[float]) -> float:
    return 1000.0 * statistics.median(values)


def _stage(fn: Callable[[_In], _Out], items: Iterable[_In]) -> tuple[float, list[_Out]]:
    """(median CPU s per call, results)."""
    cpu: list[float] = []
    out: list[_Out] = []
    for item in items:
        c0 = time.process_time()
        out.append(fn(item))
        cpu.append(time.process_time() - c0)
    return statistics.median(cpu), out


def _payload(_: int) -> bytes:
    """A no-op task returning 1.3 MB, the size of a gzip-encoded 480x640 sample."""
    return bytes(1_300_000)


def executor_overhead(n: int = 200) -> None:
    """Driver CPU ms per no-op task returning 1.3 MB: the local pool vs a Dask LocalCluster."""
    from sedift_data.assemble.executor import open_executor

    print("\n| executor, 2 workers | start CPU s (driver) | driver CPU ms per task |")
    print("|---|---|---|")
    for label, spec in (("local pool", None), ("Dask LocalCluster", "local:2")):
        c0 = time.process_time()
        with open_executor(spec, workers=2) as ex:
            c1 = time.process_time()
            list(ex.imap(_payload, range(10)))  # workers up
            c2 = time.process_time()
            for _ in ex.imap(_payload, range(n)):
                pass
            c3 = time.process_time()
        print(f"| {label} | {c1 - c0:.2f} | {1000 * (c3 - c2) / n:.2f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--captures", type=int, default=24, help="synthetic captures")
    parser.add_argument("--compression", default="gzip", help="codec: gzip, zstd, lz4, none")
    parser.add_argument("--repeat", type=int, default=1, help="full builds per configuration")
    parser.add_argument("--skip-builds", action="store_true", help="measure the stages only")
    parser.add_argument("--no-dask", action="store_true", help="skip the Dask LocalCluster")
    parser.add_argument("--out", default="bench-out/build", help="scratch folder")
    parser.add_argument("--executor-overhead", action="store_true",
                        help="only the per-task cost of the executors (no-op tasks)")
    args = parser.parse_args(argv)
    if args.executor_overhead:
        executor_overhead()
        return 0

    from sedift_data.assemble.discover import discover_captures
    from sedift_data.assemble.pipeline import BuildConfig, build_dataset
    from sedift_data.assemble.tasks import scan_chunk
    from sedift_data.capture import find_captures, read_capture
    from sedift_data.cpus import available_cpus
    from sedift_data.registration import Registrar
    from sedift_data.rig import Rig, write_rig
    from sedift_data.shards.codecs import codec_filters
    from sedift_data.shards.encode import encode_sample
    from sedift_data.shards.writer import ShardWriter
    from sedift_data.synth import SynthConfig, synth_session
    from sedift_data.testing import make_sample

    root = Path(args.out)
    session = root / "session"
    truth_path = session / "truth.json"
    if not truth_path.is_file() or len(find_captures(session / "captures")) != args.captures:
        shutil.rmtree(root, ignore_errors=True)
        root.mkdir(parents=True)
        synth_session(
            session, SynthConfig(captures=args.captures, boards=0, seed=0), progress=False
        )
    rig = Rig.from_dict(json.loads(truth_path.read_text())["rig"])
    rig_path = write_rig(rig, root / "rig.json")
    refs = discover_captures([session / "captures"])
    grid_wh = (640, 480)

    scan_s, _ = _stage(lambda ref: scan_chunk([ref]), refs)
    floor_s, _ = _stage(lambda ref: read_capture(ref.path), refs)
    read_s, caps = _stage(lambda ref: read_capture(ref.path, visible_min_size_wh=grid_wh), refs)
    registrar = Registrar(rig)
    c0 = time.process_time()
    registrar.register(caps[0])  # the maps, once per worker
    maps_ms = 1000.0 * (time.process_time() - c0)
    register_s, pairs = _stage(registrar.register, caps)
    del caps
    filters = codec_filters(args.compression)
    tiny = make_sample(0, size_hw=(8, 8))
    meta = dict(tiny["meta"])
    for key in ("thermal_min_c", "thermal_max_c"):
        meta.pop(key, None)

    def encode(pair: Any) -> Any:
        return encode_sample(
            rgb=pair.rgb, thermal=pair.thermal, raw=pair.raw, valid=pair.valid,
            weather=tiny["weather"], weather_interpolated=tiny["weather_interpolated"],
            meta=meta, filters=filters, height=480, width=640,
        )

    encode_s, encoded = _stage(encode, pairs)
    del pairs
    shard = root / "write-test" / "train" / "urban-00000.h5"
    c0 = time.process_time()
    with ShardWriter(shard, rig_json=rig.to_dict(), split="train", category="urban",
                     height=480, width=640, codec=args.compression) as writer:
        for sample in encoded:
            writer.add_encoded(sample)
    store_s = (time.process_time() - c0) / len(encoded)
    mb = shard.stat().st_size / 1e6 / len(encoded)
    del encoded

    n = len(refs)
    stage_sum = scan_s + read_s + register_s + encode_s + store_s
    floor_total = floor_s + encode_s + store_s
    load = os.getloadavg()[0]
    print(
        f"# build-dataset, {n} synthetic FLIR One Pro captures (1080x1440 + 480x640 -> 480x640), "
        f"--compression {args.compression} ({mb:.2f} MB/sample); {os.cpu_count()} CPUs "
        f"({available_cpus()} usable), load average {load:.1f} (shared machine)\n"
    )
    print("| stage (runs in) | CPU ms per capture |")
    print("|---|---|")
    print(f"| scan: metadata + sha256, no pixels (worker) | {1000 * scan_s:.1f} |")
    print(f"| read: half-size visible JPEG + raw PNG + °C (worker) | {1000 * read_s:.1f} |")
    print(f"| register: area resize + 3 remaps; maps once {maps_ms:.0f} ms (worker) | "
          f"{1000 * register_s:.1f} |")
    print(f"| encode: checks, NaN mask, {args.compression} (worker) | {1000 * encode_s:.1f} |")
    print(f"| store: write_direct_chunk, meta table, fsync (driver) | {1000 * store_s:.1f} |")
    print(f"| **sum of the stages** | **{1000 * stage_sum:.1f}** |")
    print(f"| decode floor: read_capture at full size | {1000 * floor_s:.1f} |")
    print(f"| floor + codec write (encode + store) | {1000 * floor_total:.1f} |")
    if args.skip_builds:
        return 0

    configs: list[tuple[str, dict[str, object]]] = [
        ("local pool, 1 worker (in-process)", {"workers": 1}),
        ("local pool, 2 workers", {"workers": 2}),
    ]
    if not args.no_dask:
        configs.append(("Dask LocalCluster, 2 workers", {"scheduler": "local:2"}))
    print("\n| full build | CPU ms per capture (x floor + write) | wall s | captures/s (wall) |")
    print("|---|---|---|---|")
    base_wall = None
    checksums = {}
    for label, opts in configs:
        best_wall, best_cpu = float("inf"), float("inf")
        for _ in range(args.repeat):
            out = root / ("data-" + label.split(",")[0].replace(" ", "-"))
            shutil.rmtree(out, ignore_errors=True)
            t0, c0 = time.perf_counter(), _cpu_s()
            summary = build_dataset(
                BuildConfig(
                    capture_dirs=(str(session / "captures"),),
                    rig=str(rig_path),
                    out=str(out),
                    weather=f"csv:{session / 'weather.csv'}",
                    store=str(root / "weather.sqlite"),
                    shard_size=max(1, n // 6),
                    compression=args.compression,
                    **opts,  # type: ignore[arg-type]
                )
            )
            best_wall = min(best_wall, time.perf_counter() - t0)
            best_cpu = min(best_cpu, _cpu_s() - c0)
            if summary.rejects:
                print(f"unexpected rejects: {summary.reject_counts}", file=sys.stderr)
                return 1
            manifest = json.loads((out / "manifest.json").read_text())
            checksums[label] = sorted((s["path"], s["sha256"]) for s in manifest["shards"])
        per_cpu = 1000.0 * best_cpu / n
        base_wall = base_wall or best_wall
        print(f"| {label} | {per_cpu:.1f} ({per_cpu / (1000 * floor_total):.2f}x) | "
              f"{best_wall:.1f} ({base_wall / best_wall:.2f}x) | {n / best_wall:.1f} |")
    same = len({json.dumps(v) for v in checksums.values()}) == 1
    print(f"\nsame shard checksums in every configuration: {'yes' if same else 'NO'}; "
          f"load average now {os.getloadavg()[0]:.1f}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
