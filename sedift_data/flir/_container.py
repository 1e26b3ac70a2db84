"""The containers around FLIR records: JPEG APP1 ``FLIR\\0`` chunks and the FFF header/directory.

Parsing never trusts a length or an offset: each is checked against the bytes actually present
before it is used, and each failure raises :class:`FlirFormatError` naming the problem (the
caller adds the file name).
"""

from __future__ import annotations

import logging
import struct
from dataclasses import dataclass

from sedift_data.errors import FlirFormatError

logger = logging.getLogger(__name__)

FLIR_APP1_MAGIC = b"FLIR\x00"
EXIF_APP1_MAGIC = b"Exif\x00\x00"
FFF_MAGICS = (b"FFF\x00", b"AFF\x00")
HEADER_SIZE = 0x40
ENTRY_SIZE = 32
MAX_SEGMENT_LENGTH = 0xFFFE  # the APP1 length field, which counts its own 2 bytes
CHUNK_HEADER_SIZE = 8
MAX_CHUNK_DATA = MAX_SEGMENT_LENGTH - 2 - CHUNK_HEADER_SIZE

# record type ids (flir-format.md section 2.3)
RAW_DATA = 0x01
EMBEDDED_IMAGE = 0x0E
CAMERA_INFO = 0x20
PIP = 0x2A
GPS_INFO = 0x2B


@dataclass(frozen=True)
class JpegSegments:
    """What the reader needs from a JPEG's header segments."""

    flir_chunks: list[tuple[int, int, bytes]]  # (index, last index, data after the 8-byte header)
    exif: bytes | None  # TIFF bytes after "Exif\0\0", first EXIF APP1 only


@dataclass(frozen=True)
class Record:
    """One entry of the FFF record directory."""

    type: int
    subtype: int
    version: int
    index_id: int
    offset: int
    length: int


@dataclass(frozen=True)
class FffStream:
    """A parsed FFF header and directory over the stream's bytes."""

    data: bytes
    creator: str
    version: int
    byte_order: str  # "big" or "little" (header and directory)
    records: list[Record]

    def payload(self, record: Record) -> bytes:
        """The bytes of one record (bounds already checked at parse time)."""
        return self.data[record.offset : record.offset + record.length]

    def first(self, record_type: int) -> Record | None:
        """The first directory entry of a type, or None."""
        for rec in self.records:
            if rec.type == record_type:
                return rec
        return None


def scan_jpeg(data: bytes) -> JpegSegments:
    """Walk a JPEG's marker segments up to the scan and collect FLIR chunks and EXIF.

    Raises:
        FlirFormatError: If the marker structure is broken before the first scan.
    """
    if data[:2] != b"\xff\xd8":
        raise FlirFormatError("not a JPEG (no SOI marker)")
    chunks: list[tuple[int, int, bytes]] = []
    exif: bytes | None = None
    pos = 2
    n = len(data)
    while True:
        if pos >= n:
            raise FlirFormatError(f"JPEG ends at byte {n} before the image scan (truncated)")
        if data[pos] != 0xFF:
            raise FlirFormatError(f"JPEG marker expected at byte {pos}, found 0x{data[pos]:02x}")
        while pos < n and data[pos] == 0xFF:  # fill bytes
            pos += 1
        if pos >= n:
            raise FlirFormatError("JPEG truncated inside a marker")
        marker = data[pos]
        pos += 1
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:
            continue  # standalone markers carry no length
        if marker in (0xD9, 0xDA):
            break  # EOI or start of scan: no more header segments
        if pos + 2 > n:
            raise FlirFormatError(f"JPEG truncated in the length of segment 0xff{marker:02x}")
        (length,) = struct.unpack_from(">H", data, pos)
        if length < 2 or pos + length > n:
            raise FlirFormatError(
                f"JPEG segment 0xff{marker:02x} at byte {pos - 2} claims {length} bytes, "
                f"only {n - pos} remain (truncated or corrupt)"
            )
        body = data[pos + 2 : pos + length]
        if marker == 0xE1:
            if body.startswith(FLIR_APP1_MAGIC):
                if len(body) < CHUNK_HEADER_SIZE:
                    raise FlirFormatError(f"FLIR APP1 chunk at byte {pos - 2} is too short")
                chunks.append((body[6], body[7], body[CHUNK_HEADER_SIZE:]))
            elif body.startswith(EXIF_APP1_MAGIC) and exif is None:
                exif = body[len(EXIF_APP1_MAGIC) :]
        pos += length
    return JpegSegments(flir_chunks=chunks, exif=exif)


def join_chunks(chunks: list[tuple[int, int, bytes]]) -> bytes:
    """Reassemble the FFF stream from APP1 chunks (index order), checking indices and counts.

    Raises:
        FlirFormatError: No chunk, inconsistent counts, duplicate, out-of-range or missing index.
    """
    if not chunks:
        raise FlirFormatError("no FLIR APP1 segment: not a FLIR radiometric JPEG")
    if len(chunks) > 1 and all(i == 0 and last == 0 for i, last, _ in chunks):
        # some software writes zeros for the counts (ExifTool.pm): keep file order
        logger.debug("FLIR chunks carry no indices; joining %d chunks in file order", len(chunks))
        return b"".join(c for _, _, c in chunks)
    lasts = sorted({last for _, last, _ in chunks})
    if len(lasts) != 1:
        raise FlirFormatError(f"FLIR APP1 chunks disagree on the chunk count (last index {lasts})")
    last = lasts[0]
    by_index: dict[int, bytes] = {}
    for index, _, body in chunks:
        if index > last:
            raise FlirFormatError(f"FLIR APP1 chunk index {index} exceeds the last index {last}")
        if index in by_index:
            raise FlirFormatError(f"duplicate FLIR APP1 chunk index {index}")
        by_index[index] = body
    missing = [i for i in range(last + 1) if i not in by_index]
    if missing:
        raise FlirFormatError(
            f"missing FLIR APP1 chunk(s) {missing[:5]} of {last + 1} (file truncated or edited)"
        )
    return b"".join(by_index[i] for i in range(last + 1))


def parse_fff(data: bytes) -> FffStream:
    """Parse an FFF header and record directory (either byte order).

    Raises:
        FlirFormatError: Bad magic, unsupported version, a directory or record outside the stream.
    """
    n = len(data)
    if n < HEADER_SIZE:
        raise FlirFormatError(
            f"FFF stream is {n} bytes, shorter than its {HEADER_SIZE}-byte header"
        )
    if data[:4] not in FFF_MAGICS:
        raise FlirFormatError(f"FFF stream starts with {data[:4]!r}, expected b'FFF\\x00'")
    creator = data[4:20].split(b"\x00", 1)[0].decode("latin-1")
    # ExifTool's rule: the version, read big-endian, must be 100..199, else try little-endian
    order, fmt = "big", ">"
    (version,) = struct.unpack_from(">I", data, 0x14)
    if not 100 <= version < 200:
        order, fmt = "little", "<"
        (version,) = struct.unpack_from("<I", data, 0x14)
    if not 100 <= version < 200:
        raise FlirFormatError(
            f"unsupported FFF version (0x{struct.unpack_from('>I', data, 0x14)[0]:08x}); "
            "expected 100..199 in either byte order"
        )
    dir_offset, n_entries = struct.unpack_from(fmt + "II", data, 0x18)
    if dir_offset < HEADER_SIZE or dir_offset > n or n_entries > (n - dir_offset) // ENTRY_SIZE:
        raise FlirFormatError(
            f"FFF record directory ({n_entries} entries at offset {dir_offset}) lies outside "
            f"the {n}-byte stream"
        )
    records: list[Record] = []
    seen: set[int] = set()
    for k in range(n_entries):
        typ, sub, ver, idx, off, length = struct.unpack_from(
            fmt + "HHIIII", data, dir_offset + k * ENTRY_SIZE
        )
        if typ == 0:
            continue  # empty slot
        if off > n or length > n - off:
            raise FlirFormatError(
                f"FFF record 0x{typ:02x} (entry {k}) at offset {off} with length {length} "
                f"points outside the {n}-byte stream"
            )
        if typ in seen:
            logger.debug("FFF record 0x%02x appears more than once; the first is used", typ)
        seen.add(typ)
        records.append(Record(typ, sub, ver, idx, off, length))
    return FffStream(data=data, creator=creator, version=version, byte_order=order, records=records)


def build_fff(
    records: list[tuple[int, int, int, bytes]],
    *,
    byte_order: str = "big",
    creator: str = "",
    version: int = 100,
) -> bytes:
    """Build an FFF stream from ``(type, subtype, version, payload)`` records.

    Args:
        records: The records in stream order.
        byte_order: ``"big"`` (FLIR cameras) or ``"little"`` (DJI Zenmuse XT2) header/directory.
        creator: Up to 16 bytes of creator text.
        version: FFF format version (100 or 101).
    """
    fmt = ">" if byte_order == "big" else "<"
    if byte_order not in ("big", "little"):
        raise ValueError(f"byte_order must be 'big' or 'little', got {byte_order!r}")
    n = len(records)
    first = HEADER_SIZE + ENTRY_SIZE * n
    header = bytearray(HEADER_SIZE)
    header[0:4] = b"FFF\x00"
    header[4 : 4 + min(16, len(creator))] = creator.encode("latin-1")[:16]
    struct.pack_into(fmt + "IIII", header, 0x14, version, HEADER_SIZE, n, n + 1)
    directory = bytearray()
    body = bytearray()
    offset = first
    for k, (typ, sub, ver, payload) in enumerate(records):
        directory += struct.pack(
            fmt + "HHIIIIIII", typ, sub, ver, k + 1, offset, len(payload), 0, 0, 0
        )
        body += payload
        offset += len(payload)
    return bytes(header) + bytes(directory) + bytes(body)


def split_chunks(fff: bytes, *, max_data: int = MAX_CHUNK_DATA) -> list[bytes]:
    """Split an FFF stream into complete APP1 segments (marker, length, ``FLIR\\0`` header, data).

    Raises:
        ValueError: If the stream needs more than 256 chunks.
    """
    if not 1 <= max_data <= MAX_CHUNK_DATA:
        raise ValueError(f"max_data must be in 1..{MAX_CHUNK_DATA}, got {max_data}")
    pieces = [fff[i : i + max_data] for i in range(0, len(fff), max_data)] or [b""]
    if len(pieces) > 256:
        raise ValueError(f"FFF stream of {len(fff)} bytes needs {len(pieces)} > 256 APP1 chunks")
    last = len(pieces) - 1
    out = []
    for index, piece in enumerate(pieces):
        body = FLIR_APP1_MAGIC + bytes([1, index, last]) + piece
        out.append(b"\xff\xe1" + struct.pack(">H", len(body) + 2) + body)
    return out


def record_byte_order(payload: bytes, expected_marker: int) -> str:
    """Byte order of a record from its first uint16 (ExifTool: toggle when LE value >= 0x100).

    Raises:
        FlirFormatError: If the record is shorter than its marker.
    """
    if len(payload) < 2:
        raise FlirFormatError("record too short for its byte-order marker")
    (le,) = struct.unpack_from("<H", payload, 0)
    if le == expected_marker or le < 0x100:
        return "little"
    return "big"
