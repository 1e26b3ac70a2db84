"""Checkpoints: atomic save, safe load (``weights_only=True``), and a one-call loader.

A checkpoint is one ``torch.save`` file holding a dict of tensors and plain values only:

``format`` ("sedift-checkpoint"), ``version`` (1), ``network`` (the NetworkConfig dict),
``state_dict`` (generator weights), ``optimizer``, ``discriminator`` / ``disc_optimizer`` (None
for L1 runs), ``scaler`` (AMP gradient scaler or None), ``epoch`` (last finished epoch, 1-based),
``config`` (the TrainConfig dict), ``normalisation`` (the Normalisation dict), ``rng`` (torch CPU
and CUDA generator states), ``state`` (best validation L1, its epoch, epochs without
improvement), ``history`` (the metrics rows so far), ``versions`` (sedift, torch).

Saving writes a temporary file beside the target and ``os.replace``\\ s it, so a crash never
leaves a truncated ``best.pt``/``last.pt``. Loading never unpickles code.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from sedift_data.atomic import atomic_path
from sedift_data.errors import CheckpointError
from sedift_model.config import NetworkConfig, TrainConfig
from sedift_model.data import Normalisation

__all__ = [
    "CHECKPOINT_FORMAT",
    "CHECKPOINT_VERSION",
    "CheckpointInfo",
    "RunProgress",
    "load_checkpoint",
    "read_checkpoint",
    "save_checkpoint",
    "training_payload",
]

CHECKPOINT_FORMAT = "sedift-checkpoint"
CHECKPOINT_VERSION = 1
_REQUIRED = ("network", "state_dict", "epoch", "normalisation")


def save_checkpoint(path: str | os.PathLike[str], payload: dict[str, Any]) -> Path:
    """Write ``payload`` atomically to ``path`` (temporary file + ``os.replace``).

    Args:
        path: Destination, e.g. ``RUN/last.pt``; its folder must exist.
        payload: The checkpoint dict (``format`` and ``version`` are added).

    Returns:
        ``path``.
    """
    path = Path(path)
    data = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **payload}
    with atomic_path(path, fsync=True) as tmp, open(tmp, "wb") as fh:
        torch.save(data, fh)
    return path


def read_checkpoint(
    path: str | os.PathLike[str], *, map_location: str | torch.device = "cpu"
) -> dict[str, Any]:
    """Load and check a checkpoint dict (no code is executed: ``weights_only=True``).

    Args:
        path: A file written by :func:`save_checkpoint`.
        map_location: Where to put the tensors.

    Returns:
        The checkpoint dict (see the module docstring).

    Raises:
        CheckpointError: If the file is missing, unreadable, not a sedift checkpoint, of
            another version, or lacks a required entry.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError("checkpoint file not found", path=path)
    try:
        data = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as err:  # torch.load raises many types on a corrupt file
        first = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise CheckpointError(f"not a readable torch checkpoint ({first})", path=path) from None
    if not isinstance(data, dict) or data.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(
            "not a sedift checkpoint (no format 'sedift-checkpoint'); "
            "expected a best.pt/last.pt written by 'sedift train'",
            path=path,
        )
    if data.get("version") != CHECKPOINT_VERSION:
        raise CheckpointError(
            f"checkpoint version {data.get('version')!r}, this sedift reads {CHECKPOINT_VERSION}",
            path=path,
        )
    missing = [key for key in _REQUIRED if key not in data]
    if missing:
        raise CheckpointError(f"checkpoint lacks {missing}", path=path)
    return data


@dataclass
class RunProgress:
    """The early-stopping state and metrics of a run, as a checkpoint stores them.

    Attributes:
        best_val_l1: Lowest validation L1 so far (None before the first finite one).
        best_epoch: Its epoch (1-based) or None.
        bad_epochs: Epochs since the last improvement.
        history: One metrics row per finished epoch.
        best_score: The monitored score of the best epoch (lower is better; the validation L1,
            or minus the validation SIFT correct matches, see ``TrainConfig.monitor``).
    """

    best_val_l1: float | None = None
    best_epoch: int | None = None
    bad_epochs: int = 0
    history: list[dict[str, Any]] = field(default_factory=list)
    best_score: float | None = None

    def to_state(self) -> dict[str, Any]:
        """The ``state`` entry of a checkpoint."""
        return {
            "best_val_l1": self.best_val_l1,
            "best_epoch": self.best_epoch,
            "bad_epochs": self.bad_epochs,
            "best_score": self.best_score,
        }

    @classmethod
    def from_checkpoint(cls, data: dict[str, Any]) -> RunProgress:
        """Read ``state`` and ``history`` from a checkpoint dict."""
        state = data.get("state") or {}
        return cls(
            best_val_l1=state.get("best_val_l1"),
            best_epoch=state.get("best_epoch"),
            bad_epochs=int(state.get("bad_epochs", 0)),
            history=[dict(row) for row in data.get("history") or []],
            # checkpoints before the monitor option monitored the validation L1
            best_score=state.get("best_score", state.get("best_val_l1")),
        )


def training_payload(
    *,
    network: NetworkConfig,
    state_dict: dict[str, Any],
    epoch: int,
    config: TrainConfig,
    normalisation: Normalisation,
    run_progress: RunProgress,
    versions: dict[str, str],
    resume_state: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """The checkpoint dict of a training run (see the module docstring for the keys).

    Args:
        network, state_dict: The generator's config and weights.
        epoch: Last finished epoch (1-based).
        config: The run's TrainConfig.
        normalisation: The input/target normalisation.
        run_progress: Early-stopping state and history.
        versions: ``{"sedift": ..., "torch": ...}``.
        resume_state: For ``last.pt``, what ``--resume`` needs besides the weights:
            ``optimizer``, ``discriminator``, ``disc_optimizer``, ``scaler`` (None where not
            used) and ``rng`` (``{"torch", "ranks", "cuda"}``); None for ``best.pt``.

    Returns:
        The dict to hand to :func:`save_checkpoint`.

    Raises:
        ValueError: If ``resume_state`` lacks one of its keys.
    """
    data: dict[str, Any] = {
        "network": network.to_dict(),
        "state_dict": state_dict,
        "epoch": int(epoch),
        "config": config.to_dict(),
        "normalisation": normalisation.to_dict(),
        "state": run_progress.to_state(),
        "history": run_progress.history,
        "versions": versions,
    }
    if resume_state is not None:
        missing = [k for k in _RESUME_KEYS if k not in resume_state]
        if missing:
            raise ValueError(f"resume_state lacks {missing}")
        data.update({k: resume_state[k] for k in _RESUME_KEYS})
    return data


_RESUME_KEYS = ("optimizer", "discriminator", "disc_optimizer", "scaler", "rng")


@dataclass(frozen=True, kw_only=True)
class CheckpointInfo:
    """What a checkpoint says about its network (everything but the weights).

    Attributes:
        path: The checkpoint file.
        epoch: Last finished training epoch (1-based).
        network: The network's config (arch, width, dropout rates).
        normalisation: How inputs were prepared and how outputs map back to °C / gray.
        config: The training config (None if the checkpoint has none).
        best_val_l1: Best validation L1 (in [-1, 1] units) reached so far, or None.
        best_epoch: Its epoch, or None.
        history: Per-epoch metrics rows.
    """

    path: Path
    epoch: int
    network: NetworkConfig
    normalisation: Normalisation
    config: TrainConfig | None
    best_val_l1: float | None = None
    best_epoch: int | None = None
    history: list[dict[str, Any]] = field(default_factory=list)

    @property
    def arch(self) -> str:
        """``"regular"`` or ``"augmented"``."""
        return self.network.arch

    @property
    def direction(self) -> str:
        """``"rgb2thermal"`` or ``"thermal2rgb"``."""
        return self.normalisation.direction

    @property
    def size(self) -> tuple[int, int] | None:
        """``(H, W)`` the network was trained at, or None for the stored size."""
        return None if self.config is None else self.config.size


def checkpoint_info(data: dict[str, Any], path: str | os.PathLike[str]) -> CheckpointInfo:
    """Parse the non-tensor parts of a checkpoint dict.

    Raises:
        CheckpointError: If the configs inside are invalid.
    """
    path = Path(path)
    try:
        network = NetworkConfig.from_dict(dict(data["network"]))
        normalisation = Normalisation.from_dict(dict(data["normalisation"]))
        config = TrainConfig.from_dict(dict(data["config"])) if data.get("config") else None
    except (TypeError, ValueError, KeyError) as err:
        raise CheckpointError(f"invalid configuration in checkpoint ({err})", path=path) from None
    state = data.get("state") or {}
    return CheckpointInfo(
        path=path,
        epoch=int(data["epoch"]),
        network=network,
        normalisation=normalisation,
        config=config,
        best_val_l1=state.get("best_val_l1"),
        best_epoch=state.get("best_epoch"),
        history=list(data.get("history") or []),
    )


def load_checkpoint(
    path: str | os.PathLike[str], *, device: str | torch.device = "cpu"
) -> tuple[torch.nn.Module, CheckpointInfo]:
    """Load a trained network, ready for prediction.

    Example (needs a trained run, so not run as a test):
        >>> net, info = load_checkpoint("runs/r1/best.pt")  # doctest: +SKIP
        >>> norm = info.normalisation  # doctest: +SKIP
        >>> x = torch.from_numpy(norm.input_image(sample))[None, None]  # doctest: +SKIP
        >>> w = torch.from_numpy(norm.weather_vector(sample.weather))[None]  # doctest: +SKIP
        >>> with torch.no_grad():  # doctest: +SKIP
        ...     temp_c = norm.from_unit(net(x, w)[0, 0].numpy())

    Args:
        path: ``RUN/best.pt`` or ``RUN/last.pt``.
        device: Where to put the network.

    Returns:
        ``(network, info)``: the :class:`~sedift_model.network.SediftUNet` in eval mode on
        ``device``, and its :class:`CheckpointInfo` (normalisation, configs, epoch).

    Raises:
        CheckpointError: If the file is missing or bad, or its weights do not fit its network.
    """
    data = read_checkpoint(path, map_location="cpu")
    info = checkpoint_info(data, path)
    net = info.network.build()
    try:
        net.load_state_dict(data["state_dict"])
    except (RuntimeError, TypeError) as err:
        first = str(err).splitlines()[0]
        raise CheckpointError(f"weights do not fit the network ({first})", path=path) from None
    return net.to(device).eval(), info
