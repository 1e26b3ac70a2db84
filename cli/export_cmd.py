"""``sedift-data export``: a sedift dataset -> pix2pix A|B images or plain folders (thin)."""

from __future__ import annotations

import click

from sedift_cli._options import NO_PROGRESS


@click.command()
@click.argument("data", type=click.Path(exists=True))
@click.argument("out", type=click.Path(file_okay=False))
@click.option("--format", "fmt", type=click.Choice(["folders", "pix2pix"]), required=True,
              help="folders: rgb/<split>/ + thermal/<split>/ in the shards' unit (8-bit PNG "
              "intensity, 16-bit PNG counts, float TIFF °C) and pairs.csv, re-importable with "
              "'import-aligned --profile folders'; pix2pix: <split>/NAME.png with A = RGB "
              "left and B = thermal (8-bit gray) right.")
@NO_PROGRESS
def export(data: str, out: str, fmt: str, progress: bool | None) -> None:
    """Write the pairs of dataset DATA as image folders under OUT, one folder per split."""
    from sedift_data import export_dataset

    summary = export_dataset(data, format=fmt, out=out,  # type: ignore[arg-type]
                             progress=progress)
    per = ", ".join(f"{s} {n}" for s, n in summary.counts.items())
    click.echo(f"exported {summary.total} pairs ({per}; thermal {summary.thermal_unit}) as "
               f"{summary.format} to {summary.out}")
