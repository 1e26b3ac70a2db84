"""Checkpoints: atomic save, safe typed-error load, load_checkpoint for prediction."""

from __future__ import annotations

import pathlib

import pytest
import torch

from sedift_data.errors import CheckpointError
from sedift_model.checkpoint import (
    CHECKPOINT_FORMAT,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from sedift_model.config import NetworkConfig, TrainConfig
from sedift_model.data import Normalisation

NORM = Normalisation(
    direction="rgb2thermal",
    target_lo=-20.0,
    target_hi=60.0,
    input_lo=0.0,
    input_hi=255.0,
    input_mean=0.4,
    weather_mean_c=11.0,
    weather_std_c=7.5,
)


def _payload(width: float = 1 / 16, arch: str = "augmented") -> dict[str, object]:
    torch.manual_seed(0)
    network = NetworkConfig(arch=arch, width=width)  # type: ignore[arg-type]
    net = network.build()
    config = TrainConfig(data="d", out="r", arch=arch, width=width)  # type: ignore[arg-type]
    return {
        "network": network.to_dict(),
        "state_dict": net.state_dict(),
        "epoch": 3,
        "config": config.to_dict(),
        "normalisation": NORM.to_dict(),
        "state": {"best_val_l1": 0.125, "best_epoch": 2, "bad_epochs": 1},
        "history": [{"epoch": 1, "val_l1": 0.5}],
        "rng": {"torch": torch.get_rng_state()},
    }


def test_round_trip(tmp_path: pathlib.Path) -> None:
    payload = _payload()
    path = save_checkpoint(tmp_path / "last.pt", payload)
    data = read_checkpoint(path)
    assert data["format"] == CHECKPOINT_FORMAT
    assert data["epoch"] == 3
    for key, value in payload["state_dict"].items():  # type: ignore[attr-defined]
        assert torch.equal(data["state_dict"][key], value)
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]  # no temporary left


def test_load_checkpoint_gives_an_eval_network_and_its_normalisation(
    tmp_path: pathlib.Path,
) -> None:
    payload = _payload()
    save_checkpoint(tmp_path / "best.pt", payload)
    net, info = load_checkpoint(tmp_path / "best.pt")
    assert not net.training
    assert info.arch == "augmented" and info.direction == "rgb2thermal"
    assert info.normalisation == NORM
    assert info.epoch == 3 and info.best_val_l1 == 0.125 and info.best_epoch == 2
    assert info.config is not None and info.config.width == 1 / 16
    for key, value in net.state_dict().items():
        assert torch.equal(value, payload["state_dict"][key])  # type: ignore[index]
    out = net(torch.zeros(1, 1, 16, 16), torch.zeros(1, 72))
    assert out.shape == (1, 1, 16, 16)


def test_a_failed_save_leaves_the_old_file_intact(
    tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "last.pt"
    save_checkpoint(path, _payload())
    before = path.read_bytes()

    def broken_save(obj: object, fh: object) -> None:
        fh.write(b"half a checkpoint")  # type: ignore[attr-defined]
        raise OSError("disk full")

    monkeypatch.setattr(torch, "save", broken_save)
    with pytest.raises(OSError, match="disk full"):
        save_checkpoint(path, _payload())
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["last.pt"]


def test_bad_files_raise_checkpoint_error_naming_the_file(tmp_path: pathlib.Path) -> None:
    with pytest.raises(CheckpointError, match=r"missing\.pt: checkpoint file not found"):
        read_checkpoint(tmp_path / "missing.pt")
    garbage = tmp_path / "garbage.pt"
    garbage.write_bytes(b"\x00\x01 not a checkpoint")
    with pytest.raises(CheckpointError, match=r"garbage\.pt: not a readable"):
        load_checkpoint(garbage)
    truncated = tmp_path / "truncated.pt"
    save_checkpoint(truncated, _payload())
    truncated.write_bytes(truncated.read_bytes()[:5000])
    with pytest.raises(CheckpointError, match=r"truncated\.pt"):
        load_checkpoint(truncated)
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, foreign)
    with pytest.raises(CheckpointError, match="not a sedift checkpoint"):
        read_checkpoint(foreign)
    future = tmp_path / "future.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "version": 99}, future)
    with pytest.raises(CheckpointError, match="version 99"):
        read_checkpoint(future)


def test_weights_that_do_not_fit_the_network(tmp_path: pathlib.Path) -> None:
    payload = _payload(width=1 / 16)
    payload["network"] = NetworkConfig(arch="augmented", width=1 / 8).to_dict()
    save_checkpoint(tmp_path / "mismatch.pt", payload)
    with pytest.raises(CheckpointError, match="do not fit"):
        load_checkpoint(tmp_path / "mismatch.pt")


def test_code_is_never_unpickled(tmp_path: pathlib.Path) -> None:
    class Evil:
        def __reduce__(self) -> tuple[object, ...]:
            return (print, ("pwned",))

    path = tmp_path / "evil.pt"
    torch.save({"format": CHECKPOINT_FORMAT, "version": 1, "x": Evil()}, path)
    with pytest.raises(CheckpointError, match=r"evil\.pt"):
        read_checkpoint(path)


def test_training_payload_keys_and_run_progress(tmp_path: pathlib.Path) -> None:
    from sedift_model.checkpoint import RunProgress, training_payload
    from sedift_model.data import Normalisation

    config = TrainConfig(data="d", out="r", width=0.0625)  # type: ignore[arg-type]
    norm = Normalisation(direction="rgb2thermal", target_lo=-20.0, target_hi=60.0, input_lo=0.0,
                         input_hi=255.0, input_mean=0.4)
    progress = RunProgress(best_val_l1=0.2, best_epoch=3, bad_epochs=1, best_score=-5.0,
                           history=[{"epoch": 1}])
    common = {"network": config.network_config(), "state_dict": {}, "epoch": 3,
              "config": config, "normalisation": norm, "run_progress": progress,
              "versions": {"sedift": "x", "torch": "y"}}
    best = training_payload(**common)  # type: ignore[arg-type]
    assert "optimizer" not in best and best["state"]["best_score"] == -5.0
    again = RunProgress.from_checkpoint(best)
    assert again == progress
    # a checkpoint from before the monitor option: its best score is its best L1
    old = {"state": {"best_val_l1": 0.3, "best_epoch": 2, "bad_epochs": 0}}
    assert RunProgress.from_checkpoint(old).best_score == 0.3
    with pytest.raises(ValueError, match="rng"):
        training_payload(**common, resume_state={  # type: ignore[arg-type]
            "optimizer": {}, "discriminator": None, "disc_optimizer": None, "scaler": None})
    full = training_payload(**common, resume_state={  # type: ignore[arg-type]
        "optimizer": {}, "discriminator": None, "disc_optimizer": None, "scaler": None,
        "rng": {"torch": None}})
    path = save_checkpoint(tmp_path / "last.pt", full)
    assert read_checkpoint(path)["rng"] == {"torch": None}
