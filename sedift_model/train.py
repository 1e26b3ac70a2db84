"""Training: ``train(config) -> TrainResult`` (what ``sedift train`` runs).

One epoch = one pass over the training split (shuffled per epoch from the seed), then a
validation pass: masked L1 of every validation image (in the [-1, 1] units of the paper's table,
and in the target's unit: °C, gray levels or counts), averaged over images, overall and per
category, and with ``monitor="sift"`` the validation predictions' correct SIFT matches. The run
folder gets:

- ``config.json``: the resolved config, device, world size, normalisation, versions;
- ``metrics.csv``: one row per epoch (rewritten atomically each epoch);
- ``loss_curve.png``: training and validation L1 per epoch;
- ``last.pt``: full state after every epoch (weights, optimisers, RNG, early-stopping state),
  what ``resume=True`` continues from, exactly;
- ``best.pt``: weights, config and normalisation of the epoch with the best monitored value
  (``TrainConfig.monitor``: the most correct validation SIFT matches, ties to the lower L1, or
  the lowest validation L1).

Early stopping: stop after ``patience`` epochs without a new best monitored value (0 disables
it), but never after fewer than ``patience_steps`` optimiser steps without one
(:meth:`TrainConfig.patience_epochs`: on 30 training pairs an epoch is 8 steps; the default
recipe on new frames of a seen real scene matched no better than the gray image at epoch 40,
2.6x better at epoch 120 and 8.7x better at epoch 375), at most ``epochs`` epochs; with
``monitor="sift"`` an epoch whose validation L1 is the lowest yet also resets the count (the
SIFT counts of a small validation set are noisy: on the synthetic demo the run stopped at epoch
20 while the validation L1 was still falling, 5.4 -> 2.4 °C). Optimiser Adam (betas 0.9, 0.999)
with L2 regularisation (``weight_decay``); the loss is ``alpha * L1 + gamma * gradient L1 [+
beta * GAN]``; with ``loss="l1+cgan"`` the PatchGAN discriminator is trained alternately
(pix2pix: D on real and detached fake pairs, then G). One run's state and epoch:
:class:`sedift_model._trainer.Trainer`; the DDP plumbing: :mod:`sedift_model._distributed`.

Under ``torchrun`` (``WORLD_SIZE`` > 1) the generator is wrapped in DistributedDataParallel
(gloo on CPU, nccl on CUDA); each rank takes its share of every epoch; validation sums are
all-reduced, so every rank takes the same early-stopping decision; rank 0 writes the files.
On CPU a run is deterministic for a seed (same thread count).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch import nn

from sedift_data.errors import CheckpointError
from sedift_model import _distributed as ddp
from sedift_model import _run_files
from sedift_model._trainer import Trainer
from sedift_model.checkpoint import read_checkpoint, save_checkpoint
from sedift_model.config import RESUME_FIXED_FIELDS, TrainConfig
from sedift_model.data import Normalisation

__all__ = ["TrainResult", "train"]

logger = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class TrainResult:
    """The outcome of :func:`train`.

    Attributes:
        run_dir: The run folder.
        epochs: Last finished epoch (1-based; counts resumed epochs too).
        best_epoch: Epoch with the lowest validation L1.
        best_val_l1: That L1, in [-1, 1] units.
        stopped_early: True when early stopping ended the run before ``config.epochs``.
        history: One metrics dict per epoch (the rows of ``metrics.csv``).
        val_split: The split validated on (``"train"`` when the requested one was empty).
        device: The torch device trained on.
        world_size: Number of DDP processes.
        rank: This process's DDP rank (0 without DDP); only rank 0 writes files.
        normalisation: The input/target normalisation used.
        network: The trained network (last epoch, not best; unwrapped from DDP).
    """

    run_dir: Path
    epochs: int
    best_epoch: int | None
    best_val_l1: float | None
    stopped_early: bool
    history: list[dict[str, Any]]
    val_split: str
    device: str
    world_size: int
    rank: int
    normalisation: Normalisation
    network: nn.Module = field(repr=False, compare=False)

    @property
    def best_path(self) -> Path:
        """``RUN/best.pt``."""
        return self.run_dir / "best.pt"

    @property
    def last_path(self) -> Path:
        """``RUN/last.pt``."""
        return self.run_dir / "last.pt"

    @property
    def metrics_path(self) -> Path:
        """``RUN/metrics.csv``."""
        return self.run_dir / "metrics.csv"


def _check_resume(config: TrainConfig, data: dict[str, Any], path: Path) -> None:
    saved = data.get("config") or {}
    current = config.to_dict()
    changed = [
        f"{name}: {saved.get(name)!r} -> {current[name]!r}"
        for name in RESUME_FIXED_FIELDS
        if saved.get(name) != current[name]
    ]
    if changed:
        raise CheckpointError(
            "cannot resume with a different "
            + "; ".join(changed)
            + " (start a new run with another --out)",
            path=path,
        )


def _lowest_l1_yet(val_l1: float, history: list[dict[str, Any]]) -> bool:
    """Whether ``val_l1`` is finite and below every earlier epoch's validation L1."""
    earlier = [float(r["val_l1"]) for r in history if math.isfinite(float(r["val_l1"]))]
    return math.isfinite(val_l1) and (not earlier or val_l1 < min(earlier))


def train(
    config: TrainConfig,
    *,
    progress: bool | None = None,
    on_epoch: Callable[[dict[str, Any]], None] | None = None,
) -> TrainResult:
    """Train a Se-DIFT network as ``config`` says (see the module docstring).

    Args:
        config: The run's configuration.
        progress: A tqdm bar per epoch on rank 0: None = only when stderr is a terminal (a
            log file gets the per-epoch lines of ``on_epoch`` alone), True = always,
            False = never (:mod:`sedift_data.progress`).
        on_epoch: Called on rank 0 with each epoch's metrics row after it is saved.

    Returns:
        The :class:`TrainResult`.

    Raises:
        InputNotFoundError, ShardSchemaError, DatasetError: Unusable dataset (no train
            samples, unknown validation split).
        CheckpointError: ``out`` already holds a run and ``resume`` is False; ``resume`` is True
            but ``out/last.pt`` is missing, bad, or from a different configuration.
        InputNotFoundError, CheckpointError: A bad ``vgg16`` file.
        ValueError: CUDA requested but unavailable.
    """
    if config.threads > 0:
        torch.set_num_threads(config.threads)
    run_dir = Path(config.out)
    last = run_dir / "last.pt"
    saved: dict[str, Any] | None = None
    if config.resume:
        saved = read_checkpoint(last, map_location="cpu")
        _check_resume(config, saved, last)
    elif last.exists():
        raise CheckpointError(
            "the run folder already holds a run (last.pt); pass --resume to continue it or "
            "choose another --out",
            path=run_dir,
        )
    trainer = Trainer(config, progress=progress, saved=saved)
    try:
        return _run(trainer, on_epoch)
    finally:
        ddp.teardown_distributed(trainer.dist)


def _run(trainer: Trainer, on_epoch: Callable[[dict[str, Any]], None] | None) -> TrainResult:
    config = trainer.config
    run_dir = trainer.run_dir
    last = trainer.last_path
    progress = trainer.progress
    main = trainer.dist.main
    if main:
        run_dir.mkdir(parents=True, exist_ok=True)
        _run_files.write_config_json(
            run_dir / "config.json",
            config,
            device=str(trainer.device),
            world_size=trainer.dist.world_size,
            normalisation=trainer.norm,
            counts={"train": len(trainer.train_set), "val": len(trainer.val_set)},
            val_split=trainer.val_split,
        )
    stopped_early = False
    best_row = next((r for r in progress.history if r.get("epoch") == progress.best_epoch), None)
    if best_row is not None:
        # the best epoch's score by this version's rule (a run resumed from an older version
        # may have saved a score on another scale)
        progress.best_score = trainer.score(best_row)
    steps_per_epoch = len(trainer.train_loader)
    patience = config.patience_epochs(steps_per_epoch)
    if patience != config.patience:
        logger.info("early stopping after %d epochs without progress (%d steps per epoch, "
                    "patience_steps %d)", patience, steps_per_epoch, config.patience_steps)
    if trainer.start_epoch >= config.epochs:
        logger.info("run already has %d epochs (>= %d)", trainer.start_epoch, config.epochs)
    elif patience and progress.bad_epochs >= patience:
        stopped_early = True
    for epoch in range(trainer.start_epoch + 1, config.epochs + 1):
        if stopped_early:
            break
        started = time.perf_counter()
        row: dict[str, Any] = {"epoch": epoch, **trainer.train_epoch(epoch)}
        row.update(trainer.validate())
        val_l1 = row["val_l1"]
        score = trainer.score(row)
        improved = math.isfinite(score) and (
            progress.best_score is None or score < progress.best_score
        )
        if improved:
            progress.best_val_l1, progress.best_epoch, progress.bad_epochs = val_l1, epoch, 0
            progress.best_score = score
        elif config.monitor != "l1" and _lowest_l1_yet(val_l1, progress.history):
            progress.bad_epochs = 0  # still learning: the patience waits for the L1 too
        else:
            progress.bad_epochs += 1
        row["improved"] = int(improved)
        row["lr"] = config.lr
        row["seconds"] = round(time.perf_counter() - started, 3)
        progress.history.append(row)
        payload = trainer.payload(epoch, full=True)  # collective under DDP: all ranks
        if main:
            save_checkpoint(last, payload)
            if improved:
                save_checkpoint(run_dir / "best.pt", trainer.payload(epoch, full=False))
            _run_files.write_metrics_csv(run_dir / "metrics.csv", progress.history)
            _run_files.plot_loss_curve(
                run_dir / "loss_curve.png", progress.history, val_split=trainer.val_split
            )
            if on_epoch is not None:
                on_epoch(row)
        logger.info(
            "epoch %d: train L1 %.4f, val L1 %.4f%s",
            epoch,
            row["train_l1"],
            val_l1,
            " (best)" if improved else "",
        )
        if patience and progress.bad_epochs >= patience:
            stopped_early = epoch < config.epochs
            break
    last_epoch = progress.history[-1]["epoch"] if progress.history else trainer.start_epoch
    return TrainResult(
        run_dir=run_dir,
        epochs=int(last_epoch),
        best_epoch=progress.best_epoch,
        best_val_l1=progress.best_val_l1,
        stopped_early=stopped_early,
        history=list(progress.history),
        val_split=trainer.val_split,
        device=str(trainer.device),
        world_size=trainer.dist.world_size,
        rank=trainer.dist.rank,
        normalisation=trainer.norm,
        network=trainer.net,
    )
