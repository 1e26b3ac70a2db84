"""``sedift-data inspect PATH``: summarise a capture (FLIR file or pair), a shard or a dataset."""

from __future__ import annotations

import json
import pathlib
from typing import Any, Protocol

import click


class _Summary(Protocol):
    def to_dict(self) -> dict[str, Any]: ...

    def to_text(self) -> str: ...


def _describe(path: pathlib.Path) -> _Summary:
    """Pick the library summariser for what ``path`` is (one branch per kind of input)."""
    if path.is_dir() or path.suffix.lower() in (".h5", ".hdf5"):
        from sedift_data import describe_path

        return describe_path(path)
    from sedift_data import describe_capture

    return describe_capture(path)


@click.command()
@click.argument("path", type=click.Path(path_type=pathlib.Path))
@click.option("--json", "as_json", is_flag=True, help="Print the summary as JSON instead of text.")
@click.option(
    "--preview",
    type=click.Path(path_type=pathlib.Path, dir_okay=False),
    help="Shard or dataset only: also write a PNG contact sheet of 8 RGB/thermal pairs here.",
)
def inspect(path: pathlib.Path, as_json: bool, preview: pathlib.Path | None) -> None:
    """Summarise PATH: a FLIR radiometric JPEG/FFF file, one pair of the paired layout
    (its thermal or rgb file), an HDF5 shard (.h5) or a dataset folder.

    For a capture: camera, image sizes, raw and temperature range, capture time (UTC and
    local) and its source, position, Planck and object parameters, and the PiP alignment
    record. For a shard or dataset: counts per split and category, sizes, time and
    temperature ranges.
    """
    summary = _describe(path)
    if as_json:
        click.echo(json.dumps(summary.to_dict(), indent=2, allow_nan=False, default=str))
    else:
        click.echo(summary.to_text())
    if preview is not None:
        if not (path.is_dir() or path.suffix.lower() in (".h5", ".hdf5")):
            raise click.UsageError("--preview needs a shard (.h5) or a dataset folder")
        from sedift_data import contact_sheet, open_dataset

        click.echo(f"preview   {contact_sheet(open_dataset(path), preview, n=8)}")
