"""The run folder's small files: config.json, metrics.csv, loss_curve.png (all atomic)."""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from sedift_data.atomic import atomic_write_bytes
from sedift_model.config import TrainConfig
from sedift_model.data import Normalisation

__all__ = ["plot_loss_curve", "versions", "write_config_json", "write_metrics_csv"]


def versions() -> dict[str, str]:
    """Versions of sedift and torch, recorded with every run and checkpoint."""
    from importlib.metadata import PackageNotFoundError, version

    import torch

    try:
        sedift = version("sedift")
    except PackageNotFoundError:
        sedift = "unknown"
    return {"sedift": sedift, "torch": str(torch.__version__)}


def write_config_json(
    path: Path,
    config: TrainConfig,
    *,
    device: str,
    world_size: int,
    normalisation: Normalisation,
    counts: dict[str, int],
    val_split: str,
) -> None:
    """Write the resolved config plus where and how the run trains."""
    doc = {
        "config": config.to_dict(),
        "network": config.network_config().to_dict(),
        "normalisation": normalisation.to_dict(),
        "device": device,
        "world_size": world_size,
        "samples": counts,
        "val_split_used": val_split,
        "versions": versions(),
    }
    text = json.dumps(doc, indent=2, sort_keys=True) + "\n"
    atomic_write_bytes(path, text.encode(), fsync=True)


def write_metrics_csv(path: Path, rows: Sequence[dict[str, Any]]) -> None:
    """One row per epoch; the columns are the union of the rows' keys, epoch first."""
    columns: list[str] = []
    for row in rows:
        columns += [key for key in row if key not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if _is_nan(v) else v) for k, v in row.items()})
    atomic_write_bytes(path, buf.getvalue().encode(), fsync=True)


def _is_nan(value: Any) -> bool:
    return isinstance(value, float) and math.isnan(value)


def plot_loss_curve(path: Path, rows: Sequence[dict[str, Any]], *, val_split: str = "val") -> None:
    """Training and validation L1 ([-1, 1] units) per epoch, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    epochs = [row["epoch"] for row in rows]
    fig = Figure(figsize=(6, 4), dpi=100)
    ax = fig.add_subplot()
    ax.plot(epochs, [row["train_l1"] for row in rows], "o-", label="train L1")
    ax.plot(
        epochs, [row["val_l1"] for row in rows], "s-", label=f"validation L1 ({val_split} split)"
    )
    best = [row["epoch"] for row in rows if row.get("improved")]
    if best:
        ax.axvline(best[-1], color="0.6", linestyle=":", label=f"best (epoch {best[-1]})")
    ax.set_xlabel("epoch")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("masked L1 (images in [-1, 1])")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    atomic_write_bytes(path, buf.getvalue(), fsync=True)
