"""``sedift-data export-rig``: a rig file to OpenCV, ROS or Kalibr calibration files."""

from __future__ import annotations

import pathlib

import click


@click.command("export-rig")
@click.argument("rig")
@click.option(
    "--format",
    "fmt",
    type=click.Choice(["opencv", "ros", "kalibr"]),
    required=True,
    help="opencv: one FileStorage YAML (K1 D1 K2 D2 R T E F, homography, sizes); "
    "ros: a folder with rgb.yaml and thermal.yaml (camera_info, rectified P); "
    "kalibr: a camchain.yaml (pinhole-radtan, T_cn_cnm1).",
)
@click.option(
    "--drop-k3",
    is_flag=True,
    help="kalibr: write a rig whose k3 != 0 without it (radtan has no k3; approximate).",
)
@click.argument("out", type=click.Path(path_type=pathlib.Path))
def export_rig(rig: str, fmt: str, drop_k3: bool, out: pathlib.Path) -> None:
    """Write the rig RIG (a rig file, or a shipped name like flir-one-pro) as OUT.

    Camera 1 / cam0 / left is the RGB camera, camera 2 / cam1 the thermal one; translations in
    metres. `sedift-data calibrate --from FORMAT FILE` reads these files back into a rig file.

    Example: sedift-data export-rig calib/my-rig.json --format ros ros_calib/
    """
    from sedift_data import export_rig as export
    from sedift_data import read_rig

    paths = export(read_rig(rig), fmt, out, drop_k3=drop_k3)  # type: ignore[arg-type]
    for p in paths:
        click.echo(f"wrote {p}")
