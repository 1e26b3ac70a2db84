"""Timings of the calibration stages (run by hand: ``python benchmarks/bench_calibration.py``).

Measures, on a synthetic FLIR One Pro session of 15 board captures (``sedift_data.synth``,
visible 1080x1440, thermal 480x640) and, if present, on ../shared/samples/calib:
board detection (all views, both cameras), per-camera solves, the stereo solve with each
refinement, the report, and the whole ``calibrate_rig``. Prints a small table.
"""

from __future__ import annotations

import os
import pathlib
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
SHARED = pathlib.Path(os.environ.get("SEDIFT_SHARED", ROOT.parent / "shared")) / "samples" / "calib"


def _timed(fn, *args, **kwargs):
    t0 = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t0


def main() -> int:
    import json

    from sedift_data.calibration.boards import BoardSpec
    from sedift_data.calibration.pipeline import CalibrationConfig, calibrate_rig
    from sedift_data.calibration.report import write_report
    from sedift_data.calibration.solve import calibrate_camera, calibrate_stereo
    from sedift_data.calibration.views import detect_views, find_board_views
    from sedift_data.synth import SynthConfig, synth_session

    rows: list[tuple[str, str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        session = pathlib.Path(tmp) / "session"
        _, dt = _timed(synth_session, session, SynthConfig(captures=0, boards=15, workers=1))
        rows.append(("synth: render 15 FLIR board captures", "", dt))
        truth = json.loads((session / "truth.json").read_text())
        board = BoardSpec(
            corners=tuple(truth["board"]["inner_corners"]),
            square_mm=truth["board"]["square_m"] * 1000,
        )
        sources, modalities = find_board_views(session / "boards")
        for det in ("auto", "classic"):
            views, dt = _timed(detect_views, sources, board, modalities=modalities, detector=det)
            found = sum(len(v.detections) for v in views)
            rows.append((f"detect ({det})", f"{found}/30 images", dt))
        views = detect_views(sources, board, modalities=modalities)
        cams = {}
        for m in modalities:
            dets = {v.name: v.detections[m] for v in views if m in v.detections}
            cams[m], dt = _timed(calibrate_camera, dets, board, views[0].sizes_wh[m])
            rows.append((f"calibrateCamera {m}", f"{len(dets)} views", dt))
        for label, kw in (
            ("fix-intrinsic", {}),
            ("refine thermal", {"refine_thermal": True}),
            ("joint", {"joint": True}),
            ("t_z = 0", {"tz_zero": True}),
        ):
            _, dt = _timed(calibrate_stereo, cams["rgb"], cams["thermal"], board, **kw)
            rows.append((f"stereo {label}", "", dt))
        result, dt = _timed(calibrate_rig, session / "boards", CalibrationConfig(board=board))
        rows.append(("calibrate_rig (defaults)", result.verdict.level, dt))
        _, dt = _timed(write_report, result, pathlib.Path(tmp) / "report")
        rows.append(("write_report (4 PNGs + JSON)", "", dt))
    uav = SHARED / "uav_rgbt_6x5" / "thermal"
    if uav.is_dir():
        with tempfile.TemporaryDirectory() as tmp:
            (pathlib.Path(tmp) / "thermal").mkdir()
            for f in sorted(uav.glob("*.jpg")):
                os.symlink(f, pathlib.Path(tmp) / "thermal" / f.name)
            res, dt = _timed(
                calibrate_rig,
                tmp,
                CalibrationConfig(board=BoardSpec(corners=(6, 5), square_mm=100)),
            )
            n = sum("thermal" in v.detections for v in res.views)
            rows.append(("uav_rgbt_6x5 thermal: calibrate_rig", f"{n}/47 views", dt))
    width = max(len(r[0]) for r in rows)
    print(f"{'stage':<{width}}  {'detail':<14}  seconds")
    for name, detail, dt in rows:
        print(f"{name:<{width}}  {detail:<14}  {dt:7.2f}")
    print(f"(numpy {np.__version__}; {os.cpu_count()} CPUs; wall-clock, single process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
