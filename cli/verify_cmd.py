"""``sedift-data verify DATA``: check a dataset folder against its manifest."""

from __future__ import annotations

import pathlib

import click

from sedift_cli._options import NO_PROGRESS


@click.command()
@click.argument("data", type=click.Path(path_type=pathlib.Path, file_okay=False))
@click.option(
    "--no-checksums",
    is_flag=True,
    help="Skip the SHA-256 of every shard (reads every byte); sizes, counts and schema are "
    "still checked.",
)
@NO_PROGRESS
def verify(data: pathlib.Path, no_checksums: bool, progress: bool | None) -> None:
    """Check the dataset folder DATA against its manifest.json.

    Checks the schema version, the sample counts, the sizes and SHA-256 checksums of every
    shard, shards missing from disk or from the manifest, and leftover .tmp files. Prints
    every problem found; the exit status is 0 when there is none, 1 otherwise.
    """
    from sedift_data import verify_dataset

    report = verify_dataset(data, checksums=not no_checksums, progress=progress)
    click.echo(report.to_text())
    if not report.ok:
        raise click.exceptions.Exit(1)
