"""verify_dataset: a clean dataset passes; each kind of damage is reported, not raised."""

from __future__ import annotations

import json
import pathlib
import shutil

import h5py
import pytest

from sedift_data.errors import InputNotFoundError
from sedift_data.shards.verify import verify_dataset
from sedift_data.testing import write_tiny_dataset, write_tiny_shard

HW = (12, 16)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory) -> pathlib.Path:
    return write_tiny_dataset(tmp_path_factory.mktemp("v") / "data", n_per_split=(4, 2, 2),
                              size_hw=HW)


@pytest.fixture
def data(pristine: pathlib.Path, tmp_path: pathlib.Path) -> pathlib.Path:
    return pathlib.Path(shutil.copytree(pristine, tmp_path / "data"))


def _kinds(report: object) -> dict[str, set[str]]:
    out: dict[str, set[str]] = {}
    for p in report.problems:  # type: ignore[attr-defined]
        out.setdefault(p.kind, set()).add(p.path)
    return out


def test_clean_dataset_is_ok(data: pathlib.Path) -> None:
    report = verify_dataset(data)
    assert report.ok, report.to_text()
    assert (report.shards_checked, report.samples) == (7, 8)  # val, test: no object shard
    assert "OK" in report.to_text()


def test_corrupted_byte_is_a_checksum_problem(data: pathlib.Path) -> None:
    shard = data / "train" / "urban-00000.h5"
    blob = bytearray(shard.read_bytes())
    blob[len(blob) // 2] ^= 0xFF
    shard.write_bytes(bytes(blob))
    report = verify_dataset(data)
    assert not report.ok
    assert "train/urban-00000.h5" in _kinds(report)["checksum"]
    assert verify_dataset(data, checksums=False).ok  # same size, same header: only the hash sees it


def test_missing_shard(data: pathlib.Path) -> None:
    (data / "val" / "nature-00000.h5").unlink()
    kinds = _kinds(verify_dataset(data))
    assert kinds == {"missing": {"val/nature-00000.h5"}}


def test_wrong_count_in_manifest(data: pathlib.Path) -> None:
    path = data / "manifest.json"
    manifest = json.loads(path.read_text())
    entry = next(s for s in manifest["shards"] if s["path"] == "train/urban-00000.h5")
    entry["count"] += 1
    path.write_text(json.dumps(manifest))
    kinds = _kinds(verify_dataset(data))
    assert kinds["count"] == {"train/urban-00000.h5"}
    assert "manifest" in kinds  # the stored totals no longer add up


def test_wrong_count_in_shard(data: pathlib.Path) -> None:
    shard = data / "test" / "urban-00000.h5"  # 1 sample: make it claim 0 rows
    with h5py.File(shard, "r+") as f:
        f.attrs["count"] = 0
        for name in ("rgb", "thermal", "raw", "valid", "weather", "weather_interpolated"):
            f[name].resize(0, axis=0)
    report = verify_dataset(data, checksums=False)
    problems = [p for p in report.problems if p.path == "test/urban-00000.h5"]
    assert problems and all(p.kind in {"schema", "size", "count"} for p in problems)
    assert any("rows" in p.message or "samples" in p.message for p in problems)


def test_other_schema_version(data: pathlib.Path) -> None:
    with h5py.File(data / "train" / "object-00000.h5", "r+") as f:
        f.attrs["schema_version"] = 99
    report = verify_dataset(data, checksums=False)
    schema = [p for p in report.problems if p.kind == "schema"]
    assert [p.path for p in schema] == ["train/object-00000.h5"]
    assert "version 99" in schema[0].message and "(1, 2)" in schema[0].message


def test_stray_shard_and_tmp_file(data: pathlib.Path) -> None:
    write_tiny_shard(data / "train" / "urban-00001.h5", n=1, size_hw=HW, seed=9)
    (data / "val" / "urban-00001.h5.tmp").write_bytes(b"partial")
    kinds = _kinds(verify_dataset(data))
    assert kinds == {"stray": {"train/urban-00001.h5"}, "tmp": {"val/urban-00001.h5.tmp"}}


def test_duplicate_capture(tmp_path: pathlib.Path) -> None:
    data = tmp_path / "d"
    write_tiny_shard(data / "train" / "urban-00000.h5", n=2, size_hw=HW)
    write_tiny_shard(data / "val" / "urban-00000.h5", n=1, size_hw=HW, split="val")  # same seed
    from sedift_data.shards.manifest import manifest_from_shards, write_manifest

    write_manifest(data, manifest_from_shards(data, rig={}, build_options={}))
    kinds = _kinds(verify_dataset(data))
    assert kinds == {"duplicate": {"val/urban-00000.h5"}}


def test_missing_manifest(data: pathlib.Path) -> None:
    (data / "manifest.json").unlink()
    report = verify_dataset(data)
    assert "manifest" in _kinds(report)
    assert {p.kind for p in report.problems} == {"manifest", "stray"}


def test_shard_moved_to_another_split_folder(data: pathlib.Path) -> None:
    path = data / "manifest.json"
    manifest = json.loads(path.read_text())
    entry = next(s for s in manifest["shards"] if s["path"] == "val/urban-00000.h5")
    (data / "val" / "urban-00000.h5").rename(data / "test" / "urban-00007.h5")
    entry["path"] = "test/urban-00007.h5"
    entry["split"] = "test"
    manifest["shards"].sort(key=lambda s: s["path"])
    path.write_text(json.dumps(manifest))
    kinds = _kinds(verify_dataset(data))
    assert kinds["layout"] == {"test/urban-00007.h5"}


def test_not_a_folder(tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputNotFoundError):
        verify_dataset(tmp_path / "nope")


def test_progress_callback_sees_every_listed_shard(data: pathlib.Path) -> None:
    seen: list[str] = []
    verify_dataset(data, checksums=False, on_shard=seen.append)
    listed = [s["path"] for s in json.loads((data / "manifest.json").read_text())["shards"]]
    assert seen == listed and len(seen) == 7
