"""``--no-progress`` (cli/_options.no_progress_option): the flag becomes the library's value."""

from __future__ import annotations

import click
from click.testing import CliRunner

from sedift_cli._options import NO_PROGRESS, no_progress_option
from sedift_cli.data import cli
from sedift_cli.model import cli as model_cli


def test_the_flag_gives_false_and_its_absence_none() -> None:
    @click.command()
    @NO_PROGRESS
    def cmd(progress: bool | None) -> None:
        click.echo(repr(progress))

    runner = CliRunner()
    assert runner.invoke(cmd, []).output.strip() == "None"  # tqdm: a bar on a terminal only
    assert runner.invoke(cmd, ["--no-progress"]).output.strip() == "False"


def test_an_alias_names_the_same_flag() -> None:
    @click.command()
    @no_progress_option("--quiet", help="No bar.")
    def cmd(progress: bool | None) -> None:
        click.echo(repr(progress))

    result = CliRunner().invoke(cmd, ["--quiet"])
    assert result.output.strip() == "False"
    assert "--no-progress, --quiet" in CliRunner().invoke(cmd, ["--help"]).output


def test_every_command_that_draws_a_bar_has_the_flag() -> None:
    for name in ("build-dataset", "import-aligned", "export", "verify", "synth", "calibrate"):
        out = CliRunner().invoke(cli, [name, "--help"]).output
        assert "--no-progress" in out, name
    out = CliRunner().invoke(cli, ["weather", "prefetch", "--help"]).output
    assert "--no-progress" in out
    for name in ("train", "evaluate"):
        assert "--no-progress" in CliRunner().invoke(model_cli, [name, "--help"]).output, name
