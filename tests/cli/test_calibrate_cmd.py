"""``sedift-data calibrate``: board folder -> rig file + report + summary; --from-pip; errors."""

from __future__ import annotations

import json
import pathlib

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from sedift_cli.data import cli
from sedift_data.calibration._synthetic import write_paired_board_set
from sedift_data.calibration.boards import BoardSpec
from sedift_data.rig import Camera, Rig, read_rig


@pytest.fixture(scope="module")
def boards(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    rgb = Camera(
        K=[[400.0, 0, 239.5], [0, 400.0, 179.5], [0, 0, 1]],
        dist=[-0.1, 0.02, 0, 0, 0],
        size_wh=(480, 360),
    )
    th = Camera(
        K=[[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]],
        dist=[-0.15, 0.05, 0, 0, 0],
        size_wh=(320, 240),
    )
    R, _ = cv2.Rodrigues(np.radians([0.3, -0.4, 0.1]))
    rig = Rig(rgb=rgb, thermal=th, R=R, t=[-0.01, 0.0, 0.0], source="truth")
    folder = tmp_path_factory.mktemp("cli_boards")
    write_paired_board_set(
        folder,
        rig,
        BoardSpec(corners=(7, 5), square_mm=50),
        n_views=6,
        seed=3,
        distance_m=(0.6, 1.1),
    )
    return folder


def test_calibrate_writes_rig_report_and_prints_summary(
    boards: pathlib.Path, tmp_path: pathlib.Path
) -> None:
    out, report = tmp_path / "rig.json", tmp_path / "report"
    result = CliRunner().invoke(
        cli,
        [
            "calibrate",
            str(boards),
            "--board",
            "chessboard",
            "--corners",
            "7x5",
            "--square-mm",
            "50",
            "--detector",
            "classic",
            "--out",
            str(out),
            "--report",
            str(report),
        ],
    )
    assert result.exit_code == 0, result.output
    assert (
        "verdict" in result.output and "stereo RMS" in result.output and "parallax" in result.output
    )
    rig = read_rig(out)
    assert rig.source == "board" and rig.board["corners"] == [7, 5]
    assert rig.rgb.fx == pytest.approx(400.0, rel=0.01)
    assert (report / "report.json").is_file() and (report / "per_view_errors.png").is_file()
    assert json.loads((report / "report.json").read_text())["verdict"]["level"] in (
        "good",
        "usable",
        "poor",
    )


def test_calibrate_errors_are_one_line(boards: pathlib.Path, tmp_path: pathlib.Path) -> None:
    runner = CliRunner()
    r = runner.invoke(cli, ["calibrate", str(tmp_path / "missing")])
    assert r.exit_code != 0 and "board folder not found" in r.output and "Traceback" not in r.output
    r = runner.invoke(cli, ["calibrate", str(boards), "--corners", "banana"])
    assert r.exit_code == 2 and "COLSxROWS" in r.output
    r = runner.invoke(cli, ["calibrate", str(boards), "--refine", "joint", "--tz-zero"])
    assert r.exit_code == 2 and "joint" in r.output
    r = runner.invoke(cli, ["calibrate", str(boards), "--board", "charuco", "--dictionary", "NOPE"])
    assert r.exit_code == 2 and "unknown ArUco dictionary" in r.output
    r = runner.invoke(cli, ["calibrate", str(boards), "--square-mm", "-3"])
    assert r.exit_code == 2 and "square_mm" in r.output
    r = runner.invoke(cli, ["calibrate"])
    assert r.exit_code == 2 and "exactly one board folder" in r.output
    r = runner.invoke(cli, ["calibrate", "--from-pip"])
    assert r.exit_code == 2


def test_from_pip(shared_samples: pathlib.Path, tmp_path: pathlib.Path) -> None:
    flir = shared_samples / "flir" / "flir_one_example.jpg"
    out = tmp_path / "pip.json"
    r = CliRunner().invoke(cli, ["calibrate", "--from-pip", str(flir), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "factory-pip" in r.output
    assert read_rig(out).source == "factory-pip"
