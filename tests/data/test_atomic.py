"""Atomic publishing: all or nothing under the final name, with ordinary permissions."""

from __future__ import annotations

import os
import pathlib
import stat

import pytest

from sedift_data.atomic import atomic_path, atomic_write_bytes, atomic_write_text, file_mode


def test_write_then_read_back_with_umask_permissions(tmp_path: pathlib.Path) -> None:
    out = atomic_write_text(tmp_path / "sub" / "a.json", '{"x": 1}\n', fsync=True)
    assert out.read_text() == '{"x": 1}\n'
    assert stat.S_IMODE(out.stat().st_mode) == file_mode()
    assert file_mode() & 0o044, "published files must be readable by others under umask 022"
    assert sorted(p.name for p in out.parent.iterdir()) == ["a.json"]


def test_failure_leaves_old_file_and_no_temporary(tmp_path: pathlib.Path) -> None:
    target = atomic_write_bytes(tmp_path / "b.bin", b"old")
    with pytest.raises(RuntimeError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"new, half written")
            raise RuntimeError("boom")
    assert target.read_bytes() == b"old"
    assert os.listdir(tmp_path) == ["b.bin"]


def test_suffix_is_kept_for_format_sniffing_writers(tmp_path: pathlib.Path) -> None:
    with atomic_path(tmp_path / "plot.png", suffix=".png") as tmp:
        assert tmp.suffix == ".png" and tmp.parent == tmp_path
        tmp.write_bytes(b"\x89PNG")
    assert (tmp_path / "plot.png").read_bytes() == b"\x89PNG"


def test_published_rig_file_is_not_private(tmp_path: pathlib.Path) -> None:
    from sedift_data.rig import read_rig, write_rig

    out = write_rig(read_rig("flir-one-pro"), tmp_path / "rig.json")
    assert stat.S_IMODE(out.stat().st_mode) == file_mode()
    assert read_rig(out).to_dict()["R"] == read_rig("flir-one-pro").to_dict()["R"]
