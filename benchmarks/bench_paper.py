"""Reproduce the paper's two comparisons on synthetic data, and time the evaluation.

1. Reconstruction (paper table reconstructionresults): the augmented network (72-hour weather
   history fused into the coding) reaches a lower L1 than the regular one, same budget, seed
   and data.
2. Feature matching (paper tables sediftresultsA/B): SIFT and ORB matching of the prediction
   against the real thermal image beats matching the RGB input directly ("no prediction").

Data sources (``--source``):

- ``materials``: a dataset written here, in the real shard format, of scenes made
  of six materials whose RGB grey level and temperature are in a scrambled order (so that the
  RGB and thermal images have edges in the same places with inconsistent polarity, as real
  RGB/thermal pairs do) and whose temperature responds to the last 24 h of the weather history
  with a material-specific gain (so that the weather vector carries information the image
  lacks).
- ``synth`` (default): ``sedift_data.synth.synth_session`` (the FLIR One Pro-style session
  with materials, sun and thermal inertia) + ``sedift_data.assemble.build_dataset`` with the
  session's true rig, stored and trained at ``--size``.
- ``tiny``: ``sedift_data.testing.write_tiny_dataset`` (thermal linear in grey: the
  "no prediction" baseline is already near perfect there, so comparison 2 is not meaningful).

Run by hand: ``python benchmarks/bench_paper.py [--seeds 0,1,2] [--source materials]``; the
default (synthetic session, 80 captures at 120x160, 200 epochs) takes about 10 minutes per
seed on 2 CPU cores. It prints the paper-style tables per seed, a summary next to the paper's
figures, in how many seeds each comparison holds, and the timings.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys
import tempfile
import time
from typing import Any

import numpy as np

# The paper's figures (RGB-Thermal; L1 "All" column, AUC/EER of tables sediftresultsA/B)
PAPER: dict[str, dict[str, Any]] = {
    "l1_all": {"Regular, L1": 0.14, "Augmented, L1": 0.13},
    "auc": {"sift": {"no prediction": 0.15, "Regular, L1": 0.61, "Augmented, L1": 0.67},
            "orb": {"no prediction": 0.18, "Regular, L1": 0.45, "Augmented, L1": 0.48}},
    "eer": {"sift": {"no prediction": 0.58, "Regular, L1": 0.40, "Augmented, L1": 0.24},
            "orb": {"no prediction": 0.65, "Regular, L1": 0.49, "Augmented, L1": 0.49}},
}

# matching figures kept per feature: (no prediction, regular, augmented) each
_MEASURES = ("auc", "eer", "ranking_auc", "ranking_eer", "recall", "correct_share")
_TITLES = {"auc": "AUC", "eer": "EER", "ranking_auc": "ranking AUC", "ranking_eer": "ranking EER",
           "recall": "recall", "correct_share": "correct share"}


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

    from sedift_data.assemble.config import BuildConfig
    from sedift_data.assemble.pipeline import build_dataset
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


# defaults per source: (train, val, test) images, (H, W), epochs
_DEFAULTS = {
    "synth": ((48, 8, 24), (120, 160), 200),
    "materials": ((64, 8, 24), (64, 96), 60),
    "tiny": ((64, 8, 24), (64, 96), 30),
}
# settings shared by every source (both networks get the same)
_COMMON = {"width": 0.125, "lr": 1e-3, "batch_size": 8, "dropout": 0.0}


def blur_ceiling(data: pathlib.Path, sigmas_px: tuple[float, ...] = (1.0, 2.0, 3.0)) -> dict:
    """What the matching protocol gives a perfect but blurred prediction on this test split.

    The query is the real thermal image itself, blurred by a Gaussian of ``sigma`` px (the
    networks' predictions are smooth); the baseline is the RGB input as always. No network is
    involved. Returns ``{query: {feature: {measure: value}}}`` (measures: AUC, EER, ranking
    AUC/EER, recall, correct share), ``query`` being ``"no prediction"`` or
    ``"blur <sigma> px"``.
    """
    import importlib

    import cv2

    from sedift_data import open_dataset
    from sedift_model.config import DEFAULT_TARGET_RANGE
    from sedift_model.data import SediftDataset, compute_normalisation
    from sedift_model.evaluate import MatchingConfig

    ev = importlib.import_module("sedift_model.evaluate.items")
    full = open_dataset(data)
    norm = compute_normalisation(full.select(split="train"), direction="rgb2thermal",
                                 target_range=DEFAULT_TARGET_RANGE["rgb2thermal"])
    tds = SediftDataset(full.select(split="test"), norm, size=None, augment=False, cache=False)
    samples = [tds[i] for i in range(len(tds))]
    matching = MatchingConfig(features=("sift", "orb"))
    out: dict = {}
    for k, sigma in enumerate(sigmas_px):
        items = []
        for smp in samples:
            target = smp["target"][0].numpy()
            items.append(ev.EvalItem(
                image_id=str(smp["index"]), category=str(smp["category"]),
                input_unit=norm.input_to_unit(smp["input"][0].numpy()),
                prediction=cv2.GaussianBlur(target, (0, 0), sigma), target=target,
                valid=smp["mask"][0].numpy() > 0.5, unit_to_c=norm.unit_to_target_scale))
        # the baseline does not depend on sigma: match it once
        res = ev.evaluate_items(iter(items), matching=matching, thermal_target=True,
                                baseline=k == 0)
        for method, key in (("no_prediction", "no prediction"),
                            ("prediction", f"blur {sigma:g} px")):
            if method in res.matching["sift"]:
                out[key] = {f: {m: getattr(r[method], m) for m in _MEASURES}
                            for f, r in res.matching.items()}
    return out


def default_args(source: str = "synth", **overrides: object) -> argparse.Namespace:
    """The benchmark's settings for ``source`` (as ``main`` parses them), with overrides."""
    split, size, epochs = _DEFAULTS[source]
    args = argparse.Namespace(source=source, split=list(split), size=size, epochs=epochs,
                              **_COMMON)
    for key, value in overrides.items():
        if not hasattr(args, key):
            raise TypeError(f"unknown benchmark setting {key!r}")
        setattr(args, key, value)
    return args


def run_seed(args: argparse.Namespace, seed: int, work: pathlib.Path) -> dict:
    """Data, both networks, both evaluations for one seed, in ``work``.

    Returns:
        ``{"markdown", "figures", "claims", "times", "ceiling"}``: the compare tables, the
        figures (``"l1"``: (regular, augmented); per feature, per measure of ``_MEASURES``:
        (no prediction, regular, augmented)), ``{claim: holds}`` for the comparisons, step
        timings (s) and the :func:`blur_ceiling` table.
    """
    from sedift_model.config import TrainConfig
    from sedift_model.evaluate import EvaluationConfig, MatchingConfig, evaluate
    from sedift_model.evaluate.compare import compare_reports
    from sedift_model.train import train

    size = (int(args.size[0]), int(args.size[1]))
    work.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    t = time.perf_counter()
    split = tuple(args.split)
    if args.source == "materials":
        data = write_materials_dataset(work / "data", n_per_split=split, size_hw=size, seed=seed)
    elif args.source == "tiny":
        from sedift_data.testing import write_tiny_dataset

        data = write_tiny_dataset(work / "data", n_per_split=split, size_hw=size, seed=seed)
    else:
        data = write_synth_dataset(work, captures=sum(split), seed=seed, size_hw=size)
    times["data"] = time.perf_counter() - t
    t = time.perf_counter()
    ceiling = blur_ceiling(data)
    times["blur ceiling"] = time.perf_counter() - t

    reports = []
    for arch in ("regular", "augmented"):
        t = time.perf_counter()
        cfg = TrainConfig(data=data, out=work / "runs" / arch, arch=arch, width=args.width,
                          epochs=args.epochs, patience=args.epochs, batch_size=args.batch_size,
                          lr=args.lr, augment=False, seed=seed, device="cpu",
                          dropout=args.dropout, skip_dropout=args.dropout,
                          # the paper's loss and monitor (not the real-data defaults)
                          gamma=0.0, monitor="l1")
        result = train(cfg, progress=False)
        times[f"train {arch}"] = time.perf_counter() - t
        print(f"seed {seed} {arch}: best val L1 {result.best_val_l1:.4f} at epoch "
              f"{result.best_epoch} of {result.epochs}", flush=True)
        t = time.perf_counter()
        evaluate(EvaluationConfig(checkpoint=work / "runs" / arch / "best.pt", data=data,
                                  out=work / "eval" / arch,
                                  matching=MatchingConfig(features=("sift", "surf", "orb"))))
        times[f"evaluate {arch}"] = time.perf_counter() - t
        reports.append(work / "eval" / arch)
    cmp = compare_reports(reports, out=work / "compare")
    reg, aug = cmp.reports
    fig: dict[str, Any] = {"l1": (reg.l1.l1["all"], aug.l1.l1["all"])}
    claims = {"L1: augmented < regular": aug.l1.l1["all"] < reg.l1.l1["all"]}
    for f in ("sift", "orb"):
        base = aug.matching[f]["no_prediction"]
        r, a = reg.matching[f]["prediction"], aug.matching[f]["prediction"]
        fig[f] = {m: tuple(getattr(x, m) for x in (base, r, a)) for m in _MEASURES}
        for m in ("auc", "eer", "ranking_auc", "recall"):
            b_v, a_v = fig[f][m][0], fig[f][m][2]
            held = a_v is not None and b_v is not None and (a_v < b_v if m == "eer" else a_v > b_v)
            op = "<" if m == "eer" else ">"
            claims[f"{f.upper()} {_TITLES[m]}: augmented {op} no prediction"] = held
    return {"markdown": cmp.markdown, "figures": fig, "claims": claims, "times": times,
            "ceiling": ceiling}


def _g(v: object) -> str:
    return "–" if v is None else f"{v:.2f}"


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--source", choices=("synth", "materials", "tiny"), default="synth")
    p.add_argument("--split", default=None,
                   help="train,val,test images (synth: their sum is the number of captures, "
                   "split 60/10/30 by content hash); default per source")
    p.add_argument("--size", default=None, help="image size HxW (default: synth 120x160, "
                   "others 64x96)")
    p.add_argument("--epochs", type=int, default=None,
                   help="epochs (default: synth 200, materials 60, tiny 30)")
    p.add_argument("--width", type=float, default=_COMMON["width"],
                   help="network channel multiplier")
    p.add_argument("--lr", type=float, default=_COMMON["lr"])
    p.add_argument("--batch-size", type=int, default=_COMMON["batch_size"])
    p.add_argument("--dropout", type=float, default=_COMMON["dropout"],
                   help="dropout and skip dropout of both networks (the paper's high skip "
                   "dropout slows learning too much for a CPU-sized budget)")
    p.add_argument("--seeds", default="0",
                   help="comma-separated seeds; each gets its own data and both networks")
    p.add_argument("--out", default=None, help="work folder (default: a temporary one)")
    cli = p.parse_args()
    given = {k: v for k, v in vars(cli).items()
             if k not in ("source", "seeds", "out") and v is not None}
    if "split" in given:
        given["split"] = [int(v) for v in given["split"].split(",")]
    if "size" in given:  # "HxW" on the command line, (H, W) from here on
        given["size"] = tuple(int(v) for v in given["size"].lower().split("x"))
    args = default_args(cli.source, **given)
    seeds = [int(s) for s in cli.seeds.split(",")]

    work = pathlib.Path(cli.out) if cli.out else pathlib.Path(tempfile.mkdtemp("-bench-paper"))
    if work.exists() and cli.out:
        shutil.rmtree(work)
    runs = {}
    for seed in seeds:
        runs[seed] = run_seed(args, seed, work / f"seed{seed}")
        print()
        print(runs[seed]["markdown"])
        print("Query = the real thermal image blurred (no network): AUC / ranking AUC "
              "(recall)\n")
        print("| query | SIFT | ORB |\n|---|---|---|")
        for query, per in runs[seed]["ceiling"].items():
            print(f"| {query} | " + " | ".join(
                f"{_g(per[f]['auc'])} / {_g(per[f]['ranking_auc'])} ({_g(per[f]['recall'])})"
                for f in ("sift", "orb")) + " |")
        print(flush=True)

    size_text = f"{args.size[0]}x{args.size[1]}"
    print(f"Summary (RGB-Thermal, {args.source} data, {sum(args.split)} images {size_text}, "
          f"{args.epochs} epochs, width {args.width}, lr {args.lr}, dropout {args.dropout})\n")
    print("| seed | measure | no prediction | Regular, L1 | Augmented, L1 | "
          "paper (none / reg / aug) |")
    print("|---|---|---|---|---|---|")
    pl = PAPER["l1_all"]
    for seed, run in runs.items():
        fig = run["figures"]
        reg_l1, aug_l1 = fig["l1"]
        print(f"| {seed} | L1 All ([-1,1]) | – | {reg_l1:.3f} | {aug_l1:.3f} | "
              f"– / {pl['Regular, L1']} / {pl['Augmented, L1']} |")
        for metric in _MEASURES:
            for f in ("sift", "orb"):
                pf = PAPER.get(metric, {}).get(f)
                paper = (f"{pf['no prediction']} / {pf['Regular, L1']} / {pf['Augmented, L1']}"
                         if pf else "–")
                base, r, a = fig[f][metric]
                print(f"| {seed} | {f.upper()} {_TITLES[metric]} | {_g(base)} | {_g(r)} | "
                      f"{_g(a)} | {paper} |")
    print()
    for claim in runs[seeds[0]]["claims"]:
        held = [s for s, run in runs.items() if run["claims"][claim]]
        print(f"{claim}: holds for {len(held)} of {len(seeds)} seeds"
              + (f" (not for seed {', '.join(str(s) for s in seeds if s not in held)})"
                 if len(held) < len(seeds) else ""))
    print("\n| seed | step | s |\n|---|---|---|")
    for seed, run in runs.items():
        for step, s in run["times"].items():
            print(f"| {seed} | {step} | {s:.1f} |")
    print(f"\noutputs: {work}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
