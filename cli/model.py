"""``sedift``: train the Se-DIFT network, predict, evaluate and compare runs."""

from __future__ import annotations

import click

from sedift_cli._lazy import LazyGroup, configure_logging

# subcommand -> "module:attribute"; torch is imported inside each command, never here
COMMANDS: dict[str, str] = {
    "train": "sedift_cli.train_cmd:train",
    "predict": "sedift_cli.predict_cmd:predict",
    "evaluate": "sedift_cli.evaluate_cmd:evaluate",
    "compare": "sedift_cli.compare_cmd:compare",
}


@click.group(cls=LazyGroup, lazy_commands=COMMANDS)
@click.version_option(package_name="sedift")
@click.option("-v", "--verbose", count=True, help="More log output (-v info, -vv debug).")
def cli(verbose: int) -> None:
    """Train and evaluate the Se-DIFT intermodal appearance-prediction network.

    Reads datasets written by `sedift-data build-dataset`. `train` fits a network,
    `predict` applies one, `evaluate` computes the paper's L1 and feature-matching tables,
    `compare` puts several evaluation reports side by side.
    """
    configure_logging(verbose)
