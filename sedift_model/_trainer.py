"""The state of one training run and its epoch: what :func:`sedift_model.train.train` drives.

Set-up happens in the constructor, in a fixed order (device and process group, data and
normalisation, models and optimisers, DDP wrapping), so every attribute exists once the object
does. One epoch (:meth:`Trainer.train_epoch`) is a pass over the training split with the loss
``alpha * L1 + gamma * gradient L1 + beta * cGAN`` (see :mod:`sedift_model.losses`); the
PatchGAN, when used, is trained alternately (pix2pix: D on real and detached fake pairs, then G).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

import sedift_data
from sedift_data import tqdm_disable
from sedift_data.errors import CheckpointError, DatasetError
from sedift_model import _distributed as ddp
from sedift_model import _run_files
from sedift_model.checkpoint import RunProgress, training_payload
from sedift_model.config import TrainConfig
from sedift_model.data import (
    EpochSampler,
    Normalisation,
    SediftDataset,
    dataset_thermal_unit,
    require_weather,
)
from sedift_model.discriminator import build_discriminator
from sedift_model.evaluate.items import stretch_to_uint8
from sedift_model.evaluate.matching import match_images
from sedift_model.losses import gan_loss, masked_gradient_l1, masked_l1, per_image_masked_l1
from sedift_model.vgg import load_vgg16_encoder

__all__ = ["Trainer", "resolve_device"]

logger = logging.getLogger(__name__)

Loader = torch.utils.data.DataLoader[dict[str, Any]]


def resolve_device(name: str) -> torch.device:
    """``"auto"`` -> CUDA when available, else CPU; refuses CUDA where there is none."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} requested but CUDA is not available")
    return torch.device(name)


def _loader(dataset: SediftDataset, sampler: Any, *, batch_size: int, workers: int, seed: int,
            pin_memory: bool) -> Loader:
    # an explicit generator keeps the DataLoader from drawing on the global RNG (which drives
    # dropout), so a resumed run sees the same random numbers as an uninterrupted one
    return torch.utils.data.DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=sampler,
        num_workers=workers,
        persistent_workers=workers > 0,
        pin_memory=pin_memory,
        generator=torch.Generator().manual_seed(seed),
    )


def _sift_counts(pred: np.ndarray, target: np.ndarray, valid: np.ndarray) -> tuple[int, int]:
    """(correct, matches) of SIFT matching predictions against targets, the evaluation's
    protocol (:func:`sedift_model.evaluate.match_images`); (B, 1, H, W) arrays."""
    correct = matches = 0
    for p, t, v in zip(pred[:, 0], target[:, 0], valid[:, 0], strict=True):
        if not v.any():
            continue
        m = match_images(stretch_to_uint8(p, v, stretch=True),
                         stretch_to_uint8(t, v, stretch=True), feature="sift", valid=v)
        correct += int(m.correct.sum())
        matches += len(m)
    return correct, matches


def _set_requires_grad(module: nn.Module, flag: bool) -> None:
    for param in module.parameters():
        param.requires_grad_(flag)


class Trainer:
    """One run: data, models, optimisers, early-stopping state.

    Args:
        config: The run's configuration.
        progress: A tqdm bar per epoch on rank 0 (:func:`sedift_data.tqdm_disable`: None =
            where stderr is a terminal, True = always, False = never).
        saved: A ``last.pt`` dict to resume from (its normalisation is reused), or None.
    """

    def __init__(self, config: TrainConfig, *, progress: bool | None,
                 saved: dict[str, Any] | None = None) -> None:
        self.config = config
        self.progress_bar = progress
        self.device = resolve_device(config.device)
        self.dist = ddp.setup_distributed(self.device)
        self.on_cuda = self.device.type == "cuda"
        if self.on_cuda and self.dist.world_size > 1:
            self.device = torch.device("cuda", self.dist.local_rank)
        if self.device.type == "cuda" and self.device.index is not None:
            torch.cuda.set_device(self.device)
        self.amp = bool(config.amp and self.on_cuda)
        if config.amp and not self.amp:
            logger.warning("--amp needs CUDA; training in float32 on %s", self.device)
        self.run_dir = Path(config.out)
        self.progress = RunProgress()
        self.start_epoch = 0
        self._open_data(None if saved is None else saved["normalisation"])
        self._build_models()
        if saved is not None:
            self._restore(saved)
        self.model: nn.Module = self.net
        if self.dist.world_size > 1:
            ids = [self.dist.local_rank] if self.on_cuda else None
            self.model = nn.parallel.DistributedDataParallel(self.net, device_ids=ids)
            if self.disc is not None:
                ddp.broadcast_parameters(self.disc, self.dist)

    @property
    def last_path(self) -> Path:
        """``RUN/last.pt``."""
        return self.run_dir / "last.pt"

    # --- set-up -----------------------------------------------------------------------------

    def _open_data(self, saved_norm: dict[str, Any] | None) -> None:
        cfg = self.config
        full = sedift_data.open_dataset(cfg.data)
        train_view = full.select(split="train")
        if len(train_view) == 0:
            raise DatasetError("the dataset has no 'train' samples", path=cfg.data)
        if cfg.arch == "augmented":
            require_weather(full, path=cfg.data)
        try:
            val_view = full.select(split=cfg.val_split)
        except ValueError as err:
            raise DatasetError(str(err), path=cfg.data) from None
        self.val_split = cfg.val_split
        if len(val_view) == 0:
            logger.warning(
                "%s: split %r is empty; validating (and early stopping) on the training "
                "samples without augmentation", cfg.data, cfg.val_split)
            val_view, self.val_split = train_view, "train"
        self.thermal_unit = dataset_thermal_unit(full)
        if saved_norm is not None:
            self.norm = Normalisation.from_dict(saved_norm)
        else:
            self.norm = cfg.fit_normalisation(train_view, self.thermal_unit)
        self.train_set = SediftDataset(train_view, self.norm, size=cfg.size, augment=cfg.augment,
                                       seed=cfg.seed, cache=cfg.cache)
        self.val_set = SediftDataset(val_view, self.norm, size=cfg.size, cache=cfg.cache)
        self.categories = sorted(set(self.val_set.categories))
        self.sampler = EpochSampler(len(self.train_set), seed=cfg.seed, rank=self.dist.rank,
                                    world_size=self.dist.world_size)
        self.train_loader = _loader(self.train_set, self.sampler, batch_size=cfg.batch_size,
                                    workers=cfg.workers, seed=cfg.seed, pin_memory=self.on_cuda)
        val_indices = list(range(self.dist.rank, len(self.val_set), self.dist.world_size))
        self.val_loader = _loader(self.val_set, val_indices, batch_size=cfg.batch_size,
                                  workers=cfg.workers, seed=cfg.seed, pin_memory=self.on_cuda)

    def _build_models(self) -> None:
        cfg = self.config
        torch.manual_seed(cfg.seed)
        self.net = cfg.network_config().build()
        if cfg.vgg16 is not None and not cfg.resume:
            load_vgg16_encoder(self.net, cfg.vgg16)
        self.net.to(self.device)
        lr = float(cfg.lr) if cfg.lr is not None else 1e-4  # resolved by TrainConfig
        self.opt = torch.optim.Adam(self.net.parameters(), lr=lr, weight_decay=cfg.weight_decay)
        self.disc: nn.Module | None = None
        self.disc_opt: torch.optim.Optimizer | None = None
        if cfg.uses_gan:
            self.disc = build_discriminator(base_channels=cfg.disc_channels).to(self.device)
            self.disc_opt = torch.optim.Adam(self.disc.parameters(), lr=lr,
                                             weight_decay=cfg.weight_decay)
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.amp)
        # distinct dropout streams per rank; the same for a given seed and rank
        torch.manual_seed(cfg.seed * 1000 + self.dist.rank + 1)

    def _restore(self, data: dict[str, Any]) -> None:
        self.net.load_state_dict(data["state_dict"])
        self.opt.load_state_dict(data["optimizer"])
        if self.disc is not None and self.disc_opt is not None:
            if data.get("discriminator") is None:
                raise CheckpointError("checkpoint has no discriminator", path=self.last_path)
            self.disc.load_state_dict(data["discriminator"])
            self.disc_opt.load_state_dict(data["disc_optimizer"])
        if data.get("scaler"):
            self.scaler.load_state_dict(data["scaler"])
        rng = data.get("rng") or {}
        ranks = rng.get("ranks") or []
        state = ranks[self.dist.rank] if self.dist.rank < len(ranks) else rng.get("torch")
        if state is not None:
            torch.set_rng_state(state)
        if self.on_cuda and rng.get("cuda") is not None:
            torch.cuda.set_rng_state(rng["cuda"])
        self.start_epoch = int(data["epoch"])
        self.progress = RunProgress.from_checkpoint(data)

    # --- one epoch --------------------------------------------------------------------------

    def _autocast(self) -> Any:
        return torch.autocast("cuda", dtype=torch.float16, enabled=self.amp)

    def train_epoch(self, epoch: int) -> dict[str, float]:
        """One pass over the training split; returns the mean losses of the epoch."""
        from tqdm.auto import tqdm

        cfg = self.config
        self.sampler.set_epoch(epoch)
        self.model.train()
        if self.disc is not None:
            self.disc.train()
        sums = torch.zeros(6, dtype=torch.float64, device=self.device)  # loss l1 grad g d n
        # disable=None: a bar only where stderr is a terminal, no redraws in a log file
        disable = tqdm_disable(self.progress_bar if self.dist.main else False)
        bar = tqdm(self.train_loader, desc=f"epoch {epoch}/{cfg.epochs}", leave=False,
                   unit="batch", disable=disable)
        for batch in bar:
            x = batch["input"].to(self.device, non_blocking=True)
            y = batch["target"].to(self.device, non_blocking=True)
            m = batch["mask"].to(self.device, non_blocking=True)
            w = batch["weather"].to(self.device, non_blocking=True)
            with self._autocast():
                pred = self.model(x, w)
            loss_d = torch.zeros((), device=self.device)
            if self.disc is not None:
                loss_d = self._discriminator_step(x, y, m, pred)
            self.opt.zero_grad(set_to_none=True)
            with self._autocast():
                pred32 = pred.float()
                l1 = masked_l1(pred32, y, m)
                grad = masked_gradient_l1(pred32, y, m) if cfg.gamma > 0 else torch.zeros_like(l1)
                loss = cfg.alpha * l1 + cfg.gamma * grad
                loss_g = torch.zeros((), device=self.device)
                if self.disc is not None:
                    _set_requires_grad(self.disc, False)
                    loss_g = gan_loss(self.disc(torch.cat([x, pred * m], 1)), real=True)
                    loss = loss + cfg.beta * loss_g
            self.scaler.scale(loss).backward()
            self.scaler.step(self.opt)
            self.scaler.update()
            n = x.shape[0]
            sums += torch.tensor(
                [v * n for v in (loss.item(), l1.item(), grad.item(), loss_g.item(),
                                 loss_d.item())] + [n],
                dtype=torch.float64, device=self.device)
            bar.set_postfix(loss=f"{sums[0].item() / sums[5].item():.4f}")
        bar.close()
        if self.disc is not None:
            ddp.broadcast_buffers(self.disc, self.dist)
        sums = ddp.all_reduce(sums, self.dist)
        count = max(sums[5].item(), 1.0)
        out = {"train_loss": sums[0].item() / count, "train_l1": sums[1].item() / count}
        if cfg.gamma > 0:
            out["train_grad_l1"] = sums[2].item() / count
        if self.disc is not None:
            out["train_gan_g"] = sums[3].item() / count
            out["train_gan_d"] = sums[4].item() / count
        return out

    def _discriminator_step(self, x: torch.Tensor, y: torch.Tensor, m: torch.Tensor,
                            pred: torch.Tensor) -> torch.Tensor:
        assert self.disc is not None and self.disc_opt is not None  # for type checkers
        _set_requires_grad(self.disc, True)
        self.disc_opt.zero_grad(set_to_none=True)
        with self._autocast():
            fake = torch.cat([x, pred.detach() * m], 1)
            real = torch.cat([x, y * m], 1)
            loss_d = 0.5 * (gan_loss(self.disc(fake), real=False)
                            + gan_loss(self.disc(real), real=True))
        self.scaler.scale(loss_d).backward()
        ddp.average_gradients(self.disc, self.dist)
        self.scaler.step(self.disc_opt)
        return loss_d.detach()

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """Masked L1 of every validation image, averaged overall and per category."""
        self.model.eval()
        n_cat = len(self.categories)
        sums = torch.zeros(2 * n_cat, dtype=torch.float64, device=self.device)
        sift = torch.zeros(2, dtype=torch.float64, device=self.device)  # correct, matches
        for batch in self.val_loader:
            x = batch["input"].to(self.device)
            with self._autocast():
                pred = self.net(x, batch["weather"].to(self.device))
            l1, n_valid = per_image_masked_l1(
                pred.float(), batch["target"].to(self.device), batch["mask"].to(self.device))
            if self.config.monitor == "sift":
                sift += torch.tensor(_sift_counts(pred.float().cpu().numpy(),
                                                  batch["target"].numpy(),
                                                  batch["mask"].numpy() > 0.5),
                                     dtype=torch.float64, device=self.device)
            for value, n, category in zip(l1.tolist(), n_valid.tolist(), batch["category"],
                                          strict=True):
                if n > 0:  # an image without valid pixels says nothing
                    k = self.categories.index(category)
                    sums[k] += value
                    sums[n_cat + k] += 1
        sums = ddp.all_reduce(sums, self.dist)
        totals, counts = sums[:n_cat], sums[n_cat:]
        overall = (totals.sum() / counts.sum()).item() if counts.sum() > 0 else math.nan
        unit = self.norm.target_unit_key  # c (°C), intensity, counts, or gray
        out = {"val_l1": overall, f"val_l1_{unit}": overall * self.norm.unit_to_target_scale}
        for k, category in enumerate(self.categories):
            c = counts[k].item()
            out[f"val_l1_{category}"] = totals[k].item() / c if c else math.nan
        if self.config.monitor == "sift":
            sift = ddp.all_reduce(sift, self.dist)
            out["val_sift_correct"] = sift[0].item()
            out["val_sift_share"] = sift[0].item() / sift[1].item() if sift[1] > 0 else 0.0
        return out

    def score(self, row: dict[str, Any]) -> float:
        """The monitored score of a metrics row, lower is better (``TrainConfig.monitor``):
        the validation L1, or minus the validation SIFT correct matches plus the L1 / 1000
        (which only breaks ties: the L1 is below 1)."""
        if self.config.monitor == "sift":
            return -float(row["val_sift_correct"]) + 1e-3 * float(row["val_l1"])
        return float(row["val_l1"])

    # --- saving -----------------------------------------------------------------------------

    def payload(self, epoch: int, *, full: bool) -> dict[str, Any]:
        """The checkpoint dict: ``full`` for ``last.pt`` (collective under DDP)."""
        resume_state = None
        if full:
            state = torch.get_rng_state()
            resume_state = {
                "optimizer": self.opt.state_dict(),
                "discriminator": None if self.disc is None else self.disc.state_dict(),
                "disc_optimizer": None if self.disc_opt is None else self.disc_opt.state_dict(),
                "scaler": self.scaler.state_dict() if self.amp else None,
                "rng": {
                    "torch": state,
                    "ranks": ddp.gather_objects(state, self.dist),
                    "cuda": torch.cuda.get_rng_state() if self.on_cuda else None,
                },
            }
        return training_payload(
            network=self.config.network_config(),
            state_dict=self.net.state_dict(),
            epoch=epoch,
            config=self.config,
            normalisation=self.norm,
            run_progress=self.progress,
            versions=_run_files.versions(),
            resume_state=resume_state,
        )
