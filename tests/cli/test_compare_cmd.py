"""`sedift compare`: tables from report files (no torch), clean errors on bad reports."""

from __future__ import annotations

import json
import pathlib

from click.testing import CliRunner

from sedift_cli.model import cli
from sedift_model.evaluate.l1 import L1Table
from sedift_model.evaluate.report import EvaluationReport, FeatureResult, write_report_json


def _report(folder: pathlib.Path, *, label: str, arch: str, direction: str, l1_all: float,
            auc: float) -> pathlib.Path:
    cats = ("object", "urban", "nature", "all")
    report = EvaluationReport(
        label=label, arch=arch, loss="L1", direction=direction, checkpoint=f"runs/{arch}/best.pt",
        data="data", split="test", n_images=4,
        l1=L1Table(l1={c: l1_all for c in cats},
                   l1_c={c: 40 * l1_all for c in cats} if direction == "rgb2thermal" else None,
                   n_images={"object": 1, "urban": 2, "nature": 1, "all": 4}),
        matching={
            "sift": {"prediction": FeatureResult(auc=auc, eer=1 - auc, n_matches=10, n_correct=5,
                                                 n_images=4),
                     "no_prediction": FeatureResult(auc=0.15, eer=0.58, n_matches=10,
                                                    n_correct=1, n_images=4)},
            "surf": {"prediction": FeatureResult(auc=None, eer=None, unavailable="patented"),
                     "no_prediction": FeatureResult(auc=None, eer=None, unavailable="patented")},
        },
    )
    write_report_json(report, folder)
    return folder


def test_compare_renders_one_table_in_the_given_order(tmp_path: pathlib.Path) -> None:
    a = _report(tmp_path / "a", label="Regular, L1", arch="regular", direction="rgb2thermal",
                l1_all=0.14, auc=0.61)
    b = _report(tmp_path / "b", label="Augmented, L1", arch="augmented",
                direction="rgb2thermal", l1_all=0.13, auc=0.67)
    c = _report(tmp_path / "c", label="Augmented, L1", arch="augmented",
                direction="thermal2rgb", l1_all=0.15, auc=0.60)
    result = CliRunner().invoke(cli, ["compare", str(a), str(b), str(c / "report.json")])
    assert result.exit_code == 0, result.output
    out = result.output
    # the augmented run fills both direction groups of one row; best (lowest) L1 in bold
    assert "| Regular, L1 | 0.14 | 0.14 | 0.14 | 0.14 | – | – | – | – |" in out
    assert ("| Augmented, L1 | **0.13** | **0.13** | **0.13** | **0.13** | 0.15 | 0.15 | 0.15 "
            "| 0.15 |") in out
    assert "| SIFT | *no prediction* | 0.15 | 0.15 |" in out
    assert "|  | Regular, L1 | 0.61 | – |" in out
    assert "|  | Augmented, L1 | **0.67** | 0.60 |" in out
    assert "| SURF | unavailable: patented | – | – |" in out
    assert "| Regular, L1 | 5.60 | 5.60 | 5.60 | 5.60 |" in out  # °C table


def test_compare_warns_on_different_splits(tmp_path: pathlib.Path) -> None:
    a = _report(tmp_path / "a", label="Regular, L1", arch="regular", direction="rgb2thermal",
                l1_all=0.1, auc=0.5)
    b = _report(tmp_path / "b", label="Augmented, L1", arch="augmented",
                direction="rgb2thermal", l1_all=0.1, auc=0.5)
    d = json.loads((b / "report.json").read_text())
    d["split"] = "val"
    (b / "report.json").write_text(json.dumps(d))
    result = CliRunner().invoke(cli, ["compare", str(a), str(b)])
    assert result.exit_code == 0
    assert "warning: the reports evaluate different splits: test, val" in result.output


def test_compare_bad_report_fails_cleanly(tmp_path: pathlib.Path) -> None:
    (tmp_path / "empty").mkdir()
    result = CliRunner().invoke(cli, ["compare", str(tmp_path / "empty")])
    assert result.exit_code != 0 and "report.json" in result.output
    bad = tmp_path / "bad.json"
    bad.write_text("{\"schema\": 1}")
    result = CliRunner().invoke(cli, ["compare", str(bad)])
    assert result.exit_code != 0 and "not an evaluation report" in result.output
    assert "Traceback" not in result.output
    # a schema-1 report (ranking AUC as AUC) is refused with what to do
    assert "re-run 'sedift evaluate'" in result.output.replace("\n", " ")
    bad.write_text("{not json")
    result = CliRunner().invoke(cli, ["compare", str(bad)])
    assert result.exit_code != 0 and "not valid JSON" in result.output
