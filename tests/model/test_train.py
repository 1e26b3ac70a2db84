"""Training: run files, exact resume, early stopping, cGAN, config validation."""

from __future__ import annotations

import csv
import json
import pathlib

import pytest
import torch

from sedift_data.errors import CheckpointError
from sedift_data.testing import write_tiny_dataset
from sedift_model.checkpoint import load_checkpoint, read_checkpoint
from sedift_model.config import TrainConfig
from sedift_model.train import train

# tiny and fast: 32x32 samples, width 1/16 (about 170 k parameters)
FAST = {"width": 1 / 16, "size": (32, 32), "batch_size": 3, "lr": 1e-3}


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return write_tiny_dataset(
        tmp_path_factory.mktemp("tiny") / "data", n_per_split=(6, 3, 3), size_hw=(32, 40)
    )


def _config(data: pathlib.Path, out: pathlib.Path, **changes: object) -> TrainConfig:
    return TrainConfig(data=data, out=out, **{**FAST, **changes})  # type: ignore[arg-type]


def test_run_writes_its_files(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    run = tmp_path / "run"
    seen: list[int] = []
    result = train(
        _config(data_dir, run, epochs=2, arch="augmented"),
        progress=False,
        on_epoch=lambda row: seen.append(row["epoch"]),
    )
    assert seen == [1, 2] and result.epochs == 2 and not result.stopped_early
    with open(run / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [int(r["epoch"]) for r in rows] == [1, 2]
    for column in (
        "train_loss",
        "train_l1",
        "val_l1",
        "val_l1_c",
        "val_l1_urban",
        "val_l1_nature",
        "val_l1_object",
        "improved",
    ):
        assert column in rows[0], column
    assert float(rows[0]["val_l1_c"]) == pytest.approx(40.0 * float(rows[0]["val_l1"]), rel=1e-6)
    doc = json.loads((run / "config.json").read_text())
    assert doc["config"]["arch"] == "augmented" and doc["world_size"] == 1
    assert doc["normalisation"]["target_lo"] == -20.0
    assert (run / "loss_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    _net, info = load_checkpoint(run / "best.pt")
    assert info.epoch == result.best_epoch and info.arch == "augmented"
    assert info.size == (32, 32)
    last = read_checkpoint(run / "last.pt")
    assert last["epoch"] == 2 and "optimizer" in last and last["rng"]["torch"] is not None
    assert sorted(p.name for p in run.iterdir()) == [
        "best.pt",
        "config.json",
        "last.pt",
        "loss_curve.png",
        "metrics.csv",
    ]


def test_resume_continues_exactly(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    whole = train(_config(data_dir, tmp_path / "whole", epochs=4), progress=False)
    train(_config(data_dir, tmp_path / "split", epochs=2), progress=False)
    resumed = train(_config(data_dir, tmp_path / "split", epochs=4, resume=True), progress=False)
    assert resumed.epochs == 4
    a, b = whole.network.state_dict(), resumed.network.state_dict()
    assert a.keys() == b.keys()
    for key in a:
        assert torch.equal(a[key], b[key]), key
    assert [r["val_l1"] for r in resumed.history] == [r["val_l1"] for r in whole.history]
    with open(tmp_path / "split" / "metrics.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 4


def test_existing_run_is_not_overwritten_and_resume_checks_the_config(
    data_dir: pathlib.Path, tmp_path: pathlib.Path
) -> None:
    run = tmp_path / "run"
    with pytest.raises(CheckpointError, match=r"last\.pt: checkpoint file not found"):
        train(_config(data_dir, run, epochs=1, resume=True), progress=False)
    train(_config(data_dir, run, epochs=1), progress=False)
    with pytest.raises(CheckpointError, match="--resume"):
        train(_config(data_dir, run, epochs=2), progress=False)
    with pytest.raises(CheckpointError, match=r"width: 0\.0625 -> 0\.125"):
        train(_config(data_dir, run, epochs=2, resume=True, width=0.125), progress=False)


def test_early_stopping(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    # lr 0: the weights never change, so validation never improves after epoch 1
    result = train(_config(data_dir, tmp_path / "r", epochs=10, patience=2, patience_steps=0,
                           lr=0.0), progress=False)
    assert result.stopped_early
    assert result.epochs == 3 and result.best_epoch == 1
    assert [r["improved"] for r in result.history] == [1, 0, 0]


def test_patience_is_never_shorter_than_patience_steps(data_dir: pathlib.Path,
                                                       tmp_path: pathlib.Path) -> None:
    # 6 training samples in batches of 3: 2 steps per epoch; 7 steps of patience = 4 epochs
    cfg = _config(data_dir, tmp_path / "p", epochs=10, patience=2, patience_steps=7, lr=0.0)
    assert cfg.patience_epochs(2) == 4
    result = train(cfg, progress=False)
    assert result.stopped_early and result.best_epoch == 1
    assert result.epochs == 5  # epoch 1, then 4 epochs without progress
    # a large epoch keeps the epoch patience; patience 0 never stops, whatever the steps
    assert cfg.patience_epochs(1000) == 2
    assert cfg.replace(patience=0).patience_epochs(1) == 0
    with pytest.raises(ValueError, match="patience_steps must be >= 0"):
        cfg.replace(patience_steps=-1)


def test_l1_cgan_trains_the_discriminator(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    result = train(_config(data_dir, tmp_path / "gan", epochs=1, loss="l1+cgan", gamma=100.0),
                   progress=False)
    row = result.history[0]
    assert row["train_gan_d"] > 0 and row["train_gan_g"] > 0
    assert row["train_loss"] == pytest.approx(
        100 * row["train_l1"] + 100 * row["train_grad_l1"] + row["train_gan_g"], rel=1e-5)
    last = read_checkpoint(tmp_path / "gan" / "last.pt")
    assert last["discriminator"] is not None and last["disc_optimizer"] is not None


def test_empty_validation_split_falls_back_to_train(tmp_path: pathlib.Path) -> None:
    data = write_tiny_dataset(tmp_path / "data", n_per_split=(4, 0, 1), size_hw=(32, 32))
    result = train(_config(data, tmp_path / "r", epochs=1), progress=False)
    assert result.val_split == "train"
    assert result.best_val_l1 is not None


@pytest.mark.slow
def test_validation_l1_falls_for_the_augmented_network(tmp_path: pathlib.Path) -> None:
    # the tiny dataset's thermal target depends on the weather: the augmented network learns
    # it (a fast version of this runs through the CLI in tests/cli/test_train_cmd.py)
    for seed in range(4):
        data = write_tiny_dataset(
            tmp_path / f"data{seed}", n_per_split=(16, 4, 0), size_hw=(32, 48), seed=seed
        )
        result = train(
            TrainConfig(
                data=data,
                out=tmp_path / f"r{seed}",
                arch="augmented",
                width=1 / 8,
                batch_size=2,
                lr=1e-3,
                epochs=12,
                gamma=0.0,  # the paper's loss and monitor, as when this was measured
                monitor="l1",
            ),
            progress=False,
        )
        val = [r["val_l1"] for r in result.history]
        assert result.best_val_l1 == min(val) < 0.8 * val[0], (seed, val)


def test_config_validation_and_round_trip(tmp_path: pathlib.Path) -> None:
    cfg = TrainConfig(data=tmp_path, out=tmp_path / "r", size=(96, 128), direction="thermal2rgb")
    assert cfg.target_range is None  # resolved from the dataset's thermal unit
    assert cfg.target_range_for("intensity") == (0.0, 255.0)  # gray target whatever the unit
    thermal = TrainConfig(data=tmp_path, out=tmp_path)
    assert thermal.target_range_for() == (-20.0, 60.0)
    assert thermal.target_range_for("intensity") == (0.0, 255.0)
    assert thermal.target_range_for("counts") == (-20.0, 60.0)  # unused: counts set their own
    given = TrainConfig(data=tmp_path, out=tmp_path, target_range=(0, 100))
    assert given.target_range_for("intensity") == (0.0, 100.0)
    assert cfg.lr == 1e-4  # the paper's, at width 1.0
    assert TrainConfig(data=tmp_path, out=tmp_path, width=0.5).lr == pytest.approx(2e-4)
    assert TrainConfig(data=tmp_path, out=tmp_path, width=0.125).lr == pytest.approx(8e-4)
    assert TrainConfig(data=tmp_path, out=tmp_path, width=0.0625).lr == pytest.approx(1e-3)
    assert TrainConfig(data=tmp_path, out=tmp_path, width=0.125, lr=5e-5).lr == 5e-5
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    for bad in (
        {"epochs": 0},
        {"lr": -1.0},
        {"arch": "huge"},
        {"direction": "x2y"},
        {"target_range": (5.0, 5.0)},
        {"device": "tpu"},
        {"skip_dropout": 1.0},
        {"gamma": -1.0},
        {"disc_channels": 0},
        {"width": 1.5, "vgg16": "vgg.pth"},
    ):
        with pytest.raises(ValueError):
            TrainConfig(data=tmp_path, out=tmp_path, **bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="unknown"):
        TrainConfig.from_dict({"data": "d", "out": "o", "colour": "red"})
    # the library takes (H, W) tuples; "HxW" text is the command line's (cli/_types.NumberTuple)
    with pytest.raises(ValueError, match=r"TrainConfig\.size: expected tuple\[int, int\] \| null"):
        TrainConfig.from_dict({"data": "d", "out": "o", "size": "96x128"})


def test_thermal2rgb_direction(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    result = train(
        _config(data_dir, tmp_path / "t2r", epochs=1, direction="thermal2rgb"), progress=False
    )
    row = result.history[0]
    assert result.normalisation.direction == "thermal2rgb"
    assert row["val_l1_gray"] == pytest.approx(127.5 * row["val_l1"], rel=1e-6)
    _net, info = load_checkpoint(tmp_path / "t2r" / "best.pt")
    assert info.direction == "thermal2rgb" and info.normalisation.target_hi == 255.0


def test_workers_do_not_change_the_result(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    # augmentation is a function of (seed, epoch, index), never of the process that loads
    inline = train(_config(data_dir, tmp_path / "w0", epochs=2, workers=0), progress=False)
    loaded = train(_config(data_dir, tmp_path / "w1", epochs=2, workers=1), progress=False)
    a, b = inline.network.state_dict(), loaded.network.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)


@pytest.mark.slow
def test_augmented_beats_regular_when_thermal_depends_on_the_weather(
    tmp_path: pathlib.Path,
) -> None:
    # the tiny dataset's temperatures carry an offset of 0.8 x the last day's mean air
    # temperature, which no image shows: only the augmented network can predict it
    data = write_tiny_dataset(tmp_path / "data", n_per_split=(32, 8, 0), size_hw=(32, 48))
    best = {}
    for arch in ("regular", "augmented"):
        config = TrainConfig(
            data=data,
            out=tmp_path / arch,
            arch=arch,
            width=1 / 8,  # type: ignore[arg-type]
            epochs=25,
            patience=0,
            gamma=0.0,  # the paper's loss and monitor, as when this was measured
            monitor="l1",
        )
        best[arch] = train(config, progress=False).best_val_l1
    # measured: 7.6 °C regular, 1.5 °C augmented (L1 x 40 °C)
    assert best["augmented"] < 0.5 * best["regular"], best


def test_gradient_loss_and_sift_monitor(data_dir: pathlib.Path, tmp_path: pathlib.Path) -> None:
    result = train(_config(data_dir, tmp_path / "r", epochs=3, gamma=50.0, monitor="sift",
                           size=(64, 80)), progress=False)
    rows = result.history
    for row in rows:
        assert row["train_grad_l1"] > 0
        assert row["train_loss"] == pytest.approx(100 * row["train_l1"]
                                                  + 50 * row["train_grad_l1"], rel=1e-4)
        assert row["val_sift_correct"] >= 0 and 0 <= row["val_sift_share"] <= 1
    # best.pt is the epoch with the most correct validation matches (ties: lower L1)
    best = min(rows, key=lambda r: (-r["val_sift_correct"], r["val_l1"]))
    assert result.best_epoch == best["epoch"]
    assert result.best_val_l1 == pytest.approx(best["val_l1"])
    saved = read_checkpoint(result.best_path)
    assert saved["epoch"] == best["epoch"]
    assert saved["state"]["best_score"] == pytest.approx(
        -best["val_sift_correct"] + 1e-3 * best["val_l1"])


def test_intensity_dataset_trains_per_image(tmp_path: pathlib.Path) -> None:
    import numpy as np

    import sedift_data
    from sedift_data.testing import make_sample

    root = tmp_path / "data"
    for split, n in (("train", 4), ("val", 2)):
        with sedift_data.ShardWriter(root / split / "urban-00000.h5", rig_json={"kind": "id"},
                                     split=split, category="urban", height=32, width=40,
                                     thermal_unit="intensity") as writer:
            for k in range(n):
                s = make_sample(3, index=k, size_hw=(32, 40), split=split, category="urban")
                s["thermal"] = np.clip(s["thermal"] * 4 + 60, 0, 255).astype(np.float32)
                s["meta"] = {**s["meta"], "thermal_unit": "intensity"}
                writer.add(**s)
    result = train(_config(root, tmp_path / "r", epochs=1), progress=False)
    assert result.normalisation.per_image
    assert (result.normalisation.target_lo, result.normalisation.target_hi) == (0.0, 255.0)
    assert "val_l1_intensity" in result.history[0]
    fixed = train(_config(root, tmp_path / "f", epochs=1, normalise="fixed"), progress=False)
    assert not fixed.normalisation.per_image


def test_sift_monitor_waits_while_the_l1_still_falls(
    data_dir: pathlib.Path, tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # scripted validation: the SIFT count never beats epoch 1, the L1 falls until epoch 5
    from sedift_model._trainer import Trainer

    l1_by_epoch = iter([0.5, 0.4, 0.3, 0.2, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    sift_by_epoch = iter([5.0] + [4.0] * 9)

    def scripted(self: Trainer) -> dict[str, float]:
        return {"val_l1": next(l1_by_epoch), "val_sift_correct": next(sift_by_epoch),
                "val_sift_share": 0.1}

    monkeypatch.setattr(Trainer, "validate", scripted)
    result = train(_config(data_dir, tmp_path / "s", epochs=10, patience=2, patience_steps=0,
                           monitor="sift"), progress=False)
    # best.pt stays the SIFT choice (epoch 1), but the run goes on until the L1 is flat
    assert result.best_epoch == 1
    assert result.stopped_early and result.epochs == 7
    assert [r["improved"] for r in result.history] == [1, 0, 0, 0, 0, 0, 0]


def test_resume_rescores_the_best_epoch(data_dir: pathlib.Path, tmp_path: pathlib.Path,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    # a last.pt whose best score is on another scale (a last.pt written before best_score
    # existed falls back to its best val L1, but a SIFT score is minus a count) must not
    # freeze best.pt: the resumed run scores its best epoch again by the current rule
    from sedift_model._trainer import Trainer
    from sedift_model.checkpoint import save_checkpoint

    l1_by_epoch = iter([0.5, 0.4, 0.3])

    def scripted(self: Trainer) -> dict[str, float]:
        return {"val_l1": next(l1_by_epoch)}

    monkeypatch.setattr(Trainer, "validate", scripted)
    run = tmp_path / "old"
    train(_config(data_dir, run, epochs=1, monitor="l1"), progress=False)
    saved = read_checkpoint(run / "last.pt")
    saved["state"]["best_score"] = -16.0
    save_checkpoint(run / "last.pt", saved)
    resumed = train(_config(data_dir, run, epochs=3, monitor="l1", resume=True), progress=False)
    assert [r["improved"] for r in resumed.history] == [1, 1, 1]
    assert resumed.best_epoch == 3
