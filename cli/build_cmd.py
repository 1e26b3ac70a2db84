"""``sedift-data build-dataset``: capture folders -> registered HDF5 shards (thin command)."""

from __future__ import annotations

import logging
import pathlib
import sys
from typing import TYPE_CHECKING, Literal

import click

from sedift_cli._options import DEFAULT_POSITION, DEFAULT_TZ, WEATHER_STORE, no_progress_option
from sedift_cli._types import NumberTuple
from sedift_data import MIN_DEPTH_M

if TYPE_CHECKING:
    from sedift_data import BuildSummary

_EXIT_HELP = (
    "Exit status: 0 when every capture made it into the dataset, otherwise the number of "
    "rejected captures (capped at 100; see rejects.csv); 1 or 2 with an error message when the "
    "build could not run."
)


@click.command(epilog=_EXIT_HELP)
@click.argument(
    "capture_dirs", nargs=-1, required=True, type=click.Path(exists=True, file_okay=False)
)
@click.option("--rig", required=True, help="Rig file (JSON) or rig name such as flir-one-pro.")
@click.option(
    "--out",
    "out",
    required=True,
    type=click.Path(file_okay=False),
    help="Dataset folder to write; rerunning the same command resumes into it.",
)
@click.option(
    "--labels",
    type=click.Path(exists=True, dir_okay=False),
    help="CSV with columns source (or path/file/name) and category; overrides folder names.",
)
@click.option(
    "--weather",
    default="open-meteo",
    show_default=True,
    help="Weather provider: open-meteo, dwd:PATH (CDC hourly TU zip/txt) or csv:PATH "
    "(time_utc,temp_c[,lat,lon]).",
)
@click.option(
    "--split",
    "split",
    type=NumberTuple(3, metavar="TRAIN,VAL,TEST"),
    default="0.9,0.05,0.05",
    show_default=True,
    help="Train,val,test fractions (or percentages), assigned by a stable hash of the content.",
)
@click.option(
    "--group-by",
    type=click.Choice(["none", "folder"]),
    default="none",
    show_default=True,
    help="'folder' keeps every capture of one folder in one split (near-duplicate scenes).",
)
@click.option(
    "--shard-size",
    type=click.IntRange(min=1),
    default=256,
    show_default=True,
    help="Captures per shard file.",
)
@click.option(
    "--workers",
    type=click.IntRange(min=1),
    default=None,
    help="Local worker processes (default: the CPUs this process may use, from its affinity "
    "mask and cgroup quota, not the host's core count).",
)
@click.option(
    "--scheduler",
    default=None,
    metavar="local:N|tcp://HOST:PORT",
    help="Run the work on Dask (pip install 'sedift[dask]'): 'local:N' starts a LocalCluster "
    "of N processes, tcp://HOST:PORT uses a running 'dask scheduler' whose workers see the "
    "same capture paths (a shared file system); output is written by this process only and is "
    "identical to a local build.",
)
@click.option(
    "--compression",
    type=click.Choice(["gzip", "zstd", "lz4", "none"]),
    default="gzip",
    show_default=True,
    help="Shard codec. gzip is read by any HDF5 tool with no plugin; zstd (~3.5x faster to "
    "write, 3x to read, 8% larger) and lz4 (faster still, 27% larger) need hdf5plugin "
    "(pip install 'sedift[codecs]') wherever the shards are read; none is 2.3x larger.",
)
@click.option(
    "--full-decode",
    is_flag=True,
    help="Decode FLIR visible JPEGs at full size (default: at half size when that still covers "
    "the 480x640 grid, which stays within 40 dB PSNR of the full decode and is faster).",
)
@click.option("--offline", is_flag=True, help="Never use the network; weather from the store only.")
@click.option(
    "--plane-depth",
    type=click.FloatRange(min=0, min_open=True),
    default=None,
    help="Register on a plane at this depth in metres instead of at infinity (close scenes).",
)
@click.option(
    "--min-depth",
    type=click.FloatRange(min=0, min_open=True),
    default=MIN_DEPTH_M,
    show_default=True,
    help="Minimum scene depth in metres for the parallax bound recorded per capture.",
)
@DEFAULT_POSITION
@DEFAULT_TZ
@WEATHER_STORE
@click.option(
    "--allow-gaps",
    is_flag=True,
    help="Keep captures whose weather history has long gaps (NaN there) instead of rejecting.",
)
@no_progress_option(
    help="No progress bars (drawn only when stderr is a terminal anyway); without bars, each "
    "finished shard is logged on one line."
)
def build_dataset(
    capture_dirs: tuple[str, ...],
    rig: str,
    out: str,
    labels: str | None,
    weather: str,
    split: tuple[float, float, float],
    group_by: Literal["none", "folder"],  # click.Choice guarantees it
    shard_size: int,
    workers: int | None,
    scheduler: str | None,
    compression: str,
    full_decode: bool,
    offline: bool,
    plane_depth: float | None,
    min_depth: float,
    default_position: tuple[float, float] | None,
    default_tz: str | None,
    store: pathlib.Path | None,
    allow_gaps: bool,
    progress: bool | None,
) -> None:
    """Register captures to 480x640 and write HDF5 shards, manifest.json and rejects.csv.

    CAPTURE_DIR folders are searched recursively for FLIR files and paired layouts; each
    capture's category comes from its folder (urban, nature, object; buildings, objects) or
    from --labels. Killed builds resume: rerun the same command.
    """
    from sedift_data import BuildConfig
    from sedift_data import build_dataset as run_build

    try:
        config = BuildConfig(
            capture_dirs=capture_dirs,
            rig=rig,
            out=out,
            labels=labels,
            weather=weather,
            split=split,
            group_by=group_by,
            shard_size=shard_size,
            workers=workers,
            scheduler=scheduler,
            compression=compression,
            reduced_visible=not full_decode,
            offline=offline,
            plane_depth_m=plane_depth,
            min_depth_m=min_depth,
            default_position=default_position,
            default_tz=default_tz,
            store=None if store is None else str(store),
            allow_gaps=allow_gaps,
        )
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    if progress is False or not sys.stderr.isatty():
        # no bars (a log file, or asked): one line per finished shard instead
        logging.getLogger("sedift_data.assemble").setLevel(
            min(logging.INFO, logging.getLogger().getEffectiveLevel())
        )
    summary = run_build(config, progress=progress)
    _print_summary(summary)
    sys.exit(summary.exit_status)


def _print_summary(summary: BuildSummary) -> None:
    from sedift_data import REJECT_REASONS

    categories = sorted({c for per in summary.counts.values() for c in per})
    header = ["split", *categories, "total"]
    rows = []
    for split in ("train", "val", "test"):
        per = summary.counts.get(split, {})
        rows.append([split, *(str(per.get(c, 0)) for c in categories), str(sum(per.values()))])
    totals = [
        "all",
        *(
            str(sum(summary.counts.get(s, {}).get(c, 0) for s in summary.counts))
            for c in categories
        ),
        str(summary.total),
    ]
    rows.append(totals)
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(len(header))]
    click.echo(f"dataset: {summary.out}  ({summary.captures} captures found)")
    for row in [header, *rows]:
        click.echo("  " + "  ".join(cell.rjust(w) for cell, w in zip(row, widths, strict=True)))
    click.echo(
        f"shards: {summary.shards_built} built, {summary.shards_skipped} already finished; "
        f"weather requests: {summary.weather_requests}; {summary.elapsed_s:.1f} s"
    )
    if summary.rejects:
        click.echo(f"rejected: {len(summary.rejects)} (see {summary.out / 'rejects.csv'})")
        for reason, n in summary.reject_counts.items():
            click.echo(f"  {reason:<20} {n:>5}  {REJECT_REASONS.get(reason, '')}")
    else:
        click.echo("rejected: none")
    if summary.manifest is not None:
        click.echo(f"manifest: {summary.manifest}")
