"""Time ``sedift-data synth`` (run by hand; prints two tables).

    .venv/bin/python benchmarks/bench_synth.py [--captures 200] [--boards 15] [--workers 2]

1. Per stage of one scene capture, in this process (median over repeats, CPU and wall ms):
   ray casting both cameras, visible shading, thermal field, truth points, FLIR encode.
2. A whole session: wall seconds for ``--captures`` scene captures + ``--boards`` boards with
   ``--workers`` processes (the issue's target: 200 captures in under a minute on 2 cores),
   including the workers' start-up, the CPU seconds of all processes (divided by the workers:
   the wall time on otherwise idle cores), and the size written.

The machine may be shared: the CPU column of table 1 is the less noisy figure.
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
sys.path.insert(0, str(ROOT))


def _stage_table(repeats: int) -> list[tuple[str, float, float]]:
    from sedift_data.flir import write_flir_jpeg
    from sedift_data.radiometry import temp_c_to_raw
    from sedift_data.synth import make_scene, make_true_rig
    from sedift_data.synth._capture import _sample_points
    from sedift_data.synth._render import RigRenderer, shade_visible
    from sedift_data.synth._thermal import material_terms
    from sedift_data.synth._worker import radiometric_params

    rig = make_true_rig(0)
    t0 = time.perf_counter()
    renderer = RigRenderer(rig)
    init_ms = (time.perf_counter() - t0) * 1e3
    hist = np.linspace(2.0, 9.0, 72)
    when = datetime(2024, 3, 4, 11, 0, tzinfo=UTC)
    terms = material_terms(hist, time_utc=when, lat=52.37, lon=9.73, clearness=0.7)
    rows: list[tuple[str, float, float]] = [
        ("renderer set-up (rays, once per process)", init_ms, init_ms)
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for category in ("urban", "nature", "object"):
            scene = make_scene(category, np.random.default_rng(7))
            rng = np.random.default_rng(1)
            hits = renderer.cast_rgb(scene)
            thermal = renderer.render_thermal(scene, terms, air_c=9.0, noise_k=0.07, rng=rng)
            visible = renderer.render_visible(
                scene, exposure=1.0, cloudiness=0.3, rng=rng, hits=hits
            )
            params = radiometric_params(air_c=9.0, distance_m=10.0)
            raw = temp_c_to_raw(thermal.stored, params, as_uint16=True)
            stages: dict[str, Callable[[], object]] = {
                # (each timed call of a stage with noise draws from the stage's one generator)
                "cast rgb 1080x1440": functools.partial(renderer.cast_rgb, scene),
                "shade visible (to uint8)": functools.partial(
                    shade_visible, scene, hits, renderer.rgb_rays, exposure=1.0, cloudiness=0.3
                ),
                "thermal field (cast 480x640, model, blur, noise, 4x)": functools.partial(
                    renderer.render_thermal, scene, terms, air_c=9.0, noise_k=0.07,
                    rng=np.random.default_rng(2),
                ),
                "truth points": functools.partial(
                    _sample_points, rig, scene, thermal, terms, air_c=9.0, layout="flir",
                    rng=np.random.default_rng(3),
                ),
                "write FLIR JPEG (encode visible, raw PNG, render)": functools.partial(
                    write_flir_jpeg,
                    pathlib.Path(tmp) / "x.jpg",
                    raw=raw,
                    params=params,
                    visible=visible,
                    time_utc=when,
                ),
            }
            for name, fn in stages.items():
                fn()
                cpu, wall = [], []
                for _ in range(repeats):
                    c0, w0 = time.process_time(), time.perf_counter()
                    fn()
                    cpu.append(time.process_time() - c0)
                    wall.append(time.perf_counter() - w0)
                rows.append(
                    (
                        f"{category}: {name}",
                        statistics.median(cpu) * 1e3,
                        statistics.median(wall) * 1e3,
                    )
                )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--captures", type=int, default=200)
    ap.add_argument("--boards", type=int, default=15)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--skip-session", action="store_true", help="Only the per-stage table.")
    args = ap.parse_args()
    from sedift_data.synth import SynthConfig, synth_session

    print("| stage (one capture) | CPU ms | wall ms |\n|---|---|---|")
    for name, cpu, wall in _stage_table(args.repeats):
        print(f"| {name} | {cpu:.1f} | {wall:.1f} |")
    if args.skip_session:
        return
    import resource

    def cpu_s() -> float:
        me, kids = (
            resource.getrusage(resource.RUSAGE_SELF),
            resource.getrusage(resource.RUSAGE_CHILDREN),
        )
        return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime

    with tempfile.TemporaryDirectory() as tmp:
        out = pathlib.Path(tmp) / "session"
        c0 = cpu_s()
        t0 = time.perf_counter()
        res = synth_session(
            out,
            SynthConfig(captures=args.captures, boards=args.boards, workers=args.workers),
            progress=False,
        )
        wall = time.perf_counter() - t0
        cpu = cpu_s() - c0
        size = sum(p.stat().st_size for p in out.rglob("*") if p.is_file()) / 1e6
    n = res.n_captures + res.n_boards
    print(
        "\n| session | workers | wall s | s per file | CPU s (all processes) | CPU s / workers "
        "(wall on idle cores) | MB written |\n|---|---|---|---|---|---|---|"
    )
    print(
        f"| {res.n_captures} captures + {res.n_boards} boards | {args.workers} | {wall:.1f} | "
        f"{wall / n:.3f} | {cpu:.1f} | {cpu / args.workers:.1f} | {size:.0f} |"
    )


if __name__ == "__main__":
    main()
