"""FLIR radiometric JPEG/FFF files: a native reader and a FLIR One Pro-style writer.

``read_flir(path)`` parses the APP1 ``FLIR`` chunks (or a bare FFF file), the FFF directory and
the RawData, EmbeddedImage, CameraInfo, PiP and GPSInfo records; ``write_flir_jpeg(path, ...)``
writes files that it (and exiftool-based tools) can read. See ``docs/flir.md``.
"""

from __future__ import annotations

from sedift_data.flir.reader import FlirImage, read_flir, read_flir_bytes
from sedift_data.flir.writer import FLIR_ONE_PRO, build_fff, write_fff, write_flir_jpeg

__all__ = [
    "FLIR_ONE_PRO",
    "FlirImage",
    "build_fff",
    "read_flir",
    "read_flir_bytes",
    "write_fff",
    "write_flir_jpeg",
]
