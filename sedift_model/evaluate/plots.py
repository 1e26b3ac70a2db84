"""PNG figures of an evaluation: ROC curves and example triptychs (matplotlib, Agg)."""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.atomic import atomic_path
from sedift_model.evaluate.report import FeatureResult

__all__ = ["Example", "plot_examples", "plot_roc"]

_METHOD_TITLES = {"prediction": "Se-DIFT prediction", "no_prediction": "no prediction"}


@dataclass(frozen=True, kw_only=True)
class Example:
    """One row of the triptych figure.

    Attributes:
        title: Row title (image id, category, L1).
        input_image: (H, W, 3) uint8 RGB or (H, W) float thermal (°C, counts or gray levels).
        prediction: (H, W) float: thermal in ``unit_label`` for a thermal target, grey in
            [0, 1] for an RGB target.
        truth: Same kind as ``prediction``; None when unknown.
        thermal_target: Whether prediction/truth are thermal (colour map and colour bar).
        valid: Optional (H, W) bool; invalid truth pixels are shown blank.
        unit_label: What thermal values are in, for the colour bar: ``°C``, ``counts`` or
            ``gray levels`` (8-bit display thermal of imported datasets).
    """

    title: str
    input_image: npt.NDArray[Any]
    prediction: npt.NDArray[Any]
    truth: npt.NDArray[Any] | None
    thermal_target: bool
    valid: npt.NDArray[np.bool_] | None = None
    unit_label: str = "°C"


def _save(fig: Any, path: pathlib.Path) -> None:
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, format="png", dpi=100)


def plot_roc(
    results: Mapping[str, FeatureResult], path: str | os.PathLike[str], *, title: str
) -> pathlib.Path:
    """Plot correspondence ROC curves (TPR against FPR) of several methods in one PNG.

    Each curve ends at (1, recall): correspondences whose match is wrong are never accepted.

    Args:
        results: method name ("prediction", "no_prediction", or a run label) -> result.
        path: The PNG to write (atomically).
        title: Figure title.

    Returns:
        ``path``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 5.0))
    try:
        for method, res in results.items():
            if res.unavailable or not res.fpr:
                continue
            name = _METHOD_TITLES.get(method, method)
            ax.plot(res.fpr, res.tpr, lw=1.5,
                    label=f"{name} (AUC {_f(res.auc)}, EER {_f(res.eer)}, "
                    f"recall {_f(res.recall)}; ranking AUC {_f(res.ranking_auc)})")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1.01)
        ax.set_xlabel("false positive rate (accepted wrong / wrong matches)")
        ax.set_ylabel("true positive rate (accepted correct / correspondences)")
        ax.set_title(title, fontsize=10)
        ax.legend(loc="best", fontsize=6.5)
        fig.tight_layout()
        out = pathlib.Path(path)
        _save(fig, out)
    finally:
        plt.close(fig)
    return out


def _f(v: float | None) -> str:
    return "\u2013" if v is None else f"{v:.2f}"


def plot_examples(
    examples: Sequence[Example], path: str | os.PathLike[str], *, title: str = ""
) -> pathlib.Path:
    """Input, prediction and ground truth side by side, one row per example.

    Thermal images use one colour scale per row (the truth's valid range, else the
    prediction's), with a colour bar in the example's ``unit_label``.

    Args:
        examples: The rows (at least one).
        path: The PNG to write (atomically).
        title: Figure title.

    Returns:
        ``path``.

    Raises:
        ValueError: If ``examples`` is empty.
    """
    if not examples:
        raise ValueError("no example to plot")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(examples)
    fig, axes = plt.subplots(n, 3, figsize=(9.6, 2.6 * n + 0.4), squeeze=False)
    try:
        for row, ex in zip(axes, examples, strict=True):
            _show(row[0], ex.input_image, thermal=ex.input_image.ndim == 2, rng=None,
                  title="input")
            rng = _range(ex.truth if ex.truth is not None else ex.prediction, ex.valid)
            im = _show(row[1], ex.prediction, thermal=ex.thermal_target, rng=rng,
                       title="prediction")
            if ex.truth is not None:
                truth = ex.truth
                if ex.valid is not None:
                    truth = np.where(ex.valid, truth, np.nan)
                _show(row[2], truth, thermal=ex.thermal_target, rng=rng, title="ground truth")
            else:
                row[2].set_axis_off()
                row[2].text(0.5, 0.5, "no ground truth", ha="center", va="center")
            if ex.thermal_target and im is not None:
                fig.colorbar(im, ax=row[1:].tolist(), fraction=0.03, label=ex.unit_label)
            row[0].set_ylabel(ex.title, fontsize=8)
        if title:
            fig.suptitle(title, fontsize=10)
        out = pathlib.Path(path)
        _save(fig, out)
    finally:
        plt.close(fig)
    return out


def _range(image: npt.NDArray[Any], valid: npt.NDArray[np.bool_] | None) -> tuple[float, float]:
    a = np.asarray(image, dtype=np.float64)
    if valid is not None and a.shape[:2] == valid.shape:
        a = a[valid]
    a = a[np.isfinite(a)]
    if a.size == 0:
        return 0.0, 1.0
    lo, hi = np.percentile(a, [1, 99])
    return (float(lo), float(hi)) if hi > lo else (float(lo) - 0.5, float(lo) + 0.5)


def _show(ax: Any, image: npt.NDArray[Any], *, thermal: bool,
          rng: tuple[float, float] | None, title: str) -> Any:
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=9)
    if image.ndim == 3:
        return ax.imshow(image)
    if thermal:
        lo, hi = rng if rng is not None else _range(image, None)
        return ax.imshow(image, cmap="inferno", vmin=lo, vmax=hi)
    return ax.imshow(image, cmap="gray", vmin=0.0, vmax=1.0)
