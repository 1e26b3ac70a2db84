"""``describe_path``: summarise a dataset folder or one shard; ``contact_sheet``: a PNG grid.

The summary reads only headers and meta tables (fast on any size): counts per split and
category, files and bytes, image size, capture time range, temperature range (from the meta
columns ``thermal_min_c``/``thermal_max_c``), schema and tool versions.
"""

from __future__ import annotations

import dataclasses
import os
import pathlib
from typing import TYPE_CHECKING, Any

import numpy as np

from sedift_data.atomic import atomic_path
from sedift_data.errors import InputNotFoundError
from sedift_data.serde import field_options, to_jsonable
from sedift_data.shards.codecs import codec_of_attrs
from sedift_data.shards.dataset import Dataset, open_dataset
from sedift_data.shards.manifest import MANIFEST_NAME

if TYPE_CHECKING:
    import pandas as pd  # lazy: keeps `import sedift_data...` cheap (CLI --help, workers)

__all__ = ["Description", "contact_sheet", "describe_dataset", "describe_path"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Description:
    """Summary of a dataset or a shard.

    Attributes:
        path: What was described.
        kind: ``"dataset"`` (a folder) or ``"shard"`` (one file).
        shards: Number of shard files.
        samples: Number of samples.
        bytes: Total size of the shard files.
        height: Image height H.
        width: Image width W.
        counts: ``{split: {category: n}}``.
        time_min_utc: Earliest capture time (ISO 8601, UTC) or None when unknown.
        time_max_utc: Latest capture time or None.
        thermal_min_c: Lowest valid temperature over all samples (NaN when none).
        thermal_max_c: Highest valid temperature.
        schema_version: The shards' schema version.
        sedift_versions: Tool versions that wrote the shards.
        has_manifest: Whether the folder has a manifest.json (always False for a shard).
        weather_providers: Weather providers of the rows.
        codecs: Compression codecs of the shards (``gzip``, ``zstd``, ``lz4``, ``none``).
        thermal_unit: ``celsius``, ``counts`` or ``intensity`` (mixed units joined by ``+``).
        thermal_range: (lowest, highest) valid thermal value in that unit (imports record it
            as the meta columns ``thermal_min``/``thermal_max``), or None when unknown.
    """

    path: pathlib.Path
    kind: str
    shards: int
    samples: int
    bytes: int
    height: int
    width: int
    counts: dict[str, dict[str, int]]
    time_min_utc: str | None
    time_max_utc: str | None
    thermal_min_c: float = dataclasses.field(metadata=field_options(nan_as_null=True))
    thermal_max_c: float = dataclasses.field(metadata=field_options(nan_as_null=True))
    schema_version: int
    sedift_versions: tuple[str, ...]
    has_manifest: bool
    weather_providers: tuple[str, ...]
    codecs: tuple[str, ...] = ()
    thermal_unit: str = "celsius"
    thermal_range: tuple[float, float] | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (no temperature: null, strict JSON has no NaN)."""
        return to_jsonable(self)

    def to_text(self) -> str:
        """A human-readable summary with a split x category table."""
        splits: list[str] = [s for s in ("train", "val", "test") if s in self.counts]
        splits += sorted(s for s in self.counts if s not in splits)
        categories = sorted({c for per in self.counts.values() for c in per})
        lines = [
            f"{self.kind:<9} {self.path}",
            f"schema    v{self.schema_version}, written by sedift "
            f"{', '.join(self.sedift_versions)}"
            + ("" if self.kind == "shard" else
               f"; manifest {'present' if self.has_manifest else 'MISSING'}"),
            f"files     {self.shards} shard(s), {_human_bytes(self.bytes)}"
            f" ({_human_bytes(self.bytes / max(self.samples, 1))}/sample), compression "
            f"{', '.join(self.codecs) or '?'}",
            f"images    {self.samples} samples of {self.height}x{self.width} (HxW)",
            f"time      {self.time_min_utc or '?'} .. {self.time_max_utc or '?'} (UTC)",
            f"thermal   {self.thermal_min_c:.2f} .. {self.thermal_max_c:.2f} °C"
            if self.thermal_unit == "celsius" or self.thermal_range is None else
            f"thermal   {self.thermal_range[0]:.0f} .. {self.thermal_range[1]:.0f} "
            f"{self.thermal_unit} (not °C)",
            f"weather   {', '.join(self.weather_providers) or '?'}",
            "",
        ]
        width = max([8, *(len(c) for c in categories)]) + 2
        lines.append("split".ljust(8) + "".join(c.rjust(width) for c in categories)
                     + "total".rjust(width))
        for split in splits:
            per = self.counts[split]
            lines.append(split.ljust(8)
                         + "".join(str(per.get(c, 0)).rjust(width) for c in categories)
                         + str(sum(per.values())).rjust(width))
        totals = [sum(self.counts[s].get(c, 0) for s in splits) for c in categories]
        lines.append("total".ljust(8) + "".join(str(t).rjust(width) for t in totals)
                     + str(sum(totals)).rjust(width))
        return "\n".join(lines)


def _human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.2f} {unit}"
        n /= 1000
    return f"{n:.2f} TB"  # pragma: no cover


def _iso(value: pd.Timestamp) -> str | None:
    import pandas as pd

    if value is None or pd.isna(value):
        return None
    return value.strftime("%Y-%m-%dT%H:%M:%SZ")


def describe_dataset(ds: Dataset, *, path: str | os.PathLike[str], kind: str) -> Description:
    """The :class:`Description` of an opened dataset (or view)."""
    meta = ds.meta
    counts: dict[str, dict[str, int]] = {}
    for (split, category), n in meta.groupby(["split", "category"]).size().items():
        counts.setdefault(str(split), {})[str(category)] = int(n)
    used = sorted(set(int(k) for k in np.unique(ds._shard_index)))
    files = [ds.shards[k] for k in used]
    tmin = meta["thermal_min_c"].min() if len(meta) else np.nan
    tmax = meta["thermal_max_c"].max() if len(meta) else np.nan
    units = sorted(set(meta["thermal_unit"].astype(str))) if "thermal_unit" in meta else []
    thermal_range = None
    if {"thermal_min", "thermal_max"} <= set(meta.columns) and len(meta):
        thermal_range = (float(meta["thermal_min"].min()), float(meta["thermal_max"].max()))
    root = pathlib.Path(path)
    return Description(
        path=root,
        kind=kind,
        shards=len(files),
        samples=len(ds),
        bytes=sum(info.path.stat().st_size for info in files),
        height=ds.height,
        width=ds.width,
        counts=counts,
        time_min_utc=_iso(meta["time_utc"].min()) if len(meta) else None,
        time_max_utc=_iso(meta["time_utc"].max()) if len(meta) else None,
        thermal_min_c=float(tmin),
        thermal_max_c=float(tmax),
        schema_version=files[0].schema_version if files else ds.shards[0].schema_version,
        sedift_versions=tuple(sorted({info.sedift_version for info in files})),
        has_manifest=kind == "dataset" and (root / MANIFEST_NAME).is_file(),
        weather_providers=tuple(sorted(set(meta["weather_provider"].astype(str)) - {""})),
        codecs=tuple(sorted({codec_of_attrs(info.attrs) for info in files})),
        thermal_unit="+".join(units) or "celsius",
        thermal_range=thermal_range,
    )


def describe_path(path: str | os.PathLike[str]) -> Description:
    """Summarise a dataset folder or one shard file.

    Raises:
        InputNotFoundError: ``path`` is missing or holds no shard.
        ShardSchemaError: A shard is malformed or of another schema version.
    """
    path = pathlib.Path(path)
    if not path.exists():
        raise InputNotFoundError("no such dataset folder or shard file", path=path)
    ds = open_dataset(path)
    try:
        return describe_dataset(ds, path=path, kind="shard" if path.is_file() else "dataset")
    finally:
        ds.close()


def contact_sheet(
    ds: Dataset,
    out_png: str | os.PathLike[str],
    *,
    n: int = 8,
    columns: int = 4,
) -> pathlib.Path:
    """Write a PNG grid of ``n`` RGB/thermal pairs spread evenly over ``ds``.

    Each pair shows the RGB image and, beside it, the thermal image (inferno colour map over
    the pair's own valid range; invalid pixels grey) with the image id, split/category and
    temperature range as titles. Written atomically.

    Args:
        ds: The dataset (or a view).
        out_png: Output PNG path (its folder is created).
        n: Number of pairs (at most ``len(ds)``).
        columns: Pairs per row.

    Returns:
        ``out_png``.

    Raises:
        ValueError: ``ds`` is empty, or ``n``/``columns`` < 1.
    """
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if len(ds) == 0:
        raise ValueError("the dataset is empty; nothing to show")
    if n < 1 or columns < 1:
        raise ValueError("n and columns must be >= 1")
    n = min(n, len(ds))
    picks = np.unique(np.linspace(0, len(ds) - 1, n).round().astype(int))
    columns = min(columns, len(picks))
    rows = int(np.ceil(len(picks) / columns))
    aspect = ds.width / ds.height
    fig = Figure(figsize=(2 * columns * 1.6 * aspect + 0.2, rows * 1.9 + 0.2), dpi=100)
    FigureCanvasAgg(fig)
    cmap = matplotlib.colormaps["inferno"].with_extremes(bad="0.5")
    for slot, index in enumerate(picks):
        sample = ds[int(index)]
        r, c = divmod(slot, columns)
        ax_rgb = fig.add_subplot(rows, 2 * columns, r * 2 * columns + 2 * c + 1)
        ax_t = fig.add_subplot(rows, 2 * columns, r * 2 * columns + 2 * c + 2)
        ax_rgb.imshow(sample.rgb)
        thermal = np.ma.masked_invalid(sample.thermal)
        vmin = float(thermal.min()) if thermal.count() else 0.0
        vmax = float(thermal.max()) if thermal.count() else 1.0
        ax_t.imshow(thermal, cmap=cmap, vmin=vmin, vmax=max(vmax, vmin + 1e-3))
        meta = sample.meta
        ax_rgb.set_title(f"{str(meta.get('image_id', index))[:18]}\n"
                         f"{meta.get('split', '')}/{meta.get('category', '')}", fontsize=7)
        ax_t.set_title(f"{vmin:.1f}..{vmax:.1f} °C", fontsize=7)
        for ax in (ax_rgb, ax_t):
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    out = pathlib.Path(out_png)
    with atomic_path(out, suffix=".png") as tmp:
        fig.savefig(tmp, format="png")
    return out
