"""``sedift train DATA --out RUN``: train the Se-DIFT network on a dataset's shards."""

from __future__ import annotations

import math
import os
import pathlib
from typing import Any

import click

from sedift_cli._options import DEVICE, NO_PROGRESS
from sedift_cli._types import NumberTuple
from sedift_model.choices import ARCHS, HEADS


@click.command()
@click.argument("data", type=click.Path(path_type=pathlib.Path, file_okay=False))
@click.option(
    "--out",
    "out",
    type=click.Path(path_type=pathlib.Path, file_okay=False),
    required=True,
    help="Run folder: metrics.csv, config.json, loss_curve.png, best.pt, last.pt.",
)
@click.option(
    "--direction",
    type=click.Choice(["rgb2thermal", "thermal2rgb"]),
    default="rgb2thermal",
    show_default=True,
    help="Predict thermal (°C) from the gray RGB image, or the gray image from thermal.",
)
@click.option(
    "--arch",
    type=click.Choice(ARCHS),
    default="regular",
    show_default=True,
    help="'augmented' fuses the 72-hour air-temperature history into the coding.",
)
@click.option(
    "--loss",
    type=click.Choice(["l1", "l1+cgan"]),
    default="l1",
    show_default=True,
    help="Masked L1 only, or L1 plus the PatchGAN conditional-GAN term.",
)
@click.option("--epochs", type=int, default=200, show_default=True, help="Maximum epochs.")
@click.option(
    "--patience",
    type=int,
    default=10,
    show_default=True,
    help="Stop after this many epochs without progress: a better --monitor value or, with "
    "--monitor sift, a new lowest validation L1 (0 = never stop early).",
)
@click.option(
    "--patience-steps",
    type=int,
    default=1000,
    show_default=True,
    help="Never stop early after fewer optimiser steps than this without progress: on a small "
    "training split (an epoch of a few steps) the patience grows to "
    "ceil(N / steps per epoch) epochs (0 = --patience epochs only).",
)
@click.option(
    "--batch-size",
    type=int,
    default=4,
    show_default=True,
    help="Samples per optimiser step (per process under torchrun).",
)
@click.option(
    "--lr",
    type=float,
    default=None,
    help="Adam learning rate [default: the paper's 1e-4 at --width 1.0, min(1e-3, 1e-4/width) "
    "for narrower networks].",
)
@click.option(
    "--weight-decay",
    type=float,
    default=1e-5,
    show_default=True,
    help="L2 regularisation coefficient.",
)
@click.option(
    "--alpha", type=float, default=100.0, show_default=True, help="Weight of the L1 term."
)
@click.option(
    "--beta",
    type=float,
    default=1.0,
    show_default=True,
    help="Weight of the cGAN term (with --loss l1+cgan).",
)
@click.option(
    "--gamma",
    type=float,
    default=0.0,
    show_default=True,
    help="Weight of the gradient-L1 term (image gradients of prediction vs target), which "
    "rewards sharp edges (0 = the paper's loss; 100 = as heavy as the L1 term).",
)
@click.option(
    "--disc-channels",
    type=int,
    default=64,
    show_default=True,
    help="Width of the PatchGAN's first conv (64 = pix2pix; with --loss l1+cgan).",
)
@click.option(
    "--monitor",
    type=click.Choice(["l1", "sift"]),
    default="sift",
    show_default=True,
    help="What picks best.pt and drives early stopping: the validation L1, or the validation "
    "predictions' correct SIFT matches against their targets (the evaluation's protocol).",
)
@click.option(
    "--normalise",
    type=click.Choice(["auto", "fixed", "per-image"]),
    default="auto",
    show_default=True,
    help="'fixed': the paper's mapping (input mean-normalised, target from --target-range); "
    "'per-image': input and target standardised per image (8-bit AGC thermal, whose gain "
    "changes per image); 'auto': per-image for intensity thermal, fixed for °C.",
)
@click.option(
    "--size",
    type=NumberTuple(2, kind=int, seps="x*", metavar="HxW", positive=True),
    default=None,
    help="Down-scale samples to HxW (e.g. 96x128 or 240x320) for CPU runs [default: as stored].",
)
@click.option(
    "--width",
    type=float,
    default=1.0,
    show_default=True,
    help="Channel multiplier: 1.0 is the paper's network (42.8 M parameters), 0.125 a "
    "CPU-friendly one.",
)
@click.option(
    "--dropout",
    type=float,
    default=0.1,
    show_default=True,
    help="Dropout on the coding and after each decoder stage.",
)
@click.option(
    "--skip-dropout",
    type=float,
    default=0.5,
    show_default=True,
    help="Dropout on the skip connections (the paper: much higher than elsewhere).",
)
@click.option(
    "--head",
    type=click.Choice(HEADS),
    default="direct",
    show_default=True,
    help="Output head: 'direct' (the paper's 1x1 conv and tanh) or 'affine' (a smooth gain "
    "and offset applied to the input image, so the prediction keeps the input's edges).",
)
@click.option(
    "--target-range",
    type=NumberTuple(2, metavar="LO,HI"),
    default=None,
    help="Target values mapped to -1..1 with --normalise fixed [default: from the data's "
    "thermal unit: -20,60 °C, 0,255 intensity; 0,255 for gray].",
)
@click.option("--no-augment", is_flag=True, help="Train without rotation/shift/scale/flip.")
@click.option(
    "--workers",
    type=int,
    default=0,
    show_default=True,
    help="DataLoader worker processes (0 = load in the training process).",
)
@click.option(
    "--threads",
    type=int,
    default=0,
    show_default=True,
    help="Torch CPU threads (0 = the CPUs this process may use, from its affinity mask and "
    "cgroup quota, divided among torchrun's local processes; 1 is often faster on a busy "
    "machine).",
)
@click.option(
    "--cache/--no-cache",
    default=None,
    help="Keep decoded, down-scaled samples in memory [default: when they fit in 512 MiB].",
)
@DEVICE
@click.option("--amp", is_flag=True, help="Mixed precision (float16) on CUDA.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed (deterministic on CPU).")
@click.option(
    "--vgg-weights",
    "--vgg16",
    "vgg16",
    type=click.Path(path_type=pathlib.Path, dir_okay=False),
    default=None,
    help="Local torchvision-format VGG16 state dict (e.g. vgg16-397923af.pth) to initialise "
    "the encoder; a narrower --width takes each layer's leading filters. Nothing is "
    "downloaded.",
)
@click.option(
    "--val-split",
    default="val",
    show_default=True,
    help="Split to validate and early-stop on (train is used when it is empty).",
)
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last.pt.")
@NO_PROGRESS
@click.option("--quiet", is_flag=True, help="No progress bar and no per-epoch lines.")
def train(data: pathlib.Path, out: pathlib.Path, **options: Any) -> None:
    """Train the Se-DIFT network on DATA (a folder from `sedift-data build-dataset`).

    Writes RUN/metrics.csv (per-epoch losses, validation L1 overall and per category),
    RUN/config.json, RUN/loss_curve.png, RUN/best.pt and RUN/last.pt. Under torchrun
    (e.g. `torchrun --nproc_per_node 2 $(which sedift) train ...`) it trains with
    DistributedDataParallel.

    Example (a small CPU run): sedift train data/ --out runs/aug --arch augmented
    --width 0.125 --size 96x128 --epochs 20 --lr 1e-3
    """
    from sedift_model import TrainConfig
    from sedift_model.train import train as run_training

    quiet = options.pop("quiet")
    progress = options.pop("progress")  # False (--no-progress), or None: on a terminal only
    if quiet:
        progress = False
    augment = not options.pop("no_augment")
    if options.get("threads") == 0:  # torch's own default is the host's core count
        from sedift_data import available_cpus

        local = max(1, int(os.environ.get("LOCAL_WORLD_SIZE", "1")))
        options["threads"] = max(1, available_cpus() // local)
    try:
        config = TrainConfig(data=data, out=out, augment=augment, **options)
    except ValueError as err:
        raise click.UsageError(str(err)) from None

    # the target's unit follows the dataset's thermal_unit (°C, gray levels, counts)
    units = {"val_l1_c": "°C", "val_l1_gray": "gray levels", "val_l1_intensity": "gray levels",
             "val_l1_counts": "counts"}
    unit = "°C" if config.direction == "rgb2thermal" else "gray levels"

    def on_epoch(row: dict[str, Any]) -> None:
        nonlocal unit
        if quiet:
            return
        key = next((k for k in units if k in row), None)
        unit = units[key] if key else unit
        in_units = f" ({row[key]:.2f} {unit})" if key else ""
        sift = (f"  val SIFT correct {row['val_sift_correct']:.0f}"
                if "val_sift_correct" in row else "")
        mark = "  *best" if row.get("improved") else ""
        click.echo(
            f"epoch {row['epoch']:3d}  train loss {row['train_loss']:.4f}  "
            f"val L1 {row['val_l1']:.4f}{in_units}{sift}{mark}"
        )

    result = run_training(config, progress=progress, on_epoch=on_epoch)
    if result.best_val_l1 is None or not math.isfinite(result.best_val_l1):
        best = "no validation result"
    else:
        scale = result.normalisation.unit_to_target_scale
        unit = result.normalisation.target_unit_label
        by = "most val SIFT matches" if config.monitor == "sift" else "lowest val L1"
        best = (
            f"best.pt = epoch {result.best_epoch} ({by}; its val L1 {result.best_val_l1:.4f}, "
            f"{result.best_val_l1 * scale:.2f} {unit})"
        )
    if result.rank != 0:
        return
    how = "stopped early" if result.stopped_early else "finished"
    where = result.device + (f" x{result.world_size}" if result.world_size > 1 else "")
    note = ""
    if result.val_split != config.val_split:
        note = f" (validated on {result.val_split}: split {config.val_split!r} is empty)"
    click.echo(f"{how} after epoch {result.epochs} on {where}; {best}{note}")
    click.echo(f"run: {result.run_dir}  (best.pt, last.pt, metrics.csv, loss_curve.png)")
