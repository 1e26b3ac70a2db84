"""``export_dataset``: sedift shards -> the plain folders other tools read.

* ``folders``: ``OUT/rgb/<split>/<name>.png`` (8-bit RGB) and ``OUT/thermal/<split>/<name>.*``
  in the shards' unit: ``intensity`` as 8-bit gray PNG, ``counts`` as 16-bit PNG (the
  ``thermal`` values rounded: equal to the files imported when no resize was applied),
  ``celsius`` as float32 TIFF (°C, NaN where not valid); plus ``OUT/pairs.csv``
  (``key, rgb, thermal, split, category, sequence, daynight, place, thermal_unit, source``).
  ``import-aligned --profile folders OUT`` reads it back: the same pairs, keys, splits and
  categories.
* ``pix2pix``: ``OUT/<split>/<name>.png``, the side-by-side image pix2pix's aligned mode
  reads (A = RGB on the left, B = thermal as 3-channel gray on the right, same size).
  ``intensity`` is written as is; ``counts`` and ``celsius`` are mapped linearly to 0..255
  from the dataset's valid range (``OUT/pix2pix.json`` records it).

``<name>`` is the sample's ``pair_key`` (an import) or ``image_id``, with ``/`` as ``__``.
Pixels that are not valid are written as 0. Every file is written atomically; a rerun
rewrites the folder's files from the dataset.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from sedift_data.atomic import atomic_path, atomic_write_text
from sedift_data.errors import DatasetError
from sedift_data.progress import tqdm_disable

__all__ = ["EXPORT_FORMATS", "ExportSummary", "export_dataset"]

EXPORT_FORMATS = ("folders", "pix2pix")
ExportFormat = Literal["folders", "pix2pix"]


@dataclass(frozen=True, kw_only=True)
class ExportSummary:
    """What an export wrote.

    Attributes:
        out: The output folder.
        format: ``folders`` or ``pix2pix``.
        counts: Pairs written per split.
        thermal_unit: The dataset's thermal unit.
    """

    out: Path
    format: str
    counts: dict[str, int]
    thermal_unit: str

    @property
    def total(self) -> int:
        """Pairs written."""
        return sum(self.counts.values())


def _name(meta: Any) -> str:
    key = str(meta.get("pair_key") or "") or str(meta["image_id"])
    return key.replace("/", "__").replace("\\", "__")


def _write_image(path: Path, image: np.ndarray) -> None:
    import cv2

    with atomic_path(path, suffix=path.suffix) as tmp:
        if not cv2.imwrite(os.fspath(tmp), image):
            raise OSError(f"cannot write {path}")


def _bgr(rgb: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(rgb[:, :, ::-1])


def _thermal_file(sample: Any, unit: str) -> tuple[str, np.ndarray]:
    valid = np.asarray(sample.valid, bool)
    if unit in ("intensity", "counts"):  # the thermal values (resampled), rounded
        top, dtype = (255, np.uint8) if unit == "intensity" else (65535, np.uint16)
        t = np.where(valid, sample.thermal, 0.0)
        return ".png", np.clip(np.rint(t), 0, top).astype(dtype)
    return ".tiff", np.where(valid, sample.thermal, np.nan).astype(np.float32)


def _range(ds: Any, unit: str) -> tuple[float, float]:
    if unit == "intensity":
        return 0.0, 255.0
    lo, hi = math.inf, -math.inf
    for i in range(len(ds)):
        t = ds.read_array("thermal", i)
        v = t[np.isfinite(t)]
        if v.size:
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    if not math.isfinite(lo):
        return 0.0, 1.0
    return lo, hi if hi > lo else lo + 1.0


def export_dataset(
    data: str | os.PathLike[str], *, format: ExportFormat, out: str | os.PathLike[str],
    progress: bool | None = None,
) -> ExportSummary:
    """Write a dataset's pairs as plain image folders (see the module docstring).

    Args:
        data: The dataset folder (or a shard).
        format: ``folders`` or ``pix2pix``.
        out: The output folder (created).
        progress: A tqdm bar on stderr: None = only when stderr is a terminal, True = always,
            False = never (:mod:`sedift_data.progress`).

    Returns:
        An :class:`ExportSummary`.

    Raises:
        InputNotFoundError, ShardSchemaError: The dataset cannot be opened.
        DatasetError: An unknown format, an empty dataset, mixed thermal units, or two samples
            with the same name.
    """
    from tqdm import tqdm

    from sedift_data.shards.dataset import open_dataset

    if format not in EXPORT_FORMATS:
        raise DatasetError(f"format must be one of {EXPORT_FORMATS}, got {format!r}")
    out_dir = Path(out)
    with open_dataset(data) as ds:
        if len(ds) == 0:
            raise DatasetError("the dataset holds no sample", path=data)
        units = sorted({str(u) for u in ds.meta.get("thermal_unit", ["celsius"])})
        if len(units) != 1:
            raise DatasetError(f"the dataset mixes thermal units {units}", path=data)
        unit = units[0]
        names = [_name(row) for _, row in ds.meta.iterrows()]
        if len(set(names)) != len(names):
            raise DatasetError("two samples share a name (pair_key/image_id)", path=data)
        lo, hi = _range(ds, unit) if format == "pix2pix" else (0.0, 255.0)
        counts: dict[str, int] = {}
        rows = []
        for i in tqdm(range(len(ds)), desc="export", unit="pair",
                      disable=tqdm_disable(progress)):
            sample = ds[i]
            meta = sample.meta
            split, name = str(meta["split"]), names[i]
            counts[split] = counts.get(split, 0) + 1
            if format == "pix2pix":
                t = np.where(np.asarray(sample.valid, bool), sample.thermal, lo)
                gray = np.clip(np.rint((t - lo) / (hi - lo) * 255.0), 0, 255).astype(np.uint8)
                ab = np.concatenate([_bgr(sample.rgb), np.repeat(gray[:, :, None], 3, 2)], 1)
                _write_image(out_dir / split / f"{name}.png", ab)
                continue
            suffix, thermal = _thermal_file(sample, unit)
            rgb_rel = f"rgb/{split}/{name}.png"
            th_rel = f"thermal/{split}/{name}{suffix}"
            _write_image(out_dir / rgb_rel, _bgr(sample.rgb))
            _write_image(out_dir / th_rel, thermal)
            rows.append({
                "key": str(meta.get("pair_key") or "") or name, "rgb": rgb_rel,
                "thermal": th_rel, "split": split, "category": str(meta["category"]),
                "sequence": str(meta.get("sequence") or ""),
                "daynight": str(meta.get("daynight") or ""),
                "place": str(meta.get("place") or ""), "thermal_unit": unit,
                "source": str(meta["source"]),
            })
    if format == "folders":
        buf = io.StringIO()
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(out_dir / "pairs.csv", buf.getvalue(), fsync=True)
    else:
        atomic_write_text(out_dir / "pix2pix.json", json.dumps(
            {"A": "rgb", "B": "thermal", "thermal_unit": unit, "B_0": lo, "B_255": hi},
            indent=1, sort_keys=True))
    return ExportSummary(out=out_dir, format=format, counts=dict(sorted(counts.items())),
                         thermal_unit=unit)
