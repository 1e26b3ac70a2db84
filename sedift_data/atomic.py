"""Atomic file publishing: write beside the target, then ``os.replace``.

Every file sedift publishes (rig files, FLIR files, reports, manifests, checkpoints, plots)
goes through here, so a crash never leaves a half-written file under its final name, and a
published file gets the permissions a plain ``open()`` would give it (``tempfile.mkstemp``
alone creates 0600 files, which breaks shared datasets). HDF5 shards use their own
``name.h5.tmp`` convention (see ``sedift_data.shards``) so that ``verify`` can spot leftovers.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_text", "file_mode"]

_MODE: dict[str, int] = {}


def file_mode() -> int:
    """The mode a plain ``open()`` gives a new file: ``0o666`` less the process umask."""
    mode = _MODE.get("mode")
    if mode is None:
        umask = os.umask(0o022)
        os.umask(umask)
        mode = _MODE["mode"] = 0o666 & ~umask
    return mode


@contextlib.contextmanager
def atomic_path(
    path: str | os.PathLike[str], *, suffix: str = ".tmp", fsync: bool = False
) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; publish it under ``path`` when the block succeeds.

    Args:
        path: The final file name. Its folder is created when missing.
        suffix: Suffix of the temporary name; writers that pick the format from the extension
            (``cv2.imwrite``, ``savefig``) need the real one, e.g. ``".png"``.
        fsync: Flush the file to disk before the rename (for files a resumed job relies on).

    Yields:
        The temporary path (an empty file exists there) to write to.

    On an exception the temporary file is removed and the exception propagates; ``path`` is
    left as it was.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=suffix, dir=final.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        if fsync:
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        os.chmod(tmp, file_mode())
        os.replace(tmp, final)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, fsync: bool = False) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path, fsync=fsync) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(
    path: str | os.PathLike[str], text: str, *, encoding: str = "utf-8", fsync: bool = False
) -> Path:
    """Write ``text`` to ``path`` atomically (no newline translation); returns the path."""
    return atomic_write_bytes(path, text.encode(encoding), fsync=fsync)
