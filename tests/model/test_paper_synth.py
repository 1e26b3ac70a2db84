"""Issue 8's done-when on a synthetic session (slow; excluded from the default suite).

Run with ``python -m pytest -m slow tests/model/test_paper_synth.py`` (about 9 minutes on 2
CPU cores). It runs exactly the default setting of ``benchmarks/bench_paper.py`` for seed 0.
"""

from __future__ import annotations

import pathlib
from typing import Any

import pytest


@pytest.mark.slow
def test_synth_session_augmented_beats_regular_and_prediction_beats_no_prediction(
    tmp_path: pathlib.Path, bench_paper: Any,
) -> None:
    """Same synthetic session, budget and seed (80 captures -> 48 train / 6 val / 26 test
    images at 120x160, 200 epochs, width 0.125): the weather history lowers L1, and matching
    the augmented network's prediction against the real thermal image beats matching the RGB
    input on AUC and EER (the correspondence ROC of the tables, docs/evaluation.md) and on
    recall, for SIFT and ORB.

    The ranking AUC (how well Lowe's ratio orders the matches made, whatever their number) is
    checked for SIFT only: for ORB it is near chance for the prediction and the baseline alike
    (docs/evaluation.md, "why two ROC curves"). The test pins 2 torch threads (the benchmark's
    setting), so that it checks one reproducible run.
    """
    torch = pytest.importorskip("torch")
    torch.set_num_threads(2)  # the one_torch_thread fixture restores the count afterwards

    bench = bench_paper
    run = bench.run_seed(bench.default_args("synth"), 0, tmp_path)  # type: ignore[attr-defined]
    fig = run["figures"]
    reg_l1, aug_l1 = fig["l1"]
    assert aug_l1 < reg_l1, ("l1", aug_l1, reg_l1)
    for f in ("sift", "orb"):
        for measure in ("auc", "recall"):
            base, _, aug = fig[f][measure]
            assert base is not None and aug is not None and aug > base, (f, measure, aug, base)
        base, _, aug = fig[f]["eer"]
        assert base is not None and aug is not None and aug < base, (f, "eer", aug, base)
    base, _, aug = fig["sift"]["ranking_auc"]
    assert base is not None and aug is not None and aug > base, ("sift ranking auc", aug, base)
    # the claims the benchmark prints agree with the figures checked above
    claims = run["claims"]
    for claim in ("L1: augmented < regular", "SIFT AUC: augmented > no prediction",
                  "ORB AUC: augmented > no prediction"):
        assert claims[claim], claim
