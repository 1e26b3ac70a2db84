"""Bad FLIR input: every failure is a FlirFormatError naming the file and the problem."""

from __future__ import annotations

import pathlib
import struct

import cv2
import numpy as np
import pytest

from sedift_data.errors import FlirFormatError, InputNotFoundError, SediftError
from sedift_data.flir import build_fff, read_flir, read_flir_bytes, write_flir_jpeg
from sedift_data.flir._container import split_chunks
from sedift_data.radiometry import RadiometricParams, temp_c_to_raw

PARAMS = RadiometricParams.nominal()


def _raw(h: int = 24, w: int = 20) -> np.ndarray:
    yy, xx = np.mgrid[0:h, 0:w]
    return temp_c_to_raw(20.0 + xx + 0.5 * yy, PARAMS, as_uint16=True)


def _visible() -> np.ndarray:
    v = np.zeros((48, 40, 3), np.uint8)
    v[:, :20] = 200
    return v


def _tail_jpeg() -> bytes:
    _, buf = cv2.imencode(".jpg", np.zeros((8, 8, 3), np.uint8))
    return buf.tobytes()


def _wrap(fff: bytes, chunks: list[bytes] | None = None) -> bytes:
    """A JPEG: SOI, FLIR APP1 chunks of ``fff`` (or the given segments), then a tiny image."""
    segs = split_chunks(fff, max_data=4000) if chunks is None else chunks
    return b"\xff\xd8" + b"".join(segs) + _tail_jpeg()[2:]


def _fff(**kw: object) -> bytes:
    return build_fff(raw=_raw(), params=PARAMS, visible=_visible(), **kw)  # type: ignore[arg-type]


def _entries(fff: bytes) -> list[tuple[int, int, int, int]]:
    """(entry position, type, offset, length) for a big-endian header."""
    (n,) = struct.unpack_from(">I", fff, 0x1C)
    out = []
    for k in range(n):
        pos = 0x40 + 32 * k
        typ = struct.unpack_from(">H", fff, pos)[0]
        off, length = struct.unpack_from(">II", fff, pos + 12)
        out.append((pos, typ, off, length))
    return out


def _entry_of(fff: bytes, typ: int) -> tuple[int, int, int]:
    for pos, t, off, length in _entries(fff):
        if t == typ:
            return pos, off, length
    raise AssertionError(typ)


def _expect(data: bytes, match: str, tmp_path: pathlib.Path, name: str = "bad.jpg") -> None:
    path = tmp_path / name
    path.write_bytes(data)
    with pytest.raises(FlirFormatError, match=match) as info:
        read_flir(path)
    assert str(path) in str(info.value)  # names the file


def test_valid_baseline_reads(tmp_path: pathlib.Path) -> None:
    path = tmp_path / "ok.jpg"
    path.write_bytes(_wrap(_fff()))
    im = read_flir(path)
    np.testing.assert_array_equal(im.raw, _raw())


def test_missing_file_and_folder(tmp_path: pathlib.Path) -> None:
    with pytest.raises(InputNotFoundError, match=r"missing\.jpg"):
        read_flir(tmp_path / "missing.jpg")
    with pytest.raises(InputNotFoundError, match="folder"):
        read_flir(tmp_path)


def test_not_a_flir_file(tmp_path: pathlib.Path) -> None:
    _expect(_tail_jpeg(), "no FLIR APP1 segment", tmp_path)
    _expect(b"", "neither a JPEG nor an FFF", tmp_path)
    _expect(b"GIF89a......", "neither a JPEG nor an FFF", tmp_path)
    _expect(b"\xff\xd8", "truncated", tmp_path)


def test_chunk_problems(tmp_path: pathlib.Path) -> None:
    segs = split_chunks(_fff(), max_data=1000)
    assert len(segs) >= 3
    _expect(_wrap(b"", segs[:1] + segs[2:]), r"missing FLIR APP1 chunk\(s\) \[1\]", tmp_path)
    _expect(_wrap(b"", segs[:-1]), "missing FLIR APP1 chunk", tmp_path)
    _expect(
        _wrap(b"", [segs[0], segs[1], segs[1], *segs[2:]]),
        "duplicate FLIR APP1 chunk index 1",
        tmp_path,
    )
    bad_last = bytearray(segs[1])
    bad_last[11] = 0x40  # "last index" of chunk 1
    _expect(
        _wrap(b"", [segs[0], bytes(bad_last), *segs[2:]]), "disagree on the chunk count", tmp_path
    )
    bad_idx = bytearray(segs[1])
    bad_idx[10], bad_idx[11] = 0x50, 0x60
    _expect(_wrap(b"", [segs[0], bytes(bad_idx), *segs[2:]]), "disagree|exceeds", tmp_path)
    # chunks out of file order are fine: the index decides
    path = tmp_path / "swapped.jpg"
    path.write_bytes(_wrap(b"", [segs[1], segs[0], *segs[2:]]))
    np.testing.assert_array_equal(read_flir(path).raw, _raw())


def test_broken_jpeg_segments(tmp_path: pathlib.Path) -> None:
    data = _wrap(_fff())
    _expect(data[:3000], "truncated|claims", tmp_path)
    seg_len = bytearray(data)
    seg_len[4:6] = b"\xff\xff"  # first APP1 claims more than there is
    _expect(bytes(seg_len[:20000]), "claims|truncated", tmp_path)
    junk = bytearray(data)
    junk[2] = 0x00  # no marker where one must be
    _expect(bytes(junk), "marker expected", tmp_path)


def test_fff_header_problems(tmp_path: pathlib.Path) -> None:
    fff = bytearray(_fff())
    bad = bytearray(fff)
    bad[0:4] = b"XYZ\x00"
    _expect(_wrap(bytes(bad)), "expected b'FFF", tmp_path)
    bad = bytearray(fff)
    struct.pack_into(">I", bad, 0x14, 7)
    _expect(_wrap(bytes(bad)), "unsupported FFF version", tmp_path)
    bad = bytearray(fff)
    struct.pack_into(">I", bad, 0x1C, 0x7FFFFFFF)  # absurd directory size
    _expect(_wrap(bytes(bad)), "directory .* lies outside", tmp_path)
    bad = bytearray(fff)
    struct.pack_into(">I", bad, 0x18, 0xFFFFFF00)
    _expect(_wrap(bytes(bad)), "lies outside", tmp_path)
    _expect(_wrap(bytes(fff[:0x30])), "shorter than its 64-byte header", tmp_path)


@pytest.mark.parametrize("field, value", [(12, 0xFFFFFFF0), (16, 0xFFFFFFF0), (16, 10**8)])
def test_record_outside_stream(tmp_path: pathlib.Path, field: int, value: int) -> None:
    fff = bytearray(_fff())
    pos, _, _ = _entry_of(bytes(fff), 0x01)
    struct.pack_into(">I", fff, pos + field, value)
    _expect(_wrap(bytes(fff)), r"record 0x01 .* points outside the \d+-byte stream", tmp_path)


def test_missing_records(tmp_path: pathlib.Path) -> None:
    fff = bytearray(_fff())
    pos, _, _ = _entry_of(bytes(fff), 0x01)
    struct.pack_into(">H", fff, pos, 0)  # empty the RawData slot
    _expect(_wrap(bytes(fff)), "no RawData record", tmp_path)
    fff = bytearray(_fff())
    pos, _, _ = _entry_of(bytes(fff), 0x20)
    struct.pack_into(">H", fff, pos, 0)
    _expect(_wrap(bytes(fff)), "no CameraInfo record", tmp_path)


def test_raw_size_problems(tmp_path: pathlib.Path) -> None:
    fff = bytearray(_fff())
    _, off, _ = _entry_of(bytes(fff), 0x01)
    bad = bytearray(fff)
    struct.pack_into("<HH", bad, off + 2, 21, 24)  # record says 21 wide, PNG is 20
    _expect(_wrap(bytes(bad)), "RawData PNG is 20x24, the record declares 21x24", tmp_path)
    bad = bytearray(fff)
    struct.pack_into("<HH", bad, off + 2, 65535, 65535)  # would need 8 GiB
    _expect(_wrap(bytes(bad)), "implausible size 65535x65535", tmp_path)
    bad = bytearray(fff)
    struct.pack_into(">II", bad, off + 32 + 16, 60000, 60000)  # PNG IHDR claims a huge image
    _expect(_wrap(bytes(bad)), "RawData PNG is 60000x60000", tmp_path)
    # raw uint16 whose length does not match width x height
    fff_le = bytearray(_fff(raw_encoding="raw-le"))
    _, off, _ = _entry_of(bytes(fff_le), 0x01)
    struct.pack_into("<H", fff_le, off + 2, 19)
    _expect(_wrap(bytes(fff_le)), r"RawData holds 960 bytes, expected 19x24x2 = 912", tmp_path)


def test_corrupt_png_and_jpeg(tmp_path: pathlib.Path) -> None:
    fff = bytearray(_fff())
    _, off, length = _entry_of(bytes(fff), 0x01)
    idat = bytes(fff).index(b"IDAT", off)
    for k in range(idat + 8, min(idat + 40, off + length - 12)):
        fff[k] ^= 0x5A
    _expect(_wrap(bytes(fff)), "corrupt RawData PNG", tmp_path)
    fff = bytearray(_fff())
    _, off, length = _entry_of(bytes(fff), 0x0E)
    # truncate the embedded JPEG inside its record: keep the record length, zero the tail
    fff[off + length - 200 : off + length] = bytes(200)
    _expect(_wrap(bytes(fff)), "embedded JPEG is truncated", tmp_path)
    fff = bytearray(_fff())
    _, off, _ = _entry_of(bytes(fff), 0x0E)
    fff[off + 32 : off + 36] = b"\x00\x00\x00\x00"
    _expect(_wrap(bytes(fff)), "neither JPEG nor PNG", tmp_path)


def test_camera_info_problems(tmp_path: pathlib.Path) -> None:
    fff = bytearray(_fff())
    pos, off, _ = _entry_of(bytes(fff), 0x20)
    struct.pack_into(">I", fff, pos + 16, 0x100)  # CameraInfo cut to 256 bytes
    _expect(_wrap(bytes(fff)), "CameraInfo record is 256 bytes", tmp_path)
    fff = bytearray(_fff())
    struct.pack_into("<f", fff, off + 0x20, 0.0)  # emissivity 0
    _expect(_wrap(bytes(fff)), "unusable parameters: emissivity", tmp_path)
    fff = bytearray(_fff())
    struct.pack_into("<f", fff, off + 0x58, float("nan"))  # PlanckR1 NaN
    _expect(_wrap(bytes(fff)), "unusable parameters", tmp_path)


def test_bare_fff_errors_name_source() -> None:
    with pytest.raises(FlirFormatError, match=r"^cam\.fff: FFF stream is 10 bytes"):
        read_flir_bytes(b"FFF\x00" + bytes(6), source="cam.fff")


# --------------------------------------------------------------------------------------------
# fuzz: mutate and truncate real and written files; only SediftError may come out


_EXTREMES = [b"\xff\xff\xff\xff", b"\x7f\xff\xff\xff", b"\x00\x00\x00\x00", b"\x80\x00\x00\x00"]


def _mutations(data: bytes, rng: np.random.Generator, n: int) -> list[bytes]:
    out = []
    size = len(data)
    for _ in range(n):
        kind = rng.integers(0, 5)
        buf = bytearray(data)
        if kind == 0:  # truncate anywhere
            buf = buf[: int(rng.integers(0, size))]
        elif kind == 1:  # flip a few bytes anywhere
            for pos in rng.integers(0, size, int(rng.integers(1, 12))):
                buf[pos] ^= int(rng.integers(1, 256))
        elif kind == 2:  # flip bytes in the first 4 KiB (headers, directory, CameraInfo)
            for pos in rng.integers(0, min(size, 4096), int(rng.integers(1, 8))):
                buf[pos] = int(rng.integers(0, 256))
        elif kind == 3:  # write an extreme 32-bit value at a 4-byte boundary of the headers
            pos = int(rng.integers(0, min(size, 4096) // 4)) * 4
            buf[pos : pos + 4] = _EXTREMES[int(rng.integers(0, len(_EXTREMES)))]
        else:  # delete or duplicate a slice
            a = int(rng.integers(0, size))
            b = min(size, a + int(rng.integers(1, 2000)))
            buf = buf[:a] + buf[b:] if rng.integers(0, 2) else buf[:b] + buf[a:]
        out.append(bytes(buf))
    return out


def _fuzz(data: bytes, seed: int, n: int) -> dict[str, int]:
    rng = np.random.default_rng(seed)
    outcome = {"ok": 0, "error": 0}
    for k, mutated in enumerate(_mutations(data, rng, n)):
        try:
            read_flir_bytes(mutated, source=f"mutant-{seed}-{k}.jpg")
            outcome["ok"] += 1
        except SediftError as err:
            assert f"mutant-{seed}-{k}.jpg" in str(err)
            outcome["error"] += 1
    return outcome


def test_fuzz_written_files(tmp_path: pathlib.Path) -> None:
    jpeg = write_flir_jpeg(
        tmp_path / "w.jpg", raw=_raw(), params=PARAMS, visible=_visible(),
        exif_time_local=None, max_chunk_data=1500,
    ).read_bytes()  # fmt: skip
    fff_le = _fff(raw_encoding="raw-le", header_byte_order="little")
    total = {"ok": 0, "error": 0}
    for seed, data in enumerate([jpeg, fff_le]):
        for key, value in _fuzz(data, seed, 150).items():
            total[key] += value
    assert total["error"] > 100  # the mutations do hit the parser
    assert total["ok"] + total["error"] == 300


def test_fuzz_real_samples(shared_samples: pathlib.Path) -> None:
    names = ["flir_one_example.jpg", "flir_ax8.jpg", "flir_e40.jpg"]
    errors = 0
    for seed, name in enumerate(names):
        data = (shared_samples / "flir" / name).read_bytes()
        errors += _fuzz(data, 100 + seed, 100)["error"]
    assert errors > 45  # a good share of the 300 mutations is detected (the rest hit pixel data)
