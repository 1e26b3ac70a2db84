"""Reproduce the paper's two comparisons on synthetic data, and time the evaluation.

1. Reconstruction (paper table reconstructionresults): the augmented network (72-hour weather
   history fused into the coding) reaches a lower L1 than the regular one, same budget, seed
   and data.
2. Feature matching (paper tables sediftresultsA/B): SIFT and ORB matching of the prediction
   against the real thermal image beats matching the RGB input directly ("no prediction").

Data sources (``--source``):

- ``materials`` (default): a dataset written here, in the real shard format, of scenes made
  of six materials whose RGB grey level and temperature are in a scrambled order (so that the
  RGB and thermal images have edges in the same places with inconsistent polarity, as real
  RGB/thermal pairs do) and whose temperature responds to the last 24 h of the weather history
  with a material-specific gain (so that the weather vector carries information the image
  lacks).
- ``synth``: ``sedift_data.synth.synth_session`` (the FLIR One Pro-style session with
  materials, sun and thermal inertia) + ``sedift_data.build.build_dataset`` with the session's
  true rig, trained at ``--size``.
- ``tiny``: ``sedift_data.testing.write_tiny_dataset`` (thermal linear in grey: the
  "no prediction" baseline is already near perfect there, so comparison 2 is not meaningful).

Run by hand (minutes on 2 CPU cores): ``python benchmarks/bench_paper.py [--epochs 30]``.
It prints the paper-style tables, a summary next to the paper's figures, and the timings.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys
import tempfile
import time

import numpy as np

# The paper's figures (RGB-Thermal; L1 "All" column, AUC/EER of tables sediftresultsA/B)
PAPER = {
    "l1_all": {"Regular, L1": 0.14, "Augmented, L1": 0.13},
    "auc": {"sift": {"no prediction": 0.15, "Regular, L1": 0.61, "Augmented, L1": 0.67},
            "orb": {"no prediction": 0.18, "Regular, L1": 0.45, "Augmented, L1": 0.48}},
    "eer": {"sift": {"no prediction": 0.58, "Regular, L1": 0.40, "Augmented, L1": 0.24},
            "orb": {"no prediction": 0.65, "Regular, L1": 0.49, "Augmented, L1": 0.49}},
}

# materials: grey level (0..255), base temperature (°C) and gain on the last 24 h mean air
# temperature; grey order and temperature order are scrambled on purpose
_GRAY = np.array([30, 70, 110, 150, 190, 230], np.float32)
_BASE_C = np.array([25.0, 5.0, 18.0, 30.0, 10.0, 22.0], np.float32)
_GAIN = np.array([1.0, 0.2, 0.8, 0.1, 0.6, 0.3], np.float32)


def _material_sample(seed: int, index: int, size_hw: tuple[int, int], split: str,
                     category: str) -> dict:
    import cv2

    from sedift_data.testing import make_sample

    s = make_sample(seed, index=index, size_hw=size_hw, split=split, category=category)
    h, w = size_hw
    rng = np.random.default_rng([seed, index, 7])
    mat = np.full((h, w), rng.integers(0, 6), np.int32)
    for _ in range(14):
        m = int(rng.integers(0, 6))
        x, y = int(rng.integers(0, w)), int(rng.integers(0, h))
        r = int(rng.integers(3, max(4, h // 5)))
        if rng.random() < 0.5:
            cv2.rectangle(mat, (x, y), (x + 2 * r, y + int(1.5 * r)), m, -1)
        else:
            cv2.circle(mat, (x, y), r, m, -1)
    gray = _GRAY[mat] + rng.normal(0, 3, (h, w)).astype(np.float32)
    rgb = np.clip(gray[..., None] * rng.uniform(0.8, 1.0, 3), 0, 255).astype(np.uint8)
    recent = float(np.mean(s["weather"][-24:]))
    thermal = _BASE_C[mat] + _GAIN[mat] * (recent - 10.0)
    thermal = cv2.GaussianBlur(thermal.astype(np.float32), (0, 0), 1.0)  # sensor blur
    thermal = thermal + rng.normal(0, 0.1, (h, w)).astype(np.float32)
    valid = s["valid"]
    thermal = np.where(valid, thermal, np.nan).astype(np.float32)
    raw = np.where(valid, np.round(100.0 * (np.nan_to_num(thermal) + 273.15)), 0)
    meta = dict(s["meta"], thermal_min_c=float(np.nanmin(thermal)),
                thermal_max_c=float(np.nanmax(thermal)))
    return dict(s, rgb=rgb, thermal=thermal, raw=raw.astype(np.uint16), meta=meta)


def write_materials_dataset(root: pathlib.Path, *, n_per_split: tuple[int, int, int],
                            size_hw: tuple[int, int], seed: int) -> pathlib.Path:
    """Write the materials dataset (real shard format + manifest) to ``root``."""
    from sedift_data.shards.manifest import manifest_from_shards, write_manifest
    from sedift_data.shards.writer import ShardWriter
    from sedift_data.testing import tiny_rig_dict

    cats = ("object", "urban", "nature")
    index = 0
    for split, n in zip(("train", "val", "test"), n_per_split, strict=True):
        per: dict[str, list[int]] = {c: [] for c in cats}
        for k in range(n):
            per[cats[k % 3]].append(index)
            index += 1
        for c, idx in per.items():
            if not idx:
                continue
            with ShardWriter(root / split / f"{c}-00000.h5", rig_json=tiny_rig_dict(size_hw),
                             split=split, category=c, height=size_hw[0],
                             width=size_hw[1]) as writer:
                for i in idx:
                    writer.add(**_material_sample(seed, i, size_hw, split, c))
    write_manifest(root, manifest_from_shards(root, rig=tiny_rig_dict(size_hw),
                                              build_options={"generator": "bench_paper"}))
    return root


def write_synth_dataset(root: pathlib.Path, *, captures: int, seed: int,
                        size_hw: tuple[int, int]) -> pathlib.Path:
    """Synthetic FLIR session + build-dataset (true rig, session weather CSV, offline)."""
    import json

    from sedift_data.build.config import BuildConfig
    from sedift_data.build.pipeline import build_dataset
    from sedift_data.synth import SynthConfig, synth_session

    session = root / "session"
    synth_session(session, SynthConfig(captures=captures, boards=0, seed=seed))
    rig = root / "true_rig.json"
    rig.write_text(json.dumps(json.loads((session / "truth.json").read_text())["rig"]))
    build_dataset(BuildConfig(
        capture_dirs=(str(session / "captures"),), rig=str(rig), out=str(root / "data"),
        weather=f"csv:{session / 'weather.csv'}", offline=True, store=str(root / "w.sqlite"),
        split=(0.6, 0.1, 0.3), out_hw=size_hw,
    ))
    return root / "data"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--source", choices=("materials", "synth", "tiny"), default="materials")
    p.add_argument("--train", type=int, default=64, help="training images")
    p.add_argument("--val", type=int, default=8, help="validation images")
    p.add_argument("--test", type=int, default=24, help="test images")
    p.add_argument("--size", default="64x96", help="image size HxW")
    p.add_argument("--epochs", type=int, default=30)
    p.add_argument("--width", type=float, default=0.125, help="network channel multiplier")
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--batch-size", type=int, default=8)
    p.add_argument("--dropout", type=float, default=0.0,
                   help="dropout and skip dropout of both networks (the paper's high skip "
                   "dropout slows learning too much for a CPU-sized budget)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="work folder (default: a temporary one)")
    args = p.parse_args()

    from sedift_model.config import TrainConfig, parse_size
    from sedift_model.evaluate import EvaluationConfig, MatchingConfig, evaluate
    from sedift_model.evaluate.compare import compare_reports
    from sedift_model.train import train

    size = parse_size(args.size)
    work = pathlib.Path(args.out) if args.out else pathlib.Path(tempfile.mkdtemp("-bench-paper"))
    if work.exists() and args.out:
        shutil.rmtree(work)
    work.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    t = time.perf_counter()
    split = (args.train, args.val, args.test)
    if args.source == "materials":
        data = write_materials_dataset(work / "data", n_per_split=split, size_hw=size,
                                       seed=args.seed)
        train_size = None
    elif args.source == "tiny":
        from sedift_data.testing import write_tiny_dataset

        data = write_tiny_dataset(work / "data", n_per_split=split, size_hw=size, seed=args.seed)
        train_size = None
    else:
        data = write_synth_dataset(work, captures=sum(split), seed=args.seed, size_hw=size)
        train_size = None
    times["data"] = time.perf_counter() - t

    reports = []
    for arch in ("regular", "augmented"):
        t = time.perf_counter()
        cfg = TrainConfig(data=data, out=work / "runs" / arch, arch=arch, width=args.width,
                          epochs=args.epochs, patience=args.epochs, batch_size=args.batch_size,
                          lr=args.lr, augment=False, seed=args.seed, device="cpu",
                          dropout=args.dropout, skip_dropout=args.dropout,
                          size=train_size)
        result = train(cfg, progress=False)
        times[f"train {arch}"] = time.perf_counter() - t
        print(f"{arch}: best val L1 {result.best_val_l1:.4f} at epoch {result.best_epoch} "
              f"of {result.epochs}", flush=True)
        t = time.perf_counter()
        evaluate(EvaluationConfig(checkpoint=work / "runs" / arch / "best.pt", data=data,
                                  out=work / "eval" / arch,
                                  matching=MatchingConfig(features=("sift", "surf", "orb"))))
        times[f"evaluate {arch}"] = time.perf_counter() - t
        reports.append(work / "eval" / arch)
    cmp = compare_reports(reports, out=work / "compare")
    print()
    print(cmp.markdown)

    reg, aug = cmp.reports
    print(f"Summary (RGB-Thermal, {args.source} data, {sum(split)} images {args.size}, "
          f"{args.epochs} epochs, width {args.width}, lr {args.lr}, dropout {args.dropout}, "
          f"seed {args.seed})\n")
    print("| measure | no prediction | Regular, L1 | Augmented, L1 | paper (none / reg / aug) |")
    print("|---|---|---|---|---|")
    pl = PAPER["l1_all"]
    print(f"| L1 All ([-1,1]) | – | {reg.l1.l1['all']:.3f} | {aug.l1.l1['all']:.3f} | "
          f"– / {pl['Regular, L1']} / {pl['Augmented, L1']} |")
    if reg.l1.l1_c and aug.l1.l1_c:
        print(f"| L1 All (°C) | – | {reg.l1.l1_c['all']:.2f} | {aug.l1.l1_c['all']:.2f} | – |")
    ok = {"L1: augmented < regular": aug.l1.l1["all"] < reg.l1.l1["all"]}
    for metric in ("auc", "eer"):
        for f in ("sift", "orb"):
            base = aug.matching[f]["no_prediction"]
            r, a = reg.matching[f]["prediction"], aug.matching[f]["prediction"]
            pf = PAPER[metric][f]

            def g(x: object) -> str:
                v = getattr(x, metric)
                return "–" if v is None else f"{v:.2f}"

            print(f"| {f.upper()} {metric.upper()} | {g(base)} | {g(r)} | {g(a)} | "
                  f"{pf['no prediction']} / {pf['Regular, L1']} / {pf['Augmented, L1']} |")
            if metric == "auc":
                ok[f"{f.upper()} AUC: augmented > no prediction"] = (a.auc or 0) > (base.auc or 0)
    print()
    for claim, holds in ok.items():
        print(f"{claim}: {'yes' if holds else 'NO'}")
    print("\n| step | s |\n|---|---|")
    for step, s in times.items():
        print(f"| {step} | {s:.1f} |")
    print(f"\noutputs: {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
