"""The recipe on real pairs: does the prediction help intermodal matching on real 8-bit data?

Data: the real pre-aligned samples in ``../shared/samples/aligned/`` (LLVIP 44 and VIFB 21
pairs), imported with ``sedift-data import-aligned`` (a pairs CSV puts both sets in one
dataset; thermal as 8-bit display intensity; 480x640 grid, ``fit``) with a sequence-grouped
split (LLVIP by scene, official train/test kept; VIFB by image): 42 train, 3 val, 20 test
pairs (:func:`make_samples_dataset`). ``--data DIR`` takes any dataset instead, e.g.
``sedift-data import-aligned LLVIP/ --profile llvip --split official+hash --out data/llvip``.

Each variant is trained with ``sedift_model.train.train`` (the defaults of ``sedift train``
unless the variant says otherwise) at ``--size`` (default 240x320) and ``--width`` (0.125) for
``--epochs``, then evaluated with ``sedift_model.evaluate.evaluate`` on the test split at the
training size (SIFT and ORB; the paper's protocol: bilateral filter, 100 strongest keypoints,
nearest neighbour with Lowe's ratio, correct within 5 px). It prints, per variant, the target
table of issue 16:

- SIFT correct share >= 3x the direct match ("no prediction") and >= 2x the inverted gray
  image, with at least as many correct matches as direct in absolute numbers;
- ORB correct share >= 2x direct,

with the ceiling (the real thermal blurred by 1 px) beside, and the CPU time of training.

A second table judges what a user gets: the PNGs that ``sedift predict`` writes for the test
split, read back and matched against the stored thermal images by a separate, plain OpenCV
implementation of the protocol (:func:`plain_protocol`: gray, bilateral filter 9/75/75, the
100 strongest keypoints, nearest neighbour without ratio test, correct within 5 px at the
prediction's size; no percentile stretch), with the direct and inverted baselines on the same
images.

Run by hand: ``python benchmarks/bench_real.py`` (the default recipe, about 10 CPU-minutes at
240x320 for 40 epochs on the samples), ``--variants l1-paper,default`` to compare variants in
one run, ``--list`` for the variants. ``--split in-scene`` tests on later frames of the LLVIP
scene the network trains on (the same fixed camera; 30 train, 5 val, 10 test pairs) instead of
on unseen scenes: a test of what a few hundred pairs from a handful of cameras can give.
``--split in-scene --epochs 375 --patience 0`` gives it the 3,000 optimiser steps that 40 epochs
of about 300 training pairs give (the README's table; about 45 CPU-minutes).

``--judge CHECKPOINT`` trains nothing: it prints both tables for a run trained by hand with
``sedift train``, the way issue 16's acceptance run trains, e.g. on the synthetic imitation of
a held-out public set that ``benchmarks/make_synth_heldout.py`` writes (330 scenes never split
across train and test)::

    python benchmarks/make_synth_heldout.py --out /tmp/heldout
    sedift train /tmp/heldout/data --out /tmp/heldout/run --size 240x320 --width 0.125 --epochs 40
    python benchmarks/bench_real.py --data /tmp/heldout/data --judge /tmp/heldout/run/best.pt
"""

from __future__ import annotations

import argparse
import hashlib
import json
import pathlib
import shutil
import sys
import tempfile
import time
from typing import Any

from make_synth_heldout import read_image, run_cli  # the sibling script (on sys.path)

SAMPLES = pathlib.Path(__file__).resolve().parents[1] / ".." / "shared" / "samples" / "aligned"

#: Variants: TrainConfig overrides of the defaults of ``sedift train``.
VARIANTS: dict[str, dict[str, Any]] = {
    "default": {},
    # the defaults with the gradient term as heavy as the L1 (the default before gamma 0)
    "default-gamma100": {"gamma": 100.0},
    # the defaults, but best.pt picked by the validation L1 (the paper's monitor)
    "default-monitor-l1": {"monitor": "l1"},
    # the paper's loss and network as they were the defaults before issue 16
    "l1-paper": {"loss": "l1", "gamma": 0.0, "skip_dropout": 0.5, "dropout": 0.1,
                 "monitor": "l1"},
    "l1-noskipdrop": {"loss": "l1", "gamma": 0.0, "skip_dropout": 0.0, "dropout": 0.0},
    "l1-grad": {"loss": "l1", "gamma": 100.0, "skip_dropout": 0.0, "dropout": 0.0},
    "gan-grad": {"loss": "l1+cgan", "gamma": 100.0, "skip_dropout": 0.0, "dropout": 0.0,
                 "disc_channels": 16},
    "gan": {"loss": "l1+cgan", "gamma": 0.0, "skip_dropout": 0.0, "dropout": 0.0,
            "disc_channels": 16},
    "fixed-l1-paper": {"loss": "l1", "gamma": 0.0, "skip_dropout": 0.5, "dropout": 0.1,
                       "normalise": "fixed"},
    # the affine head: a smooth gain/offset on the input image (edges are the input's)
    "affine-grad": {"head": "affine", "gamma": 100.0, "skip_dropout": 0.0, "dropout": 0.0},
    "l1-grad-noaug": {"loss": "l1", "gamma": 100.0, "skip_dropout": 0.0, "dropout": 0.0,
                      "augment": False},
}


def _vifb_split(name: str) -> str:
    """VIFB images are each their own scene: a stable hash sends a third to test, two to val."""
    digest = int(hashlib.sha256(name.encode()).hexdigest()[:8], 16) % 21
    return "test" if digest < 7 else ("val" if digest < 9 else "train")


#: Splits of the samples: ``scenes`` (test scenes never seen in training) and ``in-scene``
#: (test = later frames of the training scene, from the same fixed camera).
SPLITS = ("scenes", "in-scene")
#: ``in-scene``: LLVIP scene 01's frames up to this number train, the next two validate, the
#: rest (010023-010030, 010101, 010102) test.
_IN_SCENE_LAST_TRAIN = 20


def _in_scene_split(stem: str) -> str:
    frame = int(stem[2:])  # 010001 -> 1, 010101 -> 101
    if frame <= _IN_SCENE_LAST_TRAIN:
        return "train"
    return "val" if frame <= _IN_SCENE_LAST_TRAIN + 2 else "test"


def write_pairs_csv(samples: pathlib.Path, path: pathlib.Path, split: str = "scenes"
                    ) -> pathlib.Path:
    """The LLVIP and VIFB samples as an ``import-aligned --pair-by csv`` list.

    ``split="scenes"``: sequence-grouped, LLVIP's official split (train = scene 01, test =
    scenes 19 and 20; the scene is the stem's first two digits), VIFB by :func:`_vifb_split`.
    ``split="in-scene"``: LLVIP scene 01 only, split by frame (:func:`_in_scene_split`; the
    sequences are the three frame ranges), with VIFB's train and val images; a test of new
    frames from a camera the network has seen, not of new scenes."""
    if split not in SPLITS:
        raise ValueError(f"split must be one of {SPLITS}, got {split!r}")
    rows = ["rgb,thermal,key,split,sequence,category"]
    for folder, official in (("Train", "train"), ("Test", "test")):
        for vi in sorted((samples / "llvip" / f"{folder}_LLVIP_vi").glob("*.jpg")):
            ir = vi.parent.parent / f"{folder}_LLVIP_ir" / vi.name
            if split == "scenes":
                part, sequence = official, f"llvip-{vi.stem[:2]}"
            elif vi.stem.startswith("01"):
                part = _in_scene_split(vi.stem)
                sequence = f"llvip-01-{part}"
            else:
                continue
            rows.append(f"{vi.relative_to(samples)},{ir.relative_to(samples)},llvip-{vi.stem},"
                        f"{part},{sequence},urban")
    for vi in sorted((samples / "vifb" / "input" / "VI").glob("*.jpg")):
        ir = vi.parent.parent / "IR" / vi.name
        part = _vifb_split(vi.stem)
        if split == "in-scene" and part == "test":
            continue
        rows.append(f"{vi.relative_to(samples)},{ir.relative_to(samples)},vifb-{vi.stem},"
                    f"{part},vifb-{vi.stem},urban")
    path.write_text("\n".join(rows) + "\n")
    return path


def make_samples_dataset(out: pathlib.Path, split: str = "scenes") -> pathlib.Path:
    """Import the samples (LLVIP + VIFB) with ``sedift-data import-aligned`` as a user would:
    generic mode with a pairs CSV (the two sets in one dataset, the split above), the default
    480x640 grid and ``fit`` resize (padding marked not valid), thermal as 8-bit
    ``intensity``. Training and evaluation then down-scale to ``--size``."""
    out.parent.mkdir(parents=True, exist_ok=True)
    pairs = write_pairs_csv(SAMPLES.resolve(), out.parent / "pairs.csv", split)
    run_cli("sedift-data", "import-aligned", str(SAMPLES.resolve()), "--pair-by", "csv",
            "--pairs", str(pairs), "--dataset", "llvip+vifb", "--no-progress", "--out", str(out))
    print(f"data: {out} (sedift-data import-aligned --pair-by csv --pairs {pairs})")
    return out


def run_variant(name: str, data: pathlib.Path, work: pathlib.Path, args: argparse.Namespace
                ) -> dict[str, Any]:
    """Train and evaluate one variant; returns its figures."""
    from sedift_model.config import TrainConfig
    from sedift_model.train import train

    h, w = (int(v) for v in args.size.split("x"))
    extra = {} if args.patience is None else {"patience": args.patience}
    cfg = TrainConfig(data=data, out=work / name, size=(h, w), width=args.width,
                      epochs=args.epochs, threads=args.threads, seed=args.seed,
                      **{**VARIANTS[name], **extra})
    cpu0 = time.process_time()
    wall0 = time.perf_counter()
    result = train(cfg, progress=False)
    cpu = time.process_time() - cpu0
    wall = time.perf_counter() - wall0
    checkpoint = result.best_path if args.checkpoint == "best" else result.last_path
    out: dict[str, Any] = {"variant": name, "train_cpu_s": round(cpu, 1),
                           "train_wall_s": round(wall, 1), "epochs": result.epochs,
                           "best_epoch": result.best_epoch}
    return {**out, **judge_checkpoint(checkpoint, data, work / name, (h, w), name)}


def judge_checkpoint(checkpoint: pathlib.Path, data: pathlib.Path, work: pathlib.Path,
                     size_hw: tuple[int, int], label: str) -> dict[str, Any]:
    """``evaluate`` (SIFT and ORB, test split, at ``size_hw``) and :func:`judge_written` of
    one checkpoint; the figures :func:`target_table` and :func:`plain_table` print."""
    from sedift_model.evaluate import EvaluationConfig, MatchingConfig, evaluate

    report = evaluate(EvaluationConfig(
        checkpoint=checkpoint, data=data, out=work / "eval", split="test",
        matching=MatchingConfig(features=("sift", "orb")), size=size_hw, n_examples=4,
        device="cpu", label=label))
    out: dict[str, Any] = {"l1": report.l1.l1.get("all"), "eval": str(work / "eval")}
    for feature, per in report.matching.items():
        for method, res in per.items():
            out[f"{feature}.{method}"] = {
                "share": res.correct_share, "correct": res.n_correct,
                "matches": res.n_matches, "kp_per_img": res.keypoints_per_image,
                "auc": res.auc, "images": res.n_images,
                "correct_per_pair": list(res.correct_per_pair),
                "matches_per_pair": list(res.matches_per_pair)}
    out["plain"] = judge_written(checkpoint, data, work / "predict")
    return out


def trained_by_hand(checkpoint: pathlib.Path) -> dict[str, Any]:
    """The run figures :func:`target_table` prints, for a checkpoint of a run trained by hand
    (``sedift train``, as the acceptance run of issue 16 does): the run's best epoch (the
    checkpoint's own epoch when it records none), and its epochs and wall time from
    ``last.pt`` beside it (its history); the CPU time is not known."""
    from sedift_model.checkpoint import checkpoint_info, read_checkpoint

    info = checkpoint_info(read_checkpoint(checkpoint), checkpoint)
    last = checkpoint.with_name("last.pt")
    history = (checkpoint_info(read_checkpoint(last), last).history if last.is_file()
               else info.history)
    wall = sum(float(row.get("seconds") or 0.0) for row in history)
    return {"variant": f"{checkpoint} (trained by hand)", "train_cpu_s": None,
            "train_wall_s": round(wall, 1), "epochs": len(history),
            "best_epoch": info.best_epoch or info.epoch}


def _plain_features(img: Any, kind: str) -> tuple[Any, Any]:
    import cv2

    det = (cv2.SIFT_create() if kind == "sift"  # type: ignore[attr-defined]  # not in the stubs
           else cv2.ORB_create(nfeatures=500))  # type: ignore[attr-defined]
    smooth = cv2.bilateralFilter(img, 9, 75, 75)
    kps = sorted(det.detect(smooth, None), key=lambda k: -k.response)[:100]
    return det.compute(smooth, kps)


def plain_protocol(queries: list[Any], targets: list[Any], kind: str) -> dict[str, float]:
    """Correct matches of uint8 ``queries`` against aligned uint8 ``targets`` (same sizes):
    plain OpenCV, nearest neighbour, correct < 5 px. Returns share, correct, kp per image."""
    import cv2
    import numpy as np

    correct = matches = keypoints = 0
    for q, t in zip(queries, targets, strict=True):
        kq, dq = _plain_features(q, kind)
        kt, dt = _plain_features(t, kind)
        keypoints += len(kq)
        if dq is None or dt is None or not len(kq) or not len(kt):
            continue
        norm = cv2.NORM_L2 if kind == "sift" else cv2.NORM_HAMMING
        found = cv2.BFMatcher(norm).match(dq, dt)
        matches += len(found)
        correct += sum(1 for m in found if np.hypot(
            *(np.subtract(kq[m.queryIdx].pt, kt[m.trainIdx].pt))) < 5.0)
    return {"share": correct / matches if matches else 0.0, "correct": correct,
            "kp_per_img": keypoints / max(len(queries), 1)}


def _gray_and_thermal_u8(sample: Any, size_hw: tuple[int, int]) -> tuple[Any, Any]:
    """A stored sample's gray RGB image and 8-bit thermal intensity, area-resized to
    ``size_hw``: (H, W) uint8 each."""
    import cv2
    import numpy as np

    h, w = size_hw
    t = np.clip(np.rint(np.nan_to_num(sample.thermal)), 0, 255).astype(np.uint8)
    g = cv2.cvtColor(sample.rgb, cv2.COLOR_RGB2GRAY)
    return (cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA),
            cv2.resize(t, (w, h), interpolation=cv2.INTER_AREA))


def judge_written(checkpoint: pathlib.Path, data: pathlib.Path, out: pathlib.Path
                  ) -> dict[str, Any]:
    """``sedift predict`` on the test split, its PNGs judged by :func:`plain_protocol`."""
    import cv2
    import numpy as np

    from sedift_data import open_dataset
    from sedift_model.predict import PredictConfig, predict

    result = predict(PredictConfig(checkpoint=checkpoint, inputs=(data,), split="test",
                                   out=out, side_by_side=False, device="cpu"))
    test = open_dataset(data).select(split="test")
    pred, truth, gray = [], [], []
    for item in result.items:
        k = int(str(item.source).rsplit("#", 1)[1])  # "dataset/split#index"
        p = read_image(item.outputs["png"], cv2.IMREAD_UNCHANGED)
        g, t = _gray_and_thermal_u8(test[k], p.shape[:2])
        pred.append(p if p.dtype == np.uint8 else (p // 257).astype(np.uint8))
        gray.append(g)
        truth.append(t)
    methods = {"no_prediction": gray, "inverted": [255 - g for g in gray], "prediction": pred}
    return {f"{kind}.{name}": plain_protocol(q, truth, kind)
            for kind in ("sift", "orb") for name, q in methods.items()}


def plain_table(r: dict[str, Any]) -> str:
    """Markdown rows of :func:`judge_written`'s figures."""
    lines = ["", "written PNGs, plain protocol (no stretch, no ratio test):", "",
             "| feature | method | correct % | correct | keypoints / img |",
             "|---|---|---|---|---|"]
    for key, m in r.items():
        feature, method = key.split(".")
        lines.append(f"| {feature.upper()} | {method} | {100 * m['share']:.1f} | "
                     f"{m['correct']} | {m['kp_per_img']:.1f} |")
    return "\n".join(lines) + "\n"


def oracles(data: pathlib.Path, size_hw: tuple[int, int]) -> str:
    """What a prediction must get right: :func:`plain_protocol` scores of made-up
    "predictions" built from the real test thermal images (blurred, at low contrast, their
    coarse layout with the visible image's fine detail), as a markdown table."""
    import cv2
    import numpy as np

    from sedift_data import open_dataset

    h, w = size_hw
    dataset = open_dataset(data)
    gray, truth = [], []
    for sample in dataset.select(split="test"):
        g, t = _gray_and_thermal_u8(sample, size_hw)
        gray.append(g)
        truth.append(t)
    train_thermal = [_gray_and_thermal_u8(s, size_hw)[1] for s in dataset.select(split="train")]
    # a fixed camera's background: what a network that memorised the training scene shows
    median = (np.median(np.stack(train_thermal), axis=0).astype(np.uint8) if train_thermal
              else np.zeros((h, w), np.uint8))

    def blur(img: Any, sigma: float) -> Any:
        return cv2.GaussianBlur(img.astype(np.float32), (0, 0), sigma)

    def coarse_plus_detail(t: Any, g: Any, sigma: float) -> Any:
        detail = g.astype(np.float32) - blur(g, sigma)
        return np.clip(blur(t, sigma) + detail, 0, 255).astype(np.uint8)

    made = {
        "direct (gray)": gray,
        "inverted gray": [255 - g for g in gray],
        "truth blurred 1 px": [blur(t, 1).astype(np.uint8) for t in truth],
        "truth blurred 3 px": [blur(t, 3).astype(np.uint8) for t in truth],
        "truth at 30 % contrast": [(0.3 * t + 0.7 * t.mean()).astype(np.uint8) for t in truth],
        "truth blurred 4 px only": [blur(t, 4).astype(np.uint8) for t in truth],
        "truth blurred 4 px + gray detail": [coarse_plus_detail(t, g, 4)
                                             for t, g in zip(truth, gray, strict=True)],
        "truth blurred 8 px + gray detail": [coarse_plus_detail(t, g, 8)
                                             for t, g in zip(truth, gray, strict=True)],
        "median training thermal (no test input)": [median] * len(truth),
    }
    lines = [f"oracles on {len(truth)} test pairs at {h}x{w} (plain protocol):", "",
             "| made-up prediction | SIFT % (correct, kp/img) | ORB % (correct, kp/img) |",
             "|---|---|---|"]
    for name, queries in made.items():
        cells = []
        for kind in ("sift", "orb"):
            m = plain_protocol(queries, truth, kind)
            cells.append(f"{100 * m['share']:.1f} ({m['correct']}, {m['kp_per_img']:.0f})")
        lines.append(f"| {name} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def _against(r: dict[str, Any], feature: str, base: str, factor: float) -> str:
    """``ratio [95 % interval] (target Nx): verdict`` of the prediction's share over a
    baseline's on the same test pairs (paired bootstrap, sedift_model.evaluate.intervals)."""
    from sedift_model.evaluate.intervals import share_ratio_interval

    pred, ref = r.get(f"{feature}.prediction"), r.get(f"{feature}.{base}")
    if not pred or not ref or pred["share"] is None or not ref["share"]:
        return f"- (target {factor:g}x): NOT met"
    value = pred["share"] / ref["share"]
    bounds = share_ratio_interval(pred["correct_per_pair"], pred["matches_per_pair"],
                                  ref["correct_per_pair"], ref["matches_per_pair"])
    text = f"{value:.2f}x"
    if bounds is not None:
        text += f" [95 % CI {bounds[0]:.2f}, {bounds[1]:.2f}]"
    if bounds is not None and bounds[0] >= factor:
        verdict = "met (the interval clears it)"
    elif value >= factor:
        verdict = "met by the point value, not by the interval"
    else:
        verdict = "NOT met"
    return f"{text} (target {factor:g}x): {verdict}"


def _training_time(r: dict[str, Any]) -> str:
    wall = f"{r['train_wall_s']:.0f} s"
    return wall if r.get("train_cpu_s") is None else f"{r['train_cpu_s']:.0f} CPU-s ({wall})"


def target_table(r: dict[str, Any]) -> str:
    """Markdown rows of one variant against the targets."""
    lines = [f"### {r['variant']}: L1 {r['l1']:.3f}, best epoch {r['best_epoch']} of "
             f"{r['epochs']}, training {_training_time(r)}",
             "",
             "| feature | method | correct % | correct | keypoints / img | AUC |",
             "|---|---|---|---|---|---|"]
    for feature in ("sift", "orb"):
        for method in ("no_prediction", "inverted", "prediction", "ceiling"):
            m = r.get(f"{feature}.{method}")
            if m is None or m["share"] is None:
                continue
            auc = "-" if m["auc"] is None else f"{m['auc']:.2f}"
            lines.append(f"| {feature.upper()} | {method} | {100 * m['share']:.1f} | "
                         f"{m['correct']} | {m['kp_per_img']:.1f} | {auc} |")
    cp = (r.get("sift.prediction") or {}).get("correct", 0)
    cd = (r.get("sift.no_prediction") or {}).get("correct", 0)
    lines += ["",
              f"- SIFT share vs direct: {_against(r, 'sift', 'no_prediction', 3)}",
              f"- SIFT share vs inverted gray: {_against(r, 'sift', 'inverted', 2)}",
              f"- SIFT correct matches {cp} vs direct {cd} (target >=): "
              f"{'met' if cp >= cd else 'NOT met'}",
              f"- ORB share vs direct: {_against(r, 'orb', 'no_prediction', 2)}", ""]
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--variants", default="default",
                   help="comma-separated variants (see --list) [default: default]")
    p.add_argument("--list", action="store_true", help="print the variants and exit")
    p.add_argument("--oracles", action="store_true",
                   help="first print what made-up predictions from the real thermal images "
                   "reach (blurred, low contrast, coarse layout + visible detail)")
    p.add_argument("--data", type=pathlib.Path, default=None,
                   help="a dataset to use instead of the samples (train/val/test splits)")
    p.add_argument("--split", choices=SPLITS, default="scenes",
                   help="how the samples are split: 'scenes' (test scenes unseen in "
                   "training, sequence-grouped) or 'in-scene' (test = later frames of the "
                   "LLVIP scene the network trains on) [default: scenes]")
    p.add_argument("--size", default="240x320", help="HxW to train and evaluate at")
    p.add_argument("--width", type=float, default=0.125)
    p.add_argument("--epochs", type=int, default=40)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--patience", type=int, default=None,
                   help="early-stopping patience [default: that of sedift train]")
    p.add_argument("--checkpoint", choices=("best", "last"), default="best",
                   help="evaluate best.pt (the default, what a user evaluates) or last.pt")
    p.add_argument("--out", type=pathlib.Path, default=None,
                   help="work folder (default: a temporary one, removed at the end)")
    p.add_argument("--judge", type=pathlib.Path, default=None, metavar="CHECKPOINT",
                   help="train nothing: judge this checkpoint of a run trained by hand "
                   "(sedift train) on the test split of --data, at --size")
    args = p.parse_args()
    if args.list:
        for name, overrides in VARIANTS.items():
            print(f"{name}: {overrides or 'the defaults of sedift train'}")
        return 0
    names = [v.strip() for v in args.variants.split(",") if v.strip()]
    unknown = [v for v in names if v not in VARIANTS]
    if unknown:
        p.error(f"unknown variants {unknown}; see --list")
    work = args.out or pathlib.Path(tempfile.mkdtemp(prefix="bench-real-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        if args.data is not None:
            data = args.data
        elif not SAMPLES.is_dir():
            print(f"no samples at {SAMPLES}; pass --data", file=sys.stderr)
            return 1
        else:
            data = make_samples_dataset(work / "data", args.split)
        if args.oracles:
            size_hw = tuple(int(v) for v in args.size.split("x"))
            print(oracles(data, (size_hw[0], size_hw[1])), flush=True)
        if args.judge is not None:
            size_hw = tuple(int(v) for v in args.size.split("x"))
            r = {**trained_by_hand(args.judge),
                 **judge_checkpoint(args.judge, data, work / "judge", (size_hw[0], size_hw[1]),
                                    args.judge.parent.name)}
            print(target_table(r) + plain_table(r["plain"]), flush=True)
            (work / "judge.json").write_text(json.dumps(r, indent=1))
            return 0
        print(f"size {args.size}, width {args.width}, {args.epochs} epochs, "
              f"{args.threads} thread(s), seed {args.seed}\n")
        results = []
        for name in names:
            r = run_variant(name, data, work, args)
            results.append(r)
            print(target_table(r) + plain_table(r["plain"]), flush=True)
            (work / f"{name}.json").write_text(json.dumps(r, indent=1))
    finally:
        if args.out is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
