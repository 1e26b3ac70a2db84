"""Tiny deterministic fixtures for the model's tests (and for users' own tests).

Builds on ``sedift_data.testing.write_tiny_dataset``: an untrained but complete checkpoint
over a tiny dataset, so that prediction and evaluation can be exercised in a second.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import torch

from sedift_data import open_dataset
from sedift_model.checkpoint import save_checkpoint
from sedift_model.choices import Arch, Head
from sedift_model.config import TrainConfig
from sedift_model.data import dataset_thermal_unit

__all__ = ["write_untrained_checkpoint"]


def write_untrained_checkpoint(
    data: str | os.PathLike[str],
    run: str | os.PathLike[str],
    *,
    arch: Arch = "regular",
    direction: Literal["rgb2thermal", "thermal2rgb"] = "rgb2thermal",
    width: float = 0.0625,
    size_hw: tuple[int, int] | None = None,
    seed: int = 0,
    head: Head = "direct",
) -> Path:
    """Write ``run/best.pt``: a freshly initialised network with the dataset's normalisation.

    Args:
        data: A dataset folder (e.g. from ``write_tiny_dataset``); its train split sets the
            input normalisation, exactly as ``sedift train`` computes it.
        run: Run folder to create.
        arch: Network architecture.
        direction: Prediction direction.
        width: Channel multiplier (small: CPU-fast).
        size_hw: Training size recorded in the config (None: as stored).
        seed: Torch seed of the initialisation.
        head: The network's output head (``"direct"`` or ``"affine"``).

    Returns:
        The checkpoint path, loadable with ``sedift_model.load_checkpoint``.
    """
    cfg = TrainConfig(data=Path(data), out=Path(run), arch=arch, direction=direction,
                      width=width, epochs=1, size=size_hw, head=head)
    full = open_dataset(data)
    norm = cfg.fit_normalisation(full.select(split="train"), dataset_thermal_unit(full))
    torch.manual_seed(seed)
    net = cfg.network_config().build()
    Path(run).mkdir(parents=True, exist_ok=True)
    return save_checkpoint(Path(run) / "best.pt", {
        "network": cfg.network_config().to_dict(), "state_dict": net.state_dict(), "epoch": 1,
        "normalisation": norm.to_dict(), "config": cfg.to_dict(),
    })
