"""``sedift-data synth OUT``: write a synthetic FLIR One Pro session with known truth."""

from __future__ import annotations

import datetime as dt
import pathlib
from typing import Literal

import click

from sedift_cli._options import no_progress_option
from sedift_cli._types import NumberTuple


@click.command()
@click.argument("out", type=click.Path(path_type=pathlib.Path, file_okay=False))
@click.option(
    "--captures",
    default=24,
    show_default=True,
    type=click.IntRange(min=0),
    help="Scene captures to render, spread evenly over urban, nature and object.",
)
@click.option(
    "--boards",
    default=15,
    show_default=True,
    type=click.IntRange(min=0),
    help="Heated-chessboard views (for calibrating the rig) to render.",
)
@click.option(
    "--seed",
    default=0,
    show_default=True,
    type=int,
    help="Seed of the rig, scenes, weather and noise; the same seed gives the same files.",
)
@click.option(
    "--start",
    default="2024-03-01",
    show_default=True,
    type=click.DateTime(formats=["%Y-%m-%d"]),
    help="First (local) day of the session.",
)
@click.option(
    "--days",
    default=7,
    show_default=True,
    type=click.IntRange(min=1),
    help="Days the captures are spread over (local daytime 07:30-18:30).",
)
@click.option(
    "--site",
    type=NumberTuple(2, metavar="LAT,LON"),
    default="52.37,9.73",
    show_default=True,
    help="Site position LAT,LON in signed degrees (time zone from the position).",
)
@click.option(
    "--layout",
    type=click.Choice(["flir", "paired"]),
    default="flir",
    show_default=True,
    help="flir: FLIR One Pro radiometric JPEGs; paired: rgb/*.jpg + thermal/*.tiff "
    "(native 160x120 counts) + pairs.csv per folder.",
)
@click.option(
    "--workers",
    default=0,
    show_default=True,
    type=click.IntRange(min=0),
    help="Worker processes (0 = one per CPU core).",
)
@no_progress_option(
    "--quiet", help="No progress bar (drawn only when stderr is a terminal anyway)."
)
def synth(
    out: pathlib.Path,
    captures: int,
    boards: int,
    seed: int,
    start: dt.datetime,
    days: int,
    site: tuple[float, float],
    layout: Literal["flir", "paired"],  # click.Choice guarantees it
    workers: int,
    progress: bool | None,
) -> None:
    """Write a synthetic FLIR One Pro session with known truth into OUT.

    OUT gets truth.json (the true rig, site, board and per capture the depth range and
    >= 20 sample points with their pixels in both cameras and true temperatures),
    rig-truth.json (the true rig as a rig file, for --rig), weather.csv (hourly air
    temperature, UTC), boards/ (chessboard views) and captures/urban|nature|object/.
    An earlier synthetic session in OUT is replaced; any other non-empty folder is refused.
    See docs/synth.md.
    """
    from sedift_data import SynthConfig, synth_session

    lat, lon = site
    try:
        config = SynthConfig(
            captures=captures,
            boards=boards,
            seed=seed,
            start=start.date(),
            days=days,
            lat=lat,
            lon=lon,
            layout=layout,
            workers=workers,
        )
    except ValueError as err:
        raise click.UsageError(str(err)) from None
    result = synth_session(out, config, progress=progress)
    cats = ", ".join(f"{n} {c}" for c, n in result.by_category.items())
    click.echo(f"wrote     {result.out_dir} ({result.layout} layout) in {result.elapsed_s:.1f} s")
    click.echo(f"captures  {result.n_captures} ({cats})")
    click.echo(f"boards    {result.n_boards}")
    if result.first_utc is not None and result.last_utc is not None:
        click.echo(
            f"time      {result.first_utc:%Y-%m-%d %H:%M}Z .. "
            f"{result.last_utc:%Y-%m-%d %H:%M}Z ({result.extra.get('timezone')})"
        )
    if result.depth_range_m is not None:
        lo, hi = result.depth_range_m
        click.echo(f"depth     {lo:.1f} .. {hi:.1f} m")
    click.echo(f"truth     {result.truth_path}")
    click.echo(f"true rig  {result.out_dir / 'rig-truth.json'}")
    click.echo(f"weather   {result.weather_path}")
