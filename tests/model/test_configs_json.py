"""The model package's configs and report types through sedift_data.serde: JSON forms with known
keys, round trips, old files still read, bad values named by their key."""

from __future__ import annotations

import json
import math
import pathlib
from typing import Any

import numpy as np
import pytest

from sedift_data.serde import MappingError
from sedift_model.config import NetworkConfig, TrainConfig
from sedift_model.evaluate.l1 import L1Table
from sedift_model.evaluate.matching import MatchingConfig
from sedift_model.evaluate.report import (
    EvaluationReport,
    FeatureResult,
    ReportError,
    read_report,
    write_report_json,
)
from sedift_model.evaluate.run import EvaluationConfig
from sedift_model.normalisation import Normalisation


def _json(d: dict[str, Any]) -> Any:
    return json.loads(json.dumps(d, allow_nan=False))


def test_train_config_json_form() -> None:
    cfg = TrainConfig(data="d", out=pathlib.Path("o"), size=(96, 128), target_range=(-10, 50),
                      vgg16="v.pth", width=0.5)  # fmt: skip
    d = cfg.to_dict()
    assert list(d)[:3] == ["data", "out", "direction"]
    assert (d["data"], d["size"], d["target_range"], d["vgg16"]) == (
        "d", [96, 128], [-10.0, 50.0], "v.pth")
    again = TrainConfig.from_dict(_json(d))
    assert again == cfg and again.vgg16 == pathlib.Path("v.pth") and again.size == (96, 128)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"epochs": "3"}, r"TrainConfig\.epochs: expected int, got str '3'"),
        ({"epochs": 3.0}, r"TrainConfig\.epochs: expected int, got float 3\.0"),
        ({"amp": 1}, r"TrainConfig\.amp: expected bool, got int 1"),
        ({"direction": "x2y"}, r"TrainConfig\.direction: expected one of \['rgb2thermal'"),
        ({"size": [96]}, r"TrainConfig\.size: expected tuple\[int, int\] \| null, got list"),
        ({"lr": "fast"}, r"TrainConfig\.lr: expected float \| null, got str 'fast'"),
        ({"data": None}, r"TrainConfig\.data: expected Path, got NoneType"),
    ],
)
def test_train_config_wrong_types_name_the_key(change: dict[str, Any], message: str) -> None:
    with pytest.raises(MappingError, match=message):
        TrainConfig.from_dict({"data": "d", "out": "o", **change})


def test_network_config_and_normalisation_keep_checkpoint_values() -> None:
    net = NetworkConfig(arch="augmented", width=0.5)
    assert NetworkConfig.from_dict(net.to_dict()) == net
    with pytest.raises(MappingError, match=r"unknown NetworkConfig fields: \['depth'\]"):
        NetworkConfig.from_dict({**net.to_dict(), "depth": 3})
    norm = Normalisation(direction="rgb2thermal", target_lo=-20.0, target_hi=60.0, input_lo=0.0,
                         input_hi=1.0, input_mean=np.float64(0.4))  # fmt: skip
    d = norm.to_dict()
    assert type(d["input_mean"]) is np.float64  # as dataclasses.asdict: the pickle is unchanged
    assert Normalisation.from_dict(d) == norm
    old = {k: v for k, v in d.items() if k not in ("thermal_unit", "per_image")}
    assert Normalisation.from_dict(old).thermal_unit == "celsius"  # an older checkpoint


def test_evaluation_config_nests_the_matching_config() -> None:
    cfg = EvaluationConfig(checkpoint="c.pt", data="d", out="o", size=(96, 128),
                           matching=MatchingConfig(features=("sift", "orb"), n_keypoints=50))
    d = cfg.to_dict()
    assert d["matching"]["features"] == ["sift", "orb"] and d["out"] == "o"
    assert EvaluationConfig.from_dict(_json(d)) == cfg
    assert EvaluationConfig.from_dict({**d, "matching": cfg.matching}) == cfg  # an instance
    with pytest.raises(MappingError, match=r"EvaluationConfig\.matching: MatchingConfig\."
                                           r"features\[1\]: expected one of \['sift'"):
        EvaluationConfig.from_dict({**d, "matching": {"features": ["sift", "akaze"]}})


def _l1(thermal: bool = True) -> L1Table:
    return L1Table(
        l1={"object": 0.1, "urban": math.nan, "nature": 0.2, "all": np.float64(0.15)},
        l1_c={"object": 4.0, "urban": math.nan, "nature": 8.0, "all": 6.0} if thermal else None,
        n_images={"object": 1, "urban": 0, "nature": 1, "all": 2},
    )


def test_l1_table_writes_nan_as_null_and_reads_it_back() -> None:
    d = _l1().to_dict()
    assert d["l1"] == {"object": 0.1, "urban": None, "nature": 0.2, "all": 0.15}
    assert type(d["l1"]["all"]) is float and d["l1_c"]["urban"] is None
    again = L1Table.from_dict(_json(d))
    assert math.isnan(again.l1["urban"]) and again.l1_c is not None
    assert again.l1_c["nature"] == 8.0 and again.n_images == _l1().n_images
    assert L1Table.from_dict(_l1(thermal=False).to_dict()).l1_c is None
    no_c = {k: v for k, v in d.items() if k != "l1_c"}
    assert L1Table.from_dict(no_c).l1_c is None  # a table without °C figures


def _report() -> EvaluationReport:
    fr = FeatureResult.from_curve([0, 0.5, 1], [0, 0.4, 0.6], auc=0.5, eer=math.nan,
                                  ranking_auc=0.7, ranking_eer=0.3, n_matches=10,
                                  n_correspondences=8, n_correct=5, n_images=2,
                                  correct_per_pair=(2, 3), matches_per_pair=(4, 6))  # fmt: skip
    return EvaluationReport(
        label="Regular, L1", arch="regular", loss="L1", direction="rgb2thermal",
        checkpoint="c", data="d", split="test", n_images=2, l1=_l1(),
        matching={"sift": {"prediction": fr, "no_prediction": fr},
                  "surf": {"prediction": FeatureResult(auc=None, eer=None, unavailable="x")}},
        config={"split": "test"}, elapsed_s=1.5, created_utc="2024-01-01T00:00:00Z",
    )  # fmt: skip


def test_report_json_round_trip(tmp_path: pathlib.Path) -> None:
    d = _report().to_dict()
    assert list(d)[:3] == ["schema", "label", "arch"] and d["schema"] == 4
    assert d["matching"]["sift"]["prediction"]["correct_per_pair"] == [2, 3]
    assert d["matching"]["sift"]["prediction"]["eer"] is None  # from_curve: NaN -> None
    path = write_report_json(_report(), tmp_path)
    again = read_report(path)
    assert json.dumps(again.to_dict(), sort_keys=True) == json.dumps(d, sort_keys=True)
    assert again.matching["sift"]["prediction"].fpr == _report().matching["sift"]["prediction"].fpr


def test_report_bad_values_name_the_key(tmp_path: pathlib.Path) -> None:
    d = _json(_report().to_dict())
    d["matching"]["sift"]["prediction"]["n_correct"] = "5"
    (tmp_path / "report.json").write_text(json.dumps(d))
    with pytest.raises(ReportError, match=r"EvaluationReport\.matching\['sift'\]\['prediction'\]"
                                          r": FeatureResult\.n_correct: expected int"):
        read_report(tmp_path / "report.json")
    d["matching"]["sift"]["prediction"]["n_correct"] = 5
    d["matching"]["sift"]["prediction"]["correct_per_pair"] = [2, 4]  # adds up to 6, not 5
    with pytest.raises(ValueError, match="add up to n_correct"):
        EvaluationReport.from_dict(d)
    with pytest.raises(ValueError, match=r"schema 1, this version reads \(2, 3, 4\)"):
        EvaluationReport.from_dict({**d, "schema": 1})
