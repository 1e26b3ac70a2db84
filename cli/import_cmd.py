"""``sedift-data import-aligned``: a public pre-aligned RGB-thermal dataset -> shards (thin)."""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import click

from sedift_cli._options import NO_PROGRESS
from sedift_cli._types import NumberTuple

if TYPE_CHECKING:
    from sedift_data import ImportSummary

_PROFILES = ("llvip", "kaist", "flir-aligned", "msrs", "m3fd", "roadscene", "vifb", "folders",
             "pix2pix")

_EPILOG = (
    "Profiles: llvip ({visible,infrared}/{train,test}/), kaist (images/setXX/VYYY/{visible,lwir}/, "
    "imageSets/*.txt), flir-aligned (JPEGImages/FLIR_N_{RGB,PreviewData}, align_*.txt), msrs "
    "({train,test}/{vi,ir}/), m3fd ({Vis,Ir}/), roadscene (crop_LR_visible/, cropinfrared/), "
    "vifb (input/{VI,IR}/), folders and pix2pix (what 'sedift-data export' writes). "
    "Exit status: 0 when every file made it into the dataset, otherwise the number of rejected "
    "files and pairs (capped at 100; see rejects.csv); 1 or 2 with a message on errors."
)


def _parse_map(text: str | None) -> tuple[tuple[str, str], ...]:
    if not text:
        return ()
    pairs = [item.split("=", 1) for item in text.split(",") if item.strip()]
    if any(len(p) != 2 for p in pairs):
        raise click.BadParameter(f"expected VALUE=CATEGORY,..., got {text!r}",
                                 param_hint="--category-map")
    return tuple((k.strip(), v.strip()) for k, v in pairs)


@click.command("import-aligned", epilog=_EPILOG)
@click.argument("src", type=click.Path(exists=True, file_okay=False))
@click.option("--out", required=True, type=click.Path(file_okay=False),
              help="Dataset folder to write; rerunning the same command resumes into it.")
@click.option("--profile", type=click.Choice(_PROFILES), default=None,
              help="The dataset's layout as it ships (see below); or use --rgb/--thermal.")
@click.option("--rgb", "rgb_glob", default=None, metavar="GLOB",
              help="Generic mode: RGB files, a glob relative to SRC (e.g. 'vis/*.png').")
@click.option("--thermal", "thermal_glob", default=None, metavar="GLOB",
              help="Generic mode: thermal files, a glob relative to SRC.")
@click.option("--pair-by", type=click.Choice(["stem", "regex", "csv"]), default="stem",
              show_default=True,
              help="Generic mode: pair files by name without suffix, by --key-regex, or by a "
              "CSV (--pairs).")
@click.option("--key-regex", default=None, metavar="REGEX",
              help="--pair-by regex: searched in each relative path; the key is the group "
              "named 'key', or all groups joined.")
@click.option("--pairs", "pairs_csv", default=None, type=click.Path(exists=True, dir_okay=False),
              help="--pair-by csv: columns rgb,thermal (relative to SRC) and optionally key, "
              "split, category, sequence, daynight, place, time_utc (ISO 8601 with a zone), "
              "lat, lon.")
@click.option("--split", "split", type=click.Choice(["official", "hash", "official+hash"]),
              default=None,
              help="official: the dataset's lists or folders; hash: build-dataset's stable "
              "hash, one sequence (KAIST video, LLVIP scene) per split; official+hash: "
              "hash-split the official train part into train/val. Default: official when the "
              "layout has one, else hash.")
@click.option("--split-list", "split_lists", multiple=True,
              type=click.Path(exists=True, dir_okay=False),
              help="Repeatable: a file whose lines name pair keys (e.g. KAIST's "
              "imageSets/train-all-20.txt); its name says train, val or test. Replaces the "
              "layout's official split.")
@click.option("--fractions", default="0.9,0.05,0.05", show_default=True,
              type=NumberTuple(3, metavar="TRAIN,VAL,TEST"),
              help="Train,val,test fractions (or percentages) of the hash split; official+hash "
              "uses the train:val ratio.")
@click.option("--category", type=click.Choice(["urban", "nature", "object"]), default="urban",
              show_default=True,
              help="Category of every pair (unless a --pairs CSV column gives it).")
@click.option("--category-from", type=click.Choice(["daynight", "place", "sequence"]),
              default=None,
              help="Take the category from this column through --category-map (e.g. KAIST's "
              "place); an unmapped value is rejected as no-category.")
@click.option("--category-map", default=None, metavar="VALUE=CATEGORY,...",
              help="With --category-from: e.g. 'campus=nature,road=urban,downtown=urban'.")
@click.option("--size", "size_hw", default="480x640", show_default=True,
              type=NumberTuple(2, kind=int, seps="x*", metavar="HxW", positive=True),
              help="Output grid, height x width.")
@click.option("--resize", type=click.Choice(["fit", "crop", "stretch"]), default="fit",
              show_default=True,
              help="To the grid: fit (whole image, padding marked not valid), crop (fill, "
              "centre crop) or stretch (aspect not kept). Area resampling when shrinking, "
              "bilinear when enlarging; the same size is copied as is.")
@click.option("--crop-border", "crop_border_px", type=click.IntRange(min=0), default=0,
              show_default=True, metavar="PX",
              help="Cut PX pixels from every edge of both images first (black borders).")
@click.option("--homography", type=click.Path(exists=True, dir_okay=False), default=None,
              help="3x3 thermal->RGB pixel homography (JSON list, {\"rgb_from_thermal\": ...}, "
              "or text) for sets that ship unregistered.")
@click.option("--on-size-mismatch", type=click.Choice(["reject", "resize"]), default="reject",
              show_default=True,
              help="A pair whose two images differ in size: reject it (size-mismatch), or take "
              "each image to the grid on its own.")
@click.option("--thermal-unit", type=click.Choice(["auto", "intensity", "counts", "celsius"]),
              default="auto", show_default=True,
              help="The dataset's thermal unit; auto: what most files hold (8 bit = intensity, "
              "16 bit = counts, float = celsius). Pairs holding another are rejected.")
@click.option("--counts-to-celsius", type=NumberTuple(2, metavar="A,B"), default=None,
              help="Store 16-bit counts as °C = A * counts + B (a linear calibration you know).")
@click.option("--gray-tolerance", type=click.IntRange(min=0), default=2, show_default=True,
              help="Largest channel difference of a 3-channel thermal image still taken as "
              "gray (JPEG noise); beyond it the pair is rejected as thermal-not-gray.")
@click.option("--shard-size", type=click.IntRange(min=1), default=256, show_default=True,
              help="Pairs per shard file.")
@click.option("--workers", type=click.IntRange(min=1), default=1, show_default=True,
              help="Local processes importing pairs (1 = in this process).")
@click.option("--scheduler", default=None, metavar="local:N|tcp://HOST:PORT",
              help="Run the pairs on Dask (pip install 'sedift[dask]'): 'local:N' starts a "
              "LocalCluster of N processes, tcp://HOST:PORT uses a running 'dask scheduler' "
              "whose workers see SRC at the same path; output identical to a local import.")
@click.option("--dataset", "dataset_name", default=None,
              help="Name for the meta table's dataset column (default: the profile).")
@click.option("--check", is_flag=True,
              help="Dry run: read and decode every file, print what would be imported and "
              "rejected, write nothing.")
@NO_PROGRESS
def import_aligned(
    src: str, out: str, profile: str | None, rgb_glob: str | None, thermal_glob: str | None,
    pair_by: str, key_regex: str | None, pairs_csv: str | None, split: str | None,
    split_lists: tuple[str, ...],
    fractions: tuple[float, float, float], category: str, category_from: str | None,
    category_map: str | None, size_hw: tuple[int, int],
    resize: str, crop_border_px: int, homography: str | None, on_size_mismatch: str,
    thermal_unit: str, counts_to_celsius: tuple[float, float] | None, gray_tolerance: int,
    shard_size: int, workers: int, scheduler: str | None, dataset_name: str | None,
    check: bool, progress: bool | None,
) -> None:
    """Import a pre-aligned RGB-thermal dataset into HDF5 shards, manifest.json, rejects.csv.

    Thermal is stored as the files hold it (8-bit display images as intensity, 16-bit as
    counts), never converted to invented temperatures. Killed imports resume: rerun the same
    command. Example: sedift-data import-aligned LLVIP/ --profile llvip --out data/llvip
    """
    from sedift_data import Geometry, ImportConfig, read_homography
    from sedift_data import import_aligned as run_import

    try:
        config = ImportConfig(
            src=src, out=out, profile=profile, rgb_glob=rgb_glob, thermal_glob=thermal_glob,
            pair_by=pair_by,  # type: ignore[arg-type]
            key_regex=key_regex, pairs_csv=pairs_csv,
            split=split,  # type: ignore[arg-type]
            fractions=fractions, category=category,
            category_from=category_from,  # type: ignore[arg-type]
            category_map=_parse_map(category_map),
            geometry=Geometry(size_hw=size_hw, resize=resize,  # type: ignore[arg-type]
                              crop_border_px=crop_border_px,
                              rgb_from_thermal=read_homography(homography)
                              if homography else None,
                              on_size_mismatch=on_size_mismatch),  # type: ignore[arg-type]
            thermal_unit=thermal_unit, counts_to_celsius=counts_to_celsius,
            gray_tolerance=gray_tolerance, shard_size=shard_size, workers=workers,
            scheduler=scheduler,
            dataset=dataset_name, split_lists=split_lists,
        )
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    summary = run_import(config, progress=progress, check=check)
    _print_summary(summary)
    sys.exit(summary.exit_status)


def _print_summary(summary: ImportSummary) -> None:
    from sedift_data import REJECT_REASONS

    verb = "would import" if summary.checked else "imported"
    click.echo(f"dataset: {summary.out}  ({summary.pairs_found} pairs found; thermal "
               f"{summary.thermal_unit})")
    categories = sorted({c for per in summary.counts.values() for c in per}) or ["urban"]
    header = ["split", *categories, "total"]
    rows = []
    for split in ("train", "val", "test"):
        per = summary.counts.get(split, {})
        rows.append([split, *(str(per.get(c, 0)) for c in categories), str(sum(per.values()))])
    rows.append(["all", *(str(sum(summary.counts.get(s, {}).get(c, 0) for s in summary.counts))
                          for c in categories), str(summary.total)])
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    click.echo(f"{verb}: {summary.total} pairs")
    for row in [header, *rows]:
        click.echo("  " + "  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True)))
    if summary.unpaired_rgb or summary.unpaired_thermal:
        for side, keys in (("RGB", summary.unpaired_rgb), ("thermal", summary.unpaired_thermal)):
            if keys:
                first = ", ".join(keys[:3]) + (", ..." if len(keys) > 3 else "")
                click.echo(f"unpaired {side}: {len(keys)} (first: {first})")
    if summary.rejects:
        where = "" if summary.checked else f" (see {summary.out / 'rejects.csv'})"
        click.echo(f"rejected: {len(summary.rejects)}{where}")
        for reason, n in summary.reject_counts.items():
            click.echo(f"  {reason:<22} {n:>5}  {REJECT_REASONS.get(reason, '')}")
    else:
        click.echo("rejected: none")
    if summary.checked:
        click.echo("check only: nothing was written")
    else:
        click.echo(f"shards: {summary.shards_built} built, {summary.shards_skipped} already "
                   f"finished; {summary.elapsed_s:.1f} s")
        if summary.manifest is not None:
            click.echo(f"manifest: {summary.manifest}")
