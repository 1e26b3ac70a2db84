"""Issue 8's done-when on a synthetic session (slow; excluded from the default suite).

Run with ``python -m pytest -m slow tests/model/test_paper_synth.py`` (about 8 minutes on 2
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
    images at 120x160, 200 epochs, width 0.125): the weather history lowers L1; matching the
    augmented network's prediction against the real thermal image beats matching the RGB input
    on SIFT AUC, and on the share of correct matches for SIFT and ORB.

    ORB AUC is reported, not asserted: in the benchmark it beat the baseline for 1 of 3 seeds
    (seed 0, this one: 0.61 vs 0.56; seed 1: 0.52 vs 0.69; seed 2: 0.56 vs 0.56), while the ORB
    correct share was 2.4-4.6 times the baseline's in all 3. Even the real thermal image,
    blurred by 1 px, reaches only ORB AUC 0.83-0.86 against itself (docs/evaluation.md), so the
    AUC comparison needs predictions sharper than CPU budgets give; the test calls
    ``pytest.xfail`` with both AUCs when it does not hold. The test pins 2 torch threads (the
    benchmark's setting), so that it checks one reproducible run.
    """
    torch = pytest.importorskip("torch")
    torch.set_num_threads(2)  # the one_torch_thread fixture restores the count afterwards

    bench = bench_paper
    run = bench.run_seed(bench.default_args("synth"), 0, tmp_path)  # type: ignore[attr-defined]
    fig = run["figures"]
    reg_l1, aug_l1 = fig["l1"]
    assert aug_l1 < reg_l1, ("l1", aug_l1, reg_l1)
    base, _, aug = fig["sift"]["auc"]
    assert base is not None and aug is not None and aug > base, ("sift auc", aug, base)
    for f in ("sift", "orb"):
        base_c, _, aug_c = fig[f]["correct"]
        assert aug_c > base_c, (f, "correct share", aug_c, base_c)
    # the claims the benchmark prints agree with the figures checked above
    claims = run["claims"]
    assert claims["L1: augmented < regular"] and claims["SIFT AUC: augmented > no prediction"]
    base, _, aug = fig["orb"]["auc"]
    assert base is not None and aug is not None, ("orb auc", aug, base)
    if not aug > base:
        pytest.xfail(f"ORB AUC prediction {aug:.3f} <= no prediction {base:.3f} (see docstring)")
