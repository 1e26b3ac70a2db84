"""Normalisation per thermal unit; °C metrics refuse non-°C data; augmented needs weather."""

from __future__ import annotations

import pathlib

import numpy as np
import pytest

import sedift_data
from sedift_data import ShardWriter
from sedift_data.errors import DatasetError
from sedift_data.testing import make_sample, tiny_rig_dict, write_tiny_dataset
from sedift_model.data import (
    Normalisation,
    compute_normalisation,
    dataset_thermal_unit,
    require_weather,
)

HW = (12, 16)


def _dataset(path: pathlib.Path, unit: str, *, weather: bool = True) -> sedift_data.Dataset:
    with ShardWriter(path / "train" / "urban-00000.h5", rig_json=tiny_rig_dict(HW),
                     split="train", category="urban", height=HW[0], width=HW[1],
                     thermal_unit=unit) as w:
        for i in range(4):
            s = make_sample(0, index=i, size_hw=HW)
            valid = s["valid"]
            if unit == "intensity":
                s["thermal"] = np.where(valid, np.linspace(0, 255, HW[1])[None, :], np.nan)
            elif unit == "counts":
                s["thermal"] = np.where(valid, s["raw"].astype(np.float32), np.nan)
            meta = dict(s["meta"])
            if unit != "celsius":
                meta.pop("thermal_min_c")
                meta.pop("thermal_max_c")
            if not weather:
                meta["weather_provider"] = ""
                s["weather"] = np.full(72, np.nan, np.float32)
            w.add(**{**s, "thermal": s["thermal"].astype(np.float32), "meta": meta})
    return sedift_data.open_dataset(path / "train" / "urban-00000.h5")


def test_intensity_maps_0_255_and_refuses_celsius(tmp_path: pathlib.Path) -> None:
    ds = _dataset(tmp_path, "intensity")
    assert dataset_thermal_unit(ds) == "intensity"
    norm = compute_normalisation(ds, direction="rgb2thermal", target_range=(-20.0, 60.0))
    assert (norm.target_lo, norm.target_hi, norm.thermal_unit) == (0.0, 255.0, "intensity")
    assert norm.unit_to_target_scale == 127.5 and norm.target_unit_label == "gray levels"
    assert norm.target_unit_key == "intensity"
    with pytest.raises(DatasetError, match=r"thermal unit is 'intensity'.*8-bit display"):
        _ = norm.celsius_scale
    back = compute_normalisation(ds, direction="thermal2rgb", target_range=(0.0, 255.0))
    assert (back.input_lo, back.input_hi) == (0.0, 255.0)


def test_counts_use_a_robust_range(tmp_path: pathlib.Path) -> None:
    ds = _dataset(tmp_path, "counts")
    norm = compute_normalisation(ds, direction="rgb2thermal", target_range=(-20.0, 60.0))
    values = np.concatenate([ds[i].thermal[ds[i].valid] for i in range(len(ds))])
    assert norm.thermal_unit == "counts" and norm.target_unit_label == "counts"
    assert values.min() <= norm.target_lo < norm.target_hi <= values.max()
    assert norm.target_lo == pytest.approx(np.percentile(values, 1), rel=0.01)


def test_celsius_as_before_and_old_checkpoints(tmp_path: pathlib.Path) -> None:
    ds = sedift_data.open_dataset(write_tiny_dataset(tmp_path / "d", size_hw=HW))
    norm = compute_normalisation(ds, direction="rgb2thermal", target_range=(-20.0, 60.0))
    assert norm.thermal_unit == "celsius" and norm.celsius_scale == 40.0
    assert norm.target_unit_key == "c"
    old = {k: v for k, v in norm.to_dict().items() if k != "thermal_unit"}
    assert Normalisation.from_dict(old).thermal_unit == "celsius"
    require_weather(ds)  # has weather: no error


def test_augmented_refuses_a_dataset_without_weather(tmp_path: pathlib.Path) -> None:
    ds = _dataset(tmp_path, "intensity", weather=False)
    with pytest.raises(DatasetError, match=r"augmented network needs .* weather"):
        require_weather(ds, path=tmp_path)


def test_per_image_output_is_standardised_again(tmp_path: pathlib.Path) -> None:
    ds = _dataset(tmp_path, "intensity")
    norm = compute_normalisation(ds, direction="rgb2thermal", target_range=(0.0, 255.0),
                                 per_image=True)
    raw = np.linspace(-0.2, 0.1, 12 * 16, dtype=np.float32).reshape(12, 16)
    valid = np.ones((12, 16), bool)
    valid[:, :3] = False
    out = norm.output_unit(raw, valid)
    v = raw[valid]
    np.testing.assert_allclose(out[valid], (v - v.mean()) / v.std() / 3.0, atol=1e-5)
    np.testing.assert_array_equal(out[~valid], raw[~valid])  # what the camera did not see
    fixed = compute_normalisation(ds, direction="rgb2thermal", target_range=(0.0, 255.0))
    np.testing.assert_array_equal(fixed.output_unit(raw, valid), raw)


def test_per_image_gray_levels_stay_in_the_8_bit_range() -> None:
    unit = np.linspace(-1.0, 1.0, 11, dtype=np.float32)
    for thermal_unit, clipped in (("intensity", True), ("celsius", False)):
        norm = Normalisation(direction="rgb2thermal", target_lo=0.0, target_hi=255.0,
                             input_lo=0.0, input_hi=255.0, input_mean=100.0,
                             thermal_unit=thermal_unit, per_image=True, target_mean=150.0,
                             target_std=40.0)
        expected = unit * 120.0 + 150.0  # mean +- 3 std: 30 .. 270
        out = norm.from_unit(unit)
        if clipped:  # an 8-bit display image has no level 270
            np.testing.assert_allclose(out, np.clip(expected, 0.0, 255.0), atol=1e-4)
        else:  # temperatures are not clipped
            np.testing.assert_allclose(out, expected, atol=1e-4)
    rgb = Normalisation(direction="thermal2rgb", target_lo=0.0, target_hi=255.0,
                        input_lo=0.0, input_hi=40.0, input_mean=20.0, per_image=True,
                        target_mean=20.0, target_std=30.0)
    assert float(rgb.from_unit(np.float32(-1.0))) == 0.0  # 20 - 90 is no gray level


def test_intensity_prediction_is_an_8_bit_png_at_the_targets_contrast(
        tmp_path: pathlib.Path) -> None:
    import cv2

    from sedift_model.checkpoint import load_checkpoint
    from sedift_model.predict import PredictConfig, predict
    from sedift_model.testing import write_untrained_checkpoint

    _dataset(tmp_path / "data", "intensity")
    ckpt = write_untrained_checkpoint(tmp_path / "data" / "train" / "urban-00000.h5",
                                      tmp_path / "run")
    norm = load_checkpoint(ckpt)[1].normalisation
    assert norm.per_image  # the trainer's rule for 8-bit display thermal ("auto")
    rng = np.random.default_rng(3)
    rgb = np.clip(rng.normal(120, 40, (48, 64, 3)), 0, 255).astype(np.uint8)
    cv2.imwrite(str(tmp_path / "street.png"), rgb)
    item = predict(PredictConfig(checkpoint=ckpt, inputs=(tmp_path / "street.png",),
                                 out=tmp_path / "out", side_by_side=False)).items[0]
    assert item.ok, item.failure
    png = cv2.imread(str(item.outputs["png"]), cv2.IMREAD_UNCHANGED)
    tiff = cv2.imread(str(item.outputs["tiff"]), cv2.IMREAD_UNCHANGED)
    assert png.dtype == np.uint8 and png.shape == tiff.shape
    np.testing.assert_array_equal(png, np.clip(np.rint(tiff), 0, 255).astype(np.uint8))
    # an untrained network's output is nearly flat; standardised again it has the spread of
    # the training targets (target_std, up to the 3-sigma clip)
    assert float(tiff.std()) == pytest.approx(norm.target_std, rel=0.1)
