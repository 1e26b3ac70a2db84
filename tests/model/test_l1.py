"""The L1 table: known per-image values, masking, per-category and overall means."""

from __future__ import annotations

import numpy as np
import pytest

from sedift_model.evaluate.l1 import L1Accumulator, L1Table, masked_l1


def test_masked_l1_known_values() -> None:
    pred = np.array([[0.0, 0.5], [1.0, -1.0]])
    truth = np.array([[0.1, 0.5], [0.0, np.nan]])
    assert masked_l1(pred, truth) == pytest.approx((0.1 + 0.0 + 1.0) / 3)
    valid = np.array([[True, True], [False, True]])
    assert masked_l1(pred, truth, valid) == pytest.approx(0.05)  # NaN pixel also dropped
    assert np.isnan(masked_l1(pred, truth, np.zeros((2, 2), bool)))


def test_masked_l1_three_channels() -> None:
    pred = np.zeros((2, 2, 3))
    truth = np.ones((2, 2, 3))
    truth[0, 0] = 3.0
    valid = np.array([[False, True], [True, True]])
    assert masked_l1(pred, truth, valid) == pytest.approx(1.0)


def test_shape_mismatch_raises() -> None:
    with pytest.raises(ValueError, match="shape"):
        masked_l1(np.zeros((2, 2)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="valid"):
        masked_l1(np.zeros((2, 2)), np.zeros((2, 2)), np.zeros((3, 3), bool))


def test_table_means_per_category_and_all() -> None:
    acc = L1Accumulator(thermal=True)
    acc.add("object", l1=0.1, l1_c=1.0)
    acc.add("object", l1=0.3, l1_c=3.0)
    acc.add("urban", l1=0.2, l1_c=2.0)
    acc.add("nature", l1=float("nan"), l1_c=float("nan"))  # no valid pixel: ignored
    t = acc.table()
    assert t.l1["object"] == pytest.approx(0.2)
    assert t.l1["urban"] == pytest.approx(0.2)
    assert np.isnan(t.l1["nature"])
    assert t.l1["all"] == pytest.approx(0.2)  # mean over the 3 images
    assert t.l1_c is not None and t.l1_c["all"] == pytest.approx(2.0)
    assert t.n_images == {"object": 2, "urban": 1, "nature": 0, "all": 3}
    again = L1Table.from_dict(t.to_dict())
    assert again.l1["object"] == pytest.approx(0.2) and np.isnan(again.l1["nature"])


def test_all_weighs_images_not_categories() -> None:
    acc = L1Accumulator(thermal=False)
    for _ in range(3):
        acc.add("urban", l1=0.4)
    acc.add("nature", l1=0.0)
    t = acc.table()
    assert t.l1["all"] == pytest.approx(0.3)
    assert t.l1_c is None


def test_thermal_needs_celsius_and_all_is_reserved() -> None:
    acc = L1Accumulator(thermal=True)
    with pytest.raises(ValueError, match="l1_c"):
        acc.add("urban", l1=0.1)
    with pytest.raises(ValueError, match="all"):
        acc.add("all", l1=0.1, l1_c=1.0)
