"""predict(): dataset, plain-image, paired-capture and FLIR inputs; outputs; recorded failures."""

from __future__ import annotations

import csv
import datetime as dt
import pathlib

import cv2
import numpy as np
import pytest

torch = pytest.importorskip("torch")

from sedift_model.predict import PredictConfig, predict  # noqa: E402


def _checkpoint(data: pathlib.Path, run: pathlib.Path, arch: str, direction: str) -> pathlib.Path:
    from sedift_model.testing import write_untrained_checkpoint

    return write_untrained_checkpoint(data, run, arch=arch, direction=direction,  # type: ignore[arg-type]
                                      size_hw=(24, 32))


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, pathlib.Path]:
    from sedift_data.testing import write_tiny_dataset

    root = tmp_path_factory.mktemp("predict")
    data = write_tiny_dataset(root / "data", n_per_split=(4, 2, 3), size_hw=(48, 64))
    out = {"data": data}
    for arch, direction in (("regular", "rgb2thermal"), ("augmented", "rgb2thermal"),
                            ("regular", "thermal2rgb")):
        out[f"{arch}-{direction}"] = _checkpoint(data, root / f"{arch}-{direction}", arch,
                                                 direction)
    return out


def _rows(path: pathlib.Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def test_dataset_split_outputs_match_the_network(setup: dict[str, pathlib.Path],
                                                 tmp_path: pathlib.Path) -> None:
    from sedift_data import open_dataset
    from sedift_model.checkpoint import load_checkpoint

    ckpt = setup["augmented-rgb2thermal"]
    result = predict(PredictConfig(checkpoint=ckpt, inputs=(setup["data"],), out=tmp_path))
    assert result.n_ok == 3 and len(result.items) == 3
    first = result.items[0]
    assert first.kind == "dataset" and first.weather_source == "dataset"
    assert first.l1 is not None and first.l1_c == pytest.approx(40.0 * first.l1)
    tiff = cv2.imread(str(first.outputs["tiff"]), cv2.IMREAD_UNCHANGED)
    png = cv2.imread(str(first.outputs["png"]), cv2.IMREAD_UNCHANGED)
    assert tiff.dtype == np.float32 and tiff.shape == (24, 32)
    assert png.dtype == np.uint16
    np.testing.assert_allclose(png / 100.0 - 273.15, tiff, atol=0.006)  # centi-kelvin
    assert first.outputs["side"].stat().st_size > 1000

    # the same prediction computed here from the checkpoint and the sample
    net, info = load_checkpoint(ckpt)
    sample = open_dataset(setup["data"]).select(split="test")[0]
    x = cv2.resize(info.normalisation.input_image(sample), (32, 24), interpolation=cv2.INTER_AREA)
    w = torch.from_numpy(info.normalisation.weather_vector(sample.weather))[None]
    with torch.no_grad():
        unit = net(torch.from_numpy(x)[None, None], w)[0, 0].numpy()
    np.testing.assert_allclose(tiff, info.normalisation.from_unit(unit), atol=1e-3)
    rows = _rows(result.csv_path)
    assert [r["name"] for r in rows] == [i.name for i in result.items]
    assert rows[0]["tiff"] == first.outputs["tiff"].name and rows[0]["failure"] == ""


def _write_rgb(path: pathlib.Path, seed: int = 0) -> pathlib.Path:
    rng = np.random.default_rng(seed)
    img = cv2.GaussianBlur(rng.integers(0, 255, (60, 80, 3)).astype(np.uint8), (0, 0), 2)
    cv2.imwrite(str(path), img)
    return path


def test_plain_image_needs_weather_for_the_augmented_network(
    setup: dict[str, pathlib.Path], tmp_path: pathlib.Path
) -> None:
    img = _write_rgb(tmp_path / "street.png")
    ckpt = setup["augmented-rgb2thermal"]
    failed = predict(PredictConfig(checkpoint=ckpt, inputs=(img,), out=tmp_path / "a"))
    assert failed.n_ok == 0
    assert "needs a 72-hour weather history" in (failed.items[0].failure or "")
    assert _rows(failed.csv_path)[0]["failure"].startswith("the augmented network needs")

    ok = predict(PredictConfig(checkpoint=ckpt, inputs=(img,), out=tmp_path / "b",
                               weather_c=tuple(np.linspace(5, 15, 72))))
    item = ok.items[0]
    assert item.ok and item.weather_source == "given" and item.l1 is None
    assert cv2.imread(str(item.outputs["tiff"]), cv2.IMREAD_UNCHANGED).shape == (24, 32)

    # the weather history looked up from a time and position (local CSV provider, offline)
    from sedift_data.weather import WeatherConfig

    series = tmp_path / "weather.csv"
    start = dt.datetime(2024, 5, 28, tzinfo=dt.UTC)
    series.write_text("time_utc,temp_c\n" + "".join(
        f"{(start + dt.timedelta(hours=h)).strftime('%Y-%m-%dT%H:%M:%SZ')},{10 + h % 5}\n"
        for h in range(24 * 6)))
    looked_up = predict(PredictConfig(
        checkpoint=ckpt, inputs=(img,), out=tmp_path / "c",
        time_utc=dt.datetime(2024, 6, 1, 12, tzinfo=dt.UTC), lat=48.1, lon=11.6,
        weather=WeatherConfig(provider="csv", path=str(series),
                              store_path=str(tmp_path / "store.sqlite"), offline=True)))
    assert looked_up.items[0].ok, looked_up.items[0].failure
    assert looked_up.items[0].weather_source == "time/position"


def test_regular_network_needs_no_weather_and_wrong_kinds_are_recorded(
    setup: dict[str, pathlib.Path], tmp_path: pathlib.Path
) -> None:
    img = _write_rgb(tmp_path / "a.jpg")  # a plain JPEG: no FLIR records
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not an image")
    result = predict(PredictConfig(checkpoint=setup["regular-rgb2thermal"],
                                   inputs=(img, broken), out=tmp_path / "o", side_by_side=False))
    assert result.items[0].ok and result.items[0].weather_source == "unused"
    assert "side" not in result.items[0].outputs
    assert result.items[1].failure == "not a readable image"

    t2r = predict(PredictConfig(checkpoint=setup["regular-thermal2rgb"], inputs=(img,),
                                out=tmp_path / "t"))
    assert "float32 °C TIFF" in (t2r.items[0].failure or "")
    tiff = tmp_path / "scene.tiff"
    cv2.imwrite(str(tiff), np.linspace(0, 30, 60 * 80, dtype=np.float32).reshape(60, 80))
    t2r = predict(PredictConfig(checkpoint=setup["regular-thermal2rgb"], inputs=(tiff,),
                                out=tmp_path / "t2"))
    item = t2r.items[0]
    assert item.ok
    gray = cv2.imread(str(item.outputs["tiff"]), cv2.IMREAD_UNCHANGED)
    png = cv2.imread(str(item.outputs["png"]), cv2.IMREAD_UNCHANGED)
    assert 0 <= gray.min() and gray.max() <= 255
    assert png.dtype == np.uint8  # gray levels: an 8-bit image
    np.testing.assert_array_equal(png, np.clip(np.rint(gray), 0, 255).astype(np.uint8))


def test_paired_capture_is_registered_and_has_ground_truth(
    setup: dict[str, pathlib.Path], tmp_path: pathlib.Path
) -> None:
    folder = tmp_path / "pairs"
    (folder / "rgb").mkdir(parents=True)
    (folder / "thermal").mkdir()
    rng = np.random.default_rng(3)
    rgb = cv2.GaussianBlur(rng.integers(0, 255, (288, 216, 3)).astype(np.uint8), (0, 0), 3)
    cv2.imwrite(str(folder / "rgb" / "p1.png"), rgb)  # portrait, like the FLIR One Pro
    cv2.imwrite(str(folder / "thermal" / "p1.tiff"),
                rng.uniform(10, 20, (128, 96)).astype(np.float32))
    (folder / "pairs.csv").write_text(
        "name,time_utc,lat,lon,alt_m\np1,2024-06-01T12:00:00Z,48.1,11.6,\n")
    result = predict(PredictConfig(checkpoint=setup["regular-rgb2thermal"], inputs=(folder,),
                                   out=tmp_path / "o"))
    item = result.items[0]
    assert item.ok, item.failure
    assert item.kind == "capture" and item.l1 is not None and np.isfinite(item.l1)


def test_flir_sample_capture(setup: dict[str, pathlib.Path], tmp_path: pathlib.Path,
                             shared_samples: pathlib.Path) -> None:
    flir = shared_samples / "flir" / "flir_one_example.jpg"
    result = predict(PredictConfig(checkpoint=setup["regular-rgb2thermal"], inputs=(flir,),
                                   out=tmp_path))
    item = result.items[0]
    assert item.ok, item.failure
    assert item.kind == "capture" and item.l1 is not None


def test_missing_input_and_bad_config(setup: dict[str, pathlib.Path],
                                      tmp_path: pathlib.Path) -> None:
    from sedift_data.errors import InputNotFoundError

    with pytest.raises(InputNotFoundError, match=r"nope\.png"):
        predict(PredictConfig(checkpoint=setup["regular-rgb2thermal"],
                              inputs=(tmp_path / "nope.png",), out=tmp_path))
    for bad in ({"inputs": ()}, {"lat": 1.0}, {"weather_c": (1.0, 2.0)},
                {"time_utc": dt.datetime(2024, 1, 1)}, {"lat": 95.0, "lon": 0.0}):
        kw = {"checkpoint": tmp_path / "c.pt", "inputs": (tmp_path,), "out": tmp_path, **bad}
        with pytest.raises(ValueError):
            PredictConfig(**kw)  # type: ignore[arg-type]


def test_a_capture_with_a_local_time_gets_its_zone_from_its_position(
    setup: dict[str, pathlib.Path], tmp_path: pathlib.Path
) -> None:
    """The build's time rule: a naive EXIF time at a GPS position is local time there."""
    from sedift_data.capture import Position
    from sedift_data.flir import write_flir_jpeg
    from sedift_data.radiometry import RadiometricParams, temp_c_to_raw

    params = RadiometricParams.nominal()
    rng = np.random.default_rng(4)
    write_flir_jpeg(
        tmp_path / "local.jpg",
        raw=temp_c_to_raw(rng.uniform(10, 20, (128, 96)), params, as_uint16=True),
        params=params,
        visible=cv2.GaussianBlur(rng.integers(0, 255, (288, 216, 3)).astype(np.uint8), (0, 0), 3),
        exif_time_local=dt.datetime(2024, 6, 1, 14, 0),  # CEST at Munich: 12:00 UTC
        exif_position=Position(48.1, 11.6, 500.0),
    )
    start = dt.datetime(2024, 5, 28, tzinfo=dt.UTC)
    rows = [f"{start + dt.timedelta(hours=h):%Y-%m-%dT%H:%M:%SZ},{h % 24}" for h in range(24 * 5)]
    (tmp_path / "w.csv").write_text("time_utc,temp_c\n" + "\n".join(rows) + "\n")
    result = predict(PredictConfig(
        checkpoint=setup["augmented-rgb2thermal"], inputs=(tmp_path / "local.jpg",),
        out=tmp_path / "o", weather=_csv_weather(tmp_path),
    ))  # fmt: skip
    item = result.items[0]
    assert item.ok, item.failure
    assert item.weather_source == "capture"


def _csv_weather(tmp_path: pathlib.Path) -> object:
    from sedift_data import WeatherConfig

    return WeatherConfig(provider="csv", path=str(tmp_path / "w.csv"),
                         store_path=str(tmp_path / "w.sqlite"))
