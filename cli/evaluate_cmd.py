"""``sedift evaluate CHECKPOINT DATA``: the paper's L1 and feature-matching tables for a run."""

from __future__ import annotations

import pathlib
from typing import TYPE_CHECKING, cast

import click

from sedift_cli._options import DEVICE, NO_PROGRESS
from sedift_cli._types import NumberTuple
from sedift_cli.compare_cmd import parse_features

if TYPE_CHECKING:
    from sedift_model.evaluate.matching import Feature


@click.command()
@click.argument("checkpoint", type=click.Path(path_type=pathlib.Path, dir_okay=False))
@click.argument("data", type=click.Path(path_type=pathlib.Path, file_okay=False))
@click.option("--split", default="test", show_default=True, help="Dataset split to evaluate.")
@click.option(
    "--features",
    default="sift,surf,orb",
    show_default=True,
    help="Comma-separated detectors to match with (sift, surf, orb). SURF is our own "
    "implementation where OpenCV was built without the non-free modules (PyPI builds); see "
    "--surf-impl.",
)
@click.option(
    "--surf-impl",
    type=click.Choice(["auto", "opencv", "sedift"]),
    default="auto",
    show_default=True,
    help="Which SURF runs: auto = OpenCV's where it has one, else ours (sedift_model.surf); "
    "opencv = OpenCV's only (reported unavailable without it); sedift = always ours. The "
    "tables name the implementation that ran.",
)
@click.option(
    "--out",
    type=click.Path(path_type=pathlib.Path, file_okay=False),
    default=None,
    help="Report folder (report.json, tables.md, roc_<feature>.png, examples.png) "
    "[default: eval-<split> beside the checkpoint].",
)
@click.option(
    "--max-distance-px",
    type=float,
    default=5.0,
    show_default=True,
    help="A match is correct when its two keypoints are less than this many pixels apart, "
    "and a query keypoint has a correspondence when some target keypoint is that close "
    "(pixels of the evaluated grid, see --size).",
)
@click.option(
    "--keypoints",
    type=int,
    default=100,
    show_default=True,
    help="Keypoints kept per image (the strongest by detector response).",
)
@click.option(
    "--no-baseline",
    is_flag=True,
    help="Skip the baselines: 'no prediction' (the input matched directly to the target), "
    "'inverted input' (255 - gray) and the 'ceiling' (the real target lightly blurred).",
)
@click.option(
    "--size",
    "size",
    type=NumberTuple(2, kind=int, seps="x*", metavar="HxW", positive=True),
    default=None,
    help="Grid to evaluate on (the prediction is resized to it) [default: the training size, "
    "enlarged to at least 240 rows, at most the stored grid].",
)
@click.option(
    "--ceiling-sigma",
    type=float,
    default=1.0,
    show_default=True,
    help="Gaussian sigma in pixels of the blur applied to the real target for the ceiling.",
)
@click.option(
    "--no-stretch",
    is_flag=True,
    help="Map images to 8 bits linearly from [-1, 1] instead of each image's 1st..99th "
    "percentile before detection.",
)
@click.option(
    "--bilateral-d",
    type=int,
    default=9,
    show_default=True,
    help="Bilateral filter diameter in pixels applied before detection (0 = no filter).",
)
@click.option(
    "--examples", type=int, default=4, show_default=True,
    help="Example triptychs (input, prediction, truth) drawn in examples.png (0 = none).",
)
@click.option("--max-images", type=int, default=None,
              help="Evaluate at most this many images, evenly spaced [default: all].")
@click.option("--batch-size", type=int, default=8, show_default=True,
              help="Images per forward pass.")
@DEVICE
@click.option("--label", default=None,
              help="Row title in the tables [default: from the checkpoint, e.g. 'Augmented, L1'].")
@NO_PROGRESS
def evaluate(
    checkpoint: pathlib.Path,
    data: pathlib.Path,
    split: str,
    features: str,
    surf_impl: str,
    out: pathlib.Path | None,
    max_distance_px: float,
    keypoints: int,
    no_baseline: bool,
    size: tuple[int, int] | None,
    ceiling_sigma: float,
    no_stretch: bool,
    bilateral_d: int,
    examples: int,
    max_images: int | None,
    batch_size: int,
    device: str,
    label: str | None,
    progress: bool | None,
) -> None:
    """Evaluate the network in CHECKPOINT on the DATA split, as the paper does.

    Prints the per-pixel L1 table (Objects / Buildings / Nature / All, in the paper's [-1, 1]
    units and in °C for thermal), and the AUC and EER of intermodal feature matching (SIFT,
    SURF, ORB) for the prediction and for the baselines ("no prediction", "inverted input",
    "ceiling"): positives are the correspondences (query keypoints with a target keypoint
    under --max-distance-px), negatives the wrong matches, the threshold is Lowe's ratio; the
    ranking AUC/EER (positives = the correct matches only) and the counts follow, then the
    prediction's correct share and its ratios to both lower baselines with 95 % bootstrap
    intervals over the image pairs. Writes report.json, the tables as Markdown, ROC curves and
    example triptychs as PNG. Exact definitions: docs/evaluation.md.
    """
    from sedift_model import EvaluationConfig, MatchingConfig
    from sedift_model.evaluate import evaluate as run_evaluation

    out_dir = out if out is not None else checkpoint.parent / f"eval-{split}"
    try:
        matching = MatchingConfig(
            # the names are checked by MatchingConfig (a clear ValueError -> usage error)
            features=cast("tuple[Feature, ...]", parse_features(features)),
            n_keypoints=keypoints,
            max_distance_px=max_distance_px,
            bilateral_d=bilateral_d,
            surf_impl=surf_impl,  # type: ignore[arg-type]  # click.Choice checked the value
        )
        config = EvaluationConfig(
            checkpoint=checkpoint,
            data=data,
            out=out_dir,
            split=split,
            matching=matching,
            baseline=not no_baseline,
            size=size,
            ceiling_sigma_px=ceiling_sigma,
            stretch=not no_stretch,
            n_examples=examples,
            max_images=max_images,
            batch_size=batch_size,
            device=device,
            label=label,
        )
    except ValueError as err:
        raise click.UsageError(str(err)) from err
    report = run_evaluation(config, progress=progress)
    click.echo(
        f"{report.label}, {report.direction}: {report.n_images} images of split "
        f"'{report.split}' in {report.elapsed_s:.1f} s\n"
    )
    click.echo((out_dir / "tables.md").read_text(encoding="utf-8"))
    for f, per in report.matching.items():
        why = per["prediction"].unavailable
        if why:
            click.echo(f"note: {f.upper()} unavailable: {why}")
    click.echo(f"report: {out_dir / 'report.json'}")
    for name, file in report.files.items():
        if name.startswith("roc_") or name == "examples":
            click.echo(f"plot:   {out_dir / file}")
