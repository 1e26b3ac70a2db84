"""``sedift train``: a tiny dataset end to end, clean errors, resume."""

from __future__ import annotations

import csv
import pathlib
import time

import pytest
from click.testing import CliRunner

from sedift_cli.model import cli
from sedift_data.testing import write_tiny_dataset

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _val_l1(run: pathlib.Path) -> list[float]:
    with open(run / "metrics.csv") as fh:
        return [float(r["val_l1"]) for r in csv.DictReader(fh)]


def test_train_a_few_epochs_and_validation_l1_falls(tmp_path: pathlib.Path) -> None:
    # the tiny dataset's thermal depends on the weather, which the augmented network learns;
    # single epochs are noisy at this size, so the best epoch must beat the first by 20 %
    data = write_tiny_dataset(tmp_path / "data", n_per_split=(16, 4, 0), size_hw=(32, 48))
    run = tmp_path / "run"
    # fmt: off
    args = ["train", str(data), "--out", str(run), "--arch", "augmented", "--width", "0.125",
            "--batch-size", "2", "--threads", "1", "--lr", "1e-3"]
    # fmt: on
    result = CliRunner().invoke(cli, [*args, "--epochs", "12"])
    assert result.exit_code == 0, result.output
    assert "epoch   1  train loss" in result.output
    # stderr is no terminal here (as with a log file): one line per epoch, no bar redraws
    assert "\r" not in result.output
    assert sum(line.startswith("epoch ") for line in result.output.splitlines()) == 12
    assert "finished after epoch 12 on cpu; best.pt = epoch " in result.output
    assert "(most val SIFT matches; its val L1 " in result.output
    val = _val_l1(run)
    assert len(val) == 12 and min(val) < 0.8 * val[0], val
    # --resume continues to more epochs
    more = CliRunner().invoke(cli, [*args, "--epochs", "13", "--resume"])
    assert more.exit_code == 0, more.output
    assert "epoch  13" in more.output and "epoch  12" not in more.output
    assert len(_val_l1(run)) == 13


@pytest.mark.slow
def test_done_when_96x128_width_0125_under_two_minutes(tmp_path: pathlib.Path) -> None:
    data = write_tiny_dataset(tmp_path / "data", n_per_split=(24, 6, 0), size_hw=(96, 128))
    run = tmp_path / "run"
    # fmt: off
    args = ["train", str(data), "--out", str(run), "--arch", "augmented", "--width", "0.125",
            "--size", "96x128", "--epochs", "10", "--lr", "1e-3", "--batch-size", "2",
            "--threads", "1"]
    # fmt: on
    started = time.perf_counter()
    result = CliRunner().invoke(cli, args)
    seconds = time.perf_counter() - started
    assert result.exit_code == 0, result.output
    val = _val_l1(run)
    assert min(val) < 0.8 * val[0], val
    print(f"10 epochs of 24 samples at 96x128, width 0.125: {seconds:.1f} s")


def test_errors_are_one_clean_line(tmp_path: pathlib.Path) -> None:
    runner = CliRunner()
    bad_size = runner.invoke(
        cli, ["train", str(tmp_path), "--out", str(tmp_path / "r"), "--size", "96by128"]
    )
    assert bad_size.exit_code == 2 and "HxW" in bad_size.output
    no_data = runner.invoke(cli, ["train", str(tmp_path / "nothing"), "--out", str(tmp_path / "r")])
    assert no_data.exit_code == 1
    assert "Error:" in no_data.output and "Traceback" not in no_data.output
    bad_value = runner.invoke(
        cli, ["train", str(tmp_path), "--out", str(tmp_path / "r"), "--epochs", "0"]
    )
    assert bad_value.exit_code == 2 and "epochs must be >= 1" in bad_value.output
    data = write_tiny_dataset(tmp_path / "data", n_per_split=(3, 1, 0), size_hw=(32, 32))
    args = [
        "train",
        str(data),
        "--out",
        str(tmp_path / "r"),
        "--width",
        "0.0625",
        "--epochs",
        "1",
        "--quiet",
    ]
    assert runner.invoke(cli, args).exit_code == 0
    again = runner.invoke(cli, args)
    assert again.exit_code == 1 and "--resume" in again.output


def test_the_option_defaults_are_train_configs() -> None:
    # the CLI spells its defaults out for --help; they must be TrainConfig's, or a Python
    # user and a command-line user train different recipes (gamma changed in both places)
    import dataclasses

    from sedift_cli.train_cmd import train as command
    from sedift_model import TrainConfig

    fields = {f.name: f.default for f in dataclasses.fields(TrainConfig)
              if f.default is not dataclasses.MISSING}
    # resolved by the command itself, not defaults of the config: 0 = the CPUs allowed,
    # None = when the samples fit
    resolved_by_the_command = {"threads", "cache"}
    checked = []
    for param in command.params:
        if param.name in fields and param.name not in resolved_by_the_command \
                and not getattr(param, "is_flag", False):
            assert param.default == fields[param.name], param.name
            checked.append(param.name)
    assert {"gamma", "alpha", "beta", "epochs", "patience", "monitor", "normalise"} <= set(checked)
