"""`sedift evaluate` and `sedift compare` on a tiny dataset with constructed checkpoints."""

from __future__ import annotations

import json
import pathlib

import pytest
from click.testing import CliRunner

from sedift_cli.model import cli


def _checkpoint(data: pathlib.Path, run: pathlib.Path, arch: str) -> pathlib.Path:
    pytest.importorskip("torch")
    from sedift_model.testing import write_untrained_checkpoint

    return write_untrained_checkpoint(data, run, arch=arch)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pathlib.Path]:
    from sedift_data.testing import write_tiny_dataset

    root = tmp_path_factory.mktemp("cli-eval")
    data = write_tiny_dataset(root / "data", n_per_split=(4, 2, 4), size_hw=(48, 64))
    return {"data": data, **{a: _checkpoint(data, root / "runs" / a, a)
                             for a in ("regular", "augmented")}}


def test_evaluate_then_compare(runs: dict[str, pathlib.Path], tmp_path: pathlib.Path) -> None:
    runner = CliRunner()
    for arch in ("regular", "augmented"):
        result = runner.invoke(cli, ["evaluate", str(runs[arch]), str(runs["data"]),
                                     "--out", str(tmp_path / arch), "--examples", "1"])
        assert result.exit_code == 0, result.output
        assert f"{arch.capitalize()}, L1, rgb2thermal: 4 images" in result.output
        assert "| Network Architecture and Loss | RGB-Thermal Objects" in result.output
        assert "Area Under Curve (AUC)" in result.output
        assert f"report: {tmp_path / arch / 'report.json'}" in result.output
        assert f"plot:   {tmp_path / arch / 'roc_sift.png'}" in result.output
        report = json.loads((tmp_path / arch / "report.json").read_text())
        assert report["n_images"] == 4 and report["arch"] == arch

    result = runner.invoke(cli, ["compare", str(tmp_path / "regular"),
                                 str(tmp_path / "augmented"), "--out", str(tmp_path / "cmp")])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    regular = [i for i, line in enumerate(lines) if line.startswith("| Regular, L1 |")]
    augmented = [i for i, line in enumerate(lines) if line.startswith("| Augmented, L1 |")]
    assert regular and augmented and regular[0] < augmented[0]  # one L1 table, order kept
    assert "|  | Regular, L1 |" in result.output and "|  | Augmented, L1 |" in result.output
    assert (tmp_path / "cmp" / "compare.md").is_file()
    assert (tmp_path / "cmp" / "roc_sift_rgb2thermal.png").is_file()


def test_evaluate_default_out_beside_checkpoint(runs: dict[str, pathlib.Path]) -> None:
    result = CliRunner().invoke(cli, ["evaluate", str(runs["regular"]), str(runs["data"]),
                                      "--features", "orb", "--examples", "0", "--no-baseline"])
    assert result.exit_code == 0, result.output
    out = runs["regular"].parent / "eval-test"
    assert (out / "report.json").is_file() and (out / "tables.md").is_file()
    assert "no prediction" not in (out / "tables.md").read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [(["--features", "sift,akaze"], "unknown feature"),
     (["--keypoints", "1"], "n_keypoints"),
     (["--split", "nosuch"], "unknown split")],
)
def test_evaluate_bad_options_fail_cleanly(runs: dict[str, pathlib.Path], args: list[str],
                                           message: str, tmp_path: pathlib.Path) -> None:
    result = CliRunner().invoke(cli, ["evaluate", str(runs["regular"]), str(runs["data"]),
                                      "--out", str(tmp_path), *args])
    assert result.exit_code != 0
    assert message in result.output
    assert "Traceback" not in result.output


def test_evaluate_missing_checkpoint_fails_cleanly(runs: dict[str, pathlib.Path],
                                                   tmp_path: pathlib.Path) -> None:
    result = CliRunner().invoke(cli, ["evaluate", str(tmp_path / "none.pt"), str(runs["data"])])
    assert result.exit_code != 0
    assert "none.pt" in result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)
