"""``sedift-data calibrate``: the rig file from board captures, or from the FLIR PiP record."""

from __future__ import annotations

import pathlib
from typing import Literal

import click

from sedift_cli._options import NO_PROGRESS
from sedift_cli._types import NumberTuple
from sedift_data import MIN_DEPTH_M


@click.command()
@click.argument("inputs", nargs=-1, type=click.Path(path_type=pathlib.Path))
@click.option(
    "--board",
    "board_kind",
    type=click.Choice(["chessboard", "circles", "acircles", "charuco"]),
    default="chessboard",
    show_default=True,
    help="Board: chessboard, symmetric (circles) / asymmetric (acircles) circle grid, ChArUco.",
)
@click.option(
    "--corners",
    type=NumberTuple(2, kind=int, seps="x,", metavar="COLSxROWS", positive=True),
    default="9x6",
    show_default=True,
    help="Pattern size COLSxROWS: inner corners (chessboard, ChArUco) or circles (grids).",
)
@click.option(
    "--square-mm",
    type=float,
    default=25.0,
    show_default=True,
    help="Square size (circle spacing for grids), mm.",
)
@click.option(
    "--marker-mm", type=float, default=None, help="ChArUco marker side, mm (default 0.75 x square)."
)
@click.option(
    "--dictionary", default="DICT_4X4_50", show_default=True, help="ChArUco ArUco dictionary name."
)
@click.option(
    "--detector",
    type=click.Choice(["auto", "classic", "sb"]),
    default="auto",
    show_default=True,
    help="Chessboard detector: auto (SB then classic, over pre-processing variants), "
    "classic (OpenCV's samples), sb.",
)
@click.option(
    "--subpix-win",
    type=int,
    default=None,
    help="cornerSubPix half-window of the classic detector (default: adapted to the squares; "
    "11 = OpenCV samples).",
)
@click.option(
    "--fix-k3", is_flag=True, help="Hold the k3 distortion coefficient at 0 (both cameras)."
)
@click.option(
    "--no-reject", is_flag=True, help="Keep every view (no outlier rejection by per-view error)."
)
@click.option(
    "--reject-factor",
    type=float,
    default=3.0,
    show_default=True,
    help="Drop views whose error exceeds this many times the median.",
)
@click.option(
    "--reject-min-px",
    type=float,
    default=1.0,
    show_default=True,
    help="Never drop a view whose error is below this (px).",
)
@click.option(
    "--min-views",
    type=int,
    default=3,
    show_default=True,
    help="Fewest views (and pairs) to solve with.",
)
@click.option(
    "--refine",
    type=click.Choice(["thermal", "joint", "none"]),
    default="thermal",
    show_default=True,
    help="After the stereo solve: refine the thermal camera with the pose (RGB fixed), "
    "both cameras (joint), or nothing.",
)
@click.option(
    "--baseline-mm",
    type=float,
    default=None,
    help="Fix the baseline length to this measured value (mm); direction is solved.",
)
@click.option("--tz-zero", is_flag=True, help="Constrain the translation's z component to 0.")
@click.option(
    "--min-depth-m",
    type=float,
    default=MIN_DEPTH_M,
    show_default=True,
    help="Depth of the headline parallax bound (m).",
)
@click.option(
    "--parallax-tol-px",
    type=float,
    default=5.0,
    show_default=True,
    help="Parallax tolerance: report the depth beyond which the bound stays below it (px).",
)
@click.option(
    "--out",
    type=click.Path(path_type=pathlib.Path, dir_okay=False),
    default=pathlib.Path("rig.json"),
    show_default=True,
    help="Where to write the rig file (or the camera file when only one modality is present).",
)
@click.option(
    "--report",
    "report_dir",
    type=click.Path(path_type=pathlib.Path, file_okay=False),
    default=None,
    help="Also write the report (PNGs, report.json, parallax table, verdict) into this folder.",
)
@click.option(
    "--from",
    "from_format",
    type=click.Choice(["opencv", "ros", "kalibr"]),
    default=None,
    help="No board: build the rig file from another tool's calibration given as INPUTS "
    "(opencv: a FileStorage YAML; ros: the folder with rgb.yaml and thermal.yaml; "
    "kalibr: a camchain.yaml). The reverse of `sedift-data export-rig`.",
)
@click.option(
    "--from-pip",
    is_flag=True,
    help="No board: build the rig from the FLIR PiP record of the FLIR files given as INPUTS.",
)
@click.option(
    "--thermal-fov-deg",
    type=float,
    default=None,
    help="--from-pip: thermal field of view on the long side (default: from the files, else 55).",
)
@click.option(
    "--pip-baseline-mm",
    type=float,
    default=10.0,
    show_default=True,
    help="--from-pip: assumed baseline (the PiP record holds none), mm.",
)
@NO_PROGRESS
def calibrate(
    inputs: tuple[pathlib.Path, ...],
    board_kind: Literal["chessboard", "circles", "acircles", "charuco"],  # click.Choice
    corners: tuple[int, int],
    square_mm: float,
    marker_mm: float | None,
    dictionary: str,
    detector: Literal["auto", "classic", "sb"],
    subpix_win: int | None,
    fix_k3: bool,
    no_reject: bool,
    reject_factor: float,
    reject_min_px: float,
    min_views: int,
    refine: Literal["thermal", "joint", "none"],
    baseline_mm: float | None,
    tz_zero: bool,
    min_depth_m: float,
    parallax_tol_px: float,
    out: pathlib.Path,
    report_dir: pathlib.Path | None,
    from_format: str | None,
    from_pip: bool,
    thermal_fov_deg: float | None,
    pip_baseline_mm: float,
    progress: bool | None,
) -> None:
    """Calibrate the RGB-thermal rig from board captures in INPUTS (one folder).

    The folder holds FLIR board captures (*.jpg), or the paired layout rgb/NAME.(png|jpg) +
    thermal/NAME.(png|tiff|jpg) matched by name; a folder with only rgb/ or only thermal/
    calibrates that camera alone. Writes the rig file (--out), optionally a report, and prints
    a summary with the verdict (good / usable / poor).

    With --from-pip, INPUTS are FLIR files and the rig comes from their factory PiP alignment.
    With --from opencv|ros|kalibr, INPUTS is another tool's calibration file.

    Example: sedift-data calibrate boards/ --board chessboard --corners 9x6 --square-mm 25
    --out calib/my-rig.json --report calib-report/
    """
    from sedift_data import SediftError

    if from_format is not None:
        if len(inputs) != 1:
            raise click.UsageError(f"--from {from_format} needs exactly one file (or ROS folder)")
        from sedift_data import import_rig, write_rig

        imported = import_rig(from_format, inputs[0])  # type: ignore[arg-type]
        write_rig(imported, out)
        click.echo(f"source     {from_format} ({inputs[0]})")
        click.echo(f"baseline   {1000 * imported.baseline_m:.2f} mm")
        click.echo(f"wrote      {out}")
        return
    if from_pip:
        if not inputs:
            raise click.UsageError("--from-pip needs one or more FLIR files")
        from sedift_data import rig_from_pip_files, write_rig

        rig = rig_from_pip_files(
            list(inputs), thermal_fov_deg=thermal_fov_deg, baseline_m=pip_baseline_mm / 1000
        )
        write_rig(rig, out)
        p = rig.parallax
        click.echo(f"source     factory-pip ({len(inputs)} file(s))")
        click.echo(f"rgb fx     {rig.rgb.fx:.2f} px ({rig.rgb.size_wh[0]}x{rig.rgb.size_wh[1]})")
        click.echo(
            f"thermal fx {rig.thermal.fx:.2f} px "
            f"({rig.thermal.size_wh[0]}x{rig.thermal.size_wh[1]})"
        )
        click.echo(
            f"parallax   {p['bound_px'][1]:.2f} px at {p['depths_m'][1]:g} m "
            f"(assumed {pip_baseline_mm:g} mm baseline)"
        )
        click.echo(f"wrote      {out}")
        return
    if len(inputs) != 1:
        raise click.UsageError("give exactly one board folder (or --from-pip with FLIR files)")
    from sedift_data import (
        BoardSpec,
        CalibrationConfig,
        format_calibration_summary,
        run_calibration,
        tqdm_disable,
    )

    try:
        board = BoardSpec(
            kind=board_kind,
            corners=corners,
            square_mm=square_mm,
            marker_mm=marker_mm,
            dictionary=dictionary,
        )
        config = CalibrationConfig(
            board=board,
            detector=detector,
            subpix_win=subpix_win,
            fix_k3=fix_k3,
            reject_outliers=not no_reject,
            reject_factor=reject_factor,
            reject_min_px=reject_min_px,
            min_views=min_views,
            refine=refine,
            baseline_m=None if baseline_mm is None else baseline_mm / 1000,
            tz_zero=tz_zero,
            min_depth_m=min_depth_m,
            parallax_tol_px=parallax_tol_px,
        )
    except ValueError as err:
        if isinstance(err, SediftError):
            raise
        raise click.BadParameter(str(err)) from err
    from tqdm import tqdm

    bar = tqdm(total=None, desc="detecting boards", unit="view", leave=False,
               disable=tqdm_disable(progress))

    def on_view(done: int, total: int, name: str) -> None:
        bar.total = total
        bar.update(done - bar.n)

    try:
        result = run_calibration(
            inputs[0], config, out=out, report_dir=report_dir, on_view=on_view
        )
    finally:
        bar.close()
    click.echo(format_calibration_summary(result))
    click.echo(
        f"{'wrote':<22}  {out}" + ("" if result.rig is not None else " (camera file: one modality)")
    )
    if report_dir is not None:
        click.echo(f"{'report':<22}  {report_dir}")
