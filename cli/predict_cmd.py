"""``sedift predict CHECKPOINT INPUT... --out DIR``: apply a trained network."""

from __future__ import annotations

import datetime as dt
import pathlib

import click

from sedift_cli._options import DEVICE


def _parse_time(text: str | None) -> dt.datetime | None:
    if text is None:
        return None
    try:
        value = dt.datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise click.BadParameter(f"not an ISO 8601 time: {text!r}", param_hint="--time") from None
    if value.utcoffset() is None:
        raise click.BadParameter("give a zone, e.g. 2024-06-01T12:00Z or +02:00",
                                 param_hint="--time")
    return value


def _read_history(path: pathlib.Path | None) -> tuple[float, ...] | None:
    if path is None:
        return None
    text = path.read_text(encoding="utf-8").replace(",", " ").replace(";", " ")
    try:
        values = tuple(float(v) for v in text.split())
    except ValueError:
        raise click.BadParameter(
            f"{path}: expected 72 numbers (°C)", param_hint="--history"
        ) from None
    if len(values) != 72:
        raise click.BadParameter(f"{path}: expected 72 numbers (°C), found {len(values)}",
                                 param_hint="--history")
    return values


@click.command()
@click.argument("checkpoint", type=click.Path(path_type=pathlib.Path, dir_okay=False))
@click.argument("inputs", nargs=-1, required=True,
                type=click.Path(path_type=pathlib.Path, exists=True))
@click.option("--out", type=click.Path(path_type=pathlib.Path, file_okay=False), required=True,
              help="Output folder for NAME.tiff, NAME.png, NAME_side.png and predictions.csv.")
@click.option("--split", default="test", show_default=True,
              help="Split to predict when an INPUT is a dataset folder.")
@click.option("--rig", default=None,
              help="Rig file or name used to register FLIR captures [default: flir-one-pro].")
@click.option("--time", "time_text", default=None,
              help="Capture time with zone (ISO 8601, e.g. 2024-06-01T12:00Z) for the weather "
              "history of plain images (overrides the captures' own times).")
@click.option("--lat", type=float, default=None, help="Latitude (signed degrees) for the weather.")
@click.option("--lon", type=float, default=None, help="Longitude (signed degrees) for the weather.")
@click.option("--history", type=click.Path(path_type=pathlib.Path, dir_okay=False, exists=True),
              default=None,
              help="A text file of 72 hourly air temperatures (°C, oldest first) used for every "
              "input, instead of a weather lookup.")
@click.option("--weather-csv", type=click.Path(path_type=pathlib.Path, exists=True),
              default=None,
              help="Look histories up in this time_utc,temp_c CSV (the csv weather provider).")
@click.option("--weather-store", type=click.Path(path_type=pathlib.Path), default=None,
              help="The weather store (SQLite) [default: the user cache].")
@click.option("--offline", is_flag=True,
              help="Never go online for weather; answer from the store (or --weather-csv).")
@click.option("--max-images", type=int, default=None,
              help="At most this many images of a dataset input, evenly spaced.")
@click.option("--no-side", is_flag=True, help="Do not draw NAME_side.png.")
@DEVICE
def predict(
    checkpoint: pathlib.Path,
    inputs: tuple[pathlib.Path, ...],
    out: pathlib.Path,
    split: str,
    rig: str | None,
    time_text: str | None,
    lat: float | None,
    lon: float | None,
    history: pathlib.Path | None,
    weather_csv: pathlib.Path | None,
    weather_store: pathlib.Path | None,
    offline: bool,
    max_images: int | None,
    no_side: bool,
    device: str,
) -> None:
    """Predict the other modality with the network in CHECKPOINT.

    INPUT may be FLIR captures (files, folders or a paired layout; registered with --rig and
    shown next to their real other modality), plain images (an RGB PNG/JPEG for an
    rgb2thermal network, a float32 °C TIFF for thermal2rgb), or a dataset folder (--split).
    An augmented network needs each input's 72-hour weather history: from --history, from
    --time/--lat/--lon, or from a capture's own time and GPS position.

    Writes NAME.tiff (float32: °C, counts or 0..255 intensity for thermal, as the
    training data held it; gray levels 0..255 for RGB), NAME.png (16-bit centi-kelvin for °C
    thermal, 16-bit counts; 8-bit for intensity thermal and gray), NAME_side.png and
    predictions.csv. Intensity (8-bit AGC) predictions are stretched per image like the
    training targets.
    """
    from sedift_data import WeatherConfig
    from sedift_model import PredictConfig
    from sedift_model.predict import predict as run_predict

    weather = None
    if weather_csv is not None or weather_store is not None or offline:
        weather = WeatherConfig(
            provider="csv" if weather_csv is not None else "open-meteo",
            path=None if weather_csv is None else str(weather_csv),
            store_path=None if weather_store is None else str(weather_store),
            offline=offline,
        )
    try:
        config = PredictConfig(
            checkpoint=checkpoint, inputs=inputs, out=out, split=split, rig=rig,
            time_utc=_parse_time(time_text), lat=lat, lon=lon,
            weather_c=_read_history(history), weather=weather, max_images=max_images,
            side_by_side=not no_side, device=device,
        )
    except ValueError as err:
        raise click.UsageError(str(err)) from err
    result = run_predict(config)
    for item in result.items:
        if item.ok:
            extra = "" if item.l1 is None else f"  L1 {item.l1:.3f}"
            if item.l1_c is not None:
                extra += f" ({item.l1_c:.2f} °C)"
            click.echo(f"ok      {item.name}: {item.outputs['tiff']}{extra}")
        else:
            click.echo(f"failed  {item.source}: {item.failure}")
    click.echo(f"{result.n_ok} of {len(result.items)} predicted ({result.arch}, "
               f"{result.direction}); list: {result.csv_path}")
    if result.n_ok == 0:
        raise click.exceptions.Exit(1)
