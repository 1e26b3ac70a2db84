"""What ``sedift predict`` writes: images (atomically), side-by-side PNGs, predictions.csv."""

from __future__ import annotations

import csv
import io
import pathlib
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from sedift_data.atomic import atomic_path, atomic_write_text
from sedift_model.predict.config import Predicted
from sedift_model.predict.inputs import ResolvedInput

__all__ = ["CSV_NAME", "atomic_imwrite", "resize", "side_by_side", "write_csv"]

CSV_NAME = "predictions.csv"


def resize(a: npt.NDArray[Any], hw: tuple[int, int], *, mask: bool = False) -> npt.NDArray[Any]:
    import cv2

    if a.shape[:2] == hw:
        return a
    if mask:
        return cv2.resize(a.astype(np.float32), hw[::-1], interpolation=cv2.INTER_AREA) >= 0.5
    interp = cv2.INTER_AREA if hw[0] <= a.shape[0] else cv2.INTER_LINEAR
    return cv2.resize(a, hw[::-1], interpolation=interp)


def atomic_imwrite(path: pathlib.Path, image: npt.NDArray[Any]) -> pathlib.Path:
    import cv2

    with atomic_path(path, suffix=path.suffix) as tmp:
        if not cv2.imwrite(str(tmp), image):
            raise OSError(f"OpenCV could not write {path}")
    return path


def side_by_side(item: ResolvedInput, pred: Any, truth: Any, valid: Any, hw: Any, thermal: bool,
                  norm: Any, path: pathlib.Path, l1: float | None) -> pathlib.Path:
    from sedift_model.evaluate.plots import Example, plot_examples

    if thermal:
        input_image = resize(item.rgb, hw)  # type: ignore[arg-type]
        p, t = pred, truth
    else:
        shown = resize(np.nan_to_num(item.thermal), hw)  # type: ignore[arg-type]
        input_image = np.where(resize(item.valid, hw, mask=True), shown, np.nan)
        p = pred / 255.0
        t = None if truth is None else truth / 255.0
    title = item.name if l1 is None else f"{item.name}\nL1 {l1:.3f}"
    ex = Example(title=title, input_image=input_image, prediction=p, truth=t,
                 thermal_target=thermal, valid=valid if truth is not None else None)
    return plot_examples([ex], path)


def write_csv(path: pathlib.Path, items: Sequence[Predicted]) -> pathlib.Path:
    buf = io.StringIO()
    writer = csv.writer(buf)
    writer.writerow(["name", "source", "kind", "tiff", "png", "side", "l1", "l1_c",
                     "weather_source", "failure"])
    for i in items:
        writer.writerow([
            i.name, i.source, i.kind,
            *(str(i.outputs[k].name) if k in i.outputs else "" for k in ("tiff", "png", "side")),
            "" if i.l1 is None else f"{i.l1:.6f}", "" if i.l1_c is None else f"{i.l1_c:.4f}",
            i.weather_source, i.failure or "",
        ])
    return atomic_write_text(path, buf.getvalue())
