"""``sedift-data weather``: the 72-hour temperature history, its store, prefetch and import."""

from __future__ import annotations

import json
from collections.abc import Callable
from datetime import datetime
from pathlib import Path
from typing import Any, Literal

import click

from sedift_cli._options import DEFAULT_POSITION, DEFAULT_TZ, NO_PROGRESS, WEATHER_STORE

_ATTRIBUTION = {
    "open-meteo": "Weather data by Open-Meteo.com (CC BY 4.0)",
    "dwd": "Datenbasis: Deutscher Wetterdienst",
    "csv": "local CSV",
}


def _common(func: Callable[..., Any]) -> Callable[..., Any]:
    """The options every weather subcommand shares."""
    options = [
        click.option("--provider", type=click.Choice(["open-meteo", "dwd", "csv"]),
                     default="open-meteo", show_default=True,
                     help="Where temperatures come from: the Open-Meteo archive API, DWD CDC "
                          "hourly station files, or a local time_utc,temp_c CSV."),
        click.option("--source", type=click.Path(path_type=Path),
                     help="For --provider dwd: a stundenwerte_TU_*.zip, produkt_tu_stunde_*.txt "
                          "or a folder of them (station list beside it); for csv: the CSV file."),
        WEATHER_STORE,
        click.option("--open-meteo-url", envvar="SEDIFT_OPEN_METEO_URL",
                     help="Base URL of the Open-Meteo archive API (default "
                          "$SEDIFT_OPEN_METEO_URL or https://archive-api.open-meteo.com)."),
        click.option("--model", default=None,
                     help="Provider model (Open-Meteo 'models=', default best_match); pin it "
                          "(e.g. era5_land) for reproducible datasets."),
        click.option("--offline", is_flag=True,
                     help="Never use the network; answer from the store and fail clearly for "
                          "what it lacks."),
        click.option("--max-gap-hours", type=click.IntRange(0, 48), default=3,
                     show_default=True,
                     help="Longest interior run of missing hours that is linearly "
                          "interpolated (and masked); longer or edge gaps fail."),
        click.option("--allow-gaps", is_flag=True,
                     help="Leave longer gaps as NaN instead of failing."),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def _config(opts: dict[str, Any]) -> Any:
    from sedift_data import WeatherConfig

    provider = opts["provider"]
    if provider in ("dwd", "csv") and opts.get("source") is None:
        raise click.UsageError(f"--provider {provider} needs --source PATH")
    return WeatherConfig(
        provider=provider,
        path=None if opts.get("source") is None else str(opts["source"]),
        store_path=None if opts.get("store") is None else str(opts["store"]),
        open_meteo_url=opts.get("open_meteo_url"),
        model=opts.get("model"),
        offline=bool(opts.get("offline")),
        max_gap_hours=int(opts.get("max_gap_hours", 3)),
        allow_gaps=bool(opts.get("allow_gaps")),
    )


@click.group()
def weather() -> None:
    """The 72-hour 2 m air temperature history before each capture, and its local store.

    Values are hourly, oldest first: value k is the reading at (capture hour - 72 h + k h),
    in UTC. Everything fetched lands in one SQLite store, so a rebuild makes no request.
    The free Open-Meteo API is for non-commercial use (CC BY 4.0 attribution).
    """


@weather.command("history")
@click.option("--lat", type=click.FloatRange(-90, 90), required=True,
              help="Latitude in signed degrees (north positive).")
@click.option("--lon", type=click.FloatRange(-180, 180), required=True,
              help="Longitude in signed degrees (east positive).")
@click.option("--time", "time_text", required=True,
              help="Capture time, ISO 8601 with Z or an offset (2024-03-01T12:00:00Z); a time "
                   "without zone is local time at --lat/--lon.")
@click.option("--json", "as_json", is_flag=True, help="Print the history as JSON.")
@DEFAULT_TZ
@_common
def history(lat: float, lon: float, time_text: str, as_json: bool, default_tz: str | None,
            **opts: Any) -> None:
    """Print the 72 hourly temperatures before one capture."""
    from sedift_data import Position, WeatherClient, resolve_capture_time

    try:
        t = datetime.fromisoformat(time_text)
    except ValueError as err:
        raise click.BadParameter(f"{time_text!r} is not ISO 8601", param_hint="--time") from err
    aware = t if t.tzinfo is not None else None
    time_utc, source = resolve_capture_time(aware, None if aware else t, Position(lat, lon),
                                            default_tz=default_tz)
    config = _config(opts)
    with WeatherClient(config) as client:
        hist = client.history(time_utc, lat, lon)
    if as_json:
        data = hist.to_dict()
        data["capture_utc"] = time_utc.strftime("%Y-%m-%dT%H:%M:%SZ")
        data["time_source"] = source
        click.echo(json.dumps(data, indent=1))
        return
    click.echo(f"capture {time_utc:%Y-%m-%dT%H:%M:%SZ} ({source}); {hist.provider} "
               f"{hist.model} cell {hist.cell}; {_ATTRIBUTION[hist.provider]}")
    for when, value, filled in zip(hist.times_utc, hist.temp_c, hist.interpolated, strict=True):
        mark = " (interpolated)" if filled else ""
        click.echo(f"  {when:%Y-%m-%dT%H:%MZ}  {value:7.2f} °C{mark}")


@weather.command("prefetch")
@click.argument("capture_dirs", nargs=-1, required=True,
                type=click.Path(exists=True, file_okay=False, path_type=Path))
@DEFAULT_POSITION
@DEFAULT_TZ
@NO_PROGRESS
@_common
def prefetch(capture_dirs: tuple[Path, ...], default_position: tuple[float, float] | None,
             default_tz: str | None, progress: bool | None, **opts: Any) -> None:
    """Fetch into the store the weather of every capture under CAPTURE_DIRS.

    One request per grid cell and time span; what the store already holds is not asked again.
    Captures are taken or left out by the same rules as build-dataset (--default-position,
    --default-tz), so a later build-dataset asks for nothing more.
    """
    from sedift_data import check_zone, prefetch_capture_dirs

    if default_tz is not None:
        try:
            check_zone(default_tz)
        except ValueError as err:
            raise click.BadParameter(str(err), param_hint="--default-tz") from None
    result = prefetch_capture_dirs(list(capture_dirs), _config(opts),
                                   default_position=default_position, default_tz=default_tz,
                                   progress=progress)
    s = result.stats
    click.echo(f"captures: {result.captures}  with time and position: {result.queries}  "
               f"skipped: {len(result.skipped)}")
    if result.time_sources:
        click.echo("time from: " + ", ".join(f"{k} {v}" for k, v in
                                             sorted(result.time_sources.items())))
    click.echo(f"cells: {s.cells}  spans fetched: {s.spans}  requests: {s.requests}  "
               f"hours stored: {s.hours_stored}  imported rows: {s.imported_rows}")
    if opts.get("offline") and s.hours_missing:
        click.echo(f"offline: the store lacks {s.hours_missing} needed hours; run this "
                   "prefetch without --offline (same --store) on a connected machine")
    for path, reason in result.skipped[:20]:
        click.echo(f"  skipped {path}: {reason}")
    if len(result.skipped) > 20:
        click.echo(f"  ... and {len(result.skipped) - 20} more")
    for f in s.failures:
        click.echo(f"  refused {f.cell} {f.start_day}..{f.end_day}: {f.reason}")


@weather.command("import")
@click.argument("files", nargs=-1, required=True,
                type=click.Path(exists=True, path_type=Path))
@WEATHER_STORE
@click.option("--model", default=None,
              help="Store key for the model (default TT_TU for DWD files, csv for CSV files).")
def import_(files: tuple[Path, ...], store: Path | None, model: str | None) -> None:
    """Import DWD station files (zip, txt, folder) or weather CSVs into the store.

    CSV files (.csv) go in under provider csv, everything else under provider dwd; a file
    imported before (same bytes) is skipped.
    """
    from sedift_data import WeatherClient, WeatherConfig

    for f in files:
        provider: Literal["csv", "dwd"] = "csv" if f.suffix.lower() == ".csv" else "dwd"
        cfg = WeatherConfig(provider=provider, path=str(f), model=model,
                            store_path=None if store is None else str(store))
        with WeatherClient(cfg) as client:
            n = client.import_file(f)
        click.echo(f"{f}: {n} hours imported as {provider}/{cfg.model}"
                   + ("" if n else " (already in the store)"))


@weather.command("export")
@click.argument("out", type=click.Path(dir_okay=False, path_type=Path))
@_common
def export(out: Path, **opts: Any) -> None:
    """Write the store's hours of one provider/model as a time_utc,temp_c[,lat,lon] CSV."""
    from sedift_data import WeatherClient

    opts = {**opts, "source": opts.get("source") or out}
    with WeatherClient(_config(opts)) as client:
        n = client.export_csv(out)
    click.echo(f"{out}: {n} rows")


@weather.command("status")
@WEATHER_STORE
def status(store: Path | None) -> None:
    """Show what the store holds: per provider, model and cell, the hours and their state."""
    from sedift_data import WeatherStore, default_store_path, hour_to_datetime

    path = Path(store) if store is not None else Path(default_store_path())
    if not path.exists():
        click.echo(f"{path}: no store yet (it is created by prefetch, import or history)")
        return
    ws = WeatherStore(path)
    rows = ws.summary()
    click.echo(f"{path}: {len(rows)} cells, {ws.n_requests()} requests logged")
    if rows:
        click.echo(f"  {'provider':<11}{'model':<12}{'cell':<18}{'first (UTC)':<18}"
                   f"{'last (UTC)':<18}{'hours':>7}{'missing':>8}{'final':>7}")
    for r in rows:
        click.echo(f"  {r.provider:<11}{r.model:<12}{r.cell:<18}"
                   f"{hour_to_datetime(r.first_hour):%Y-%m-%dT%H:%MZ}  "
                   f"{hour_to_datetime(r.last_hour):%Y-%m-%dT%H:%MZ}  "
                   f"{r.n_hours:>7}{r.n_missing:>8}{r.n_final:>7}")
    ws.close()
