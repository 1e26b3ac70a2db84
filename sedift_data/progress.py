"""The one progress-bar rule of sedift: bars only where a person watches.

Every library function that can draw a progress bar takes the keyword ``progress: bool | None
= None`` and hands :func:`tqdm_disable` of it to tqdm as ``disable``:

* ``None`` (the default): draw only when stderr is a terminal (tqdm's ``disable=None``), so a
  run sent to a log file or a pipe gets no carriage-return redraws;
* ``True``: always draw (even into a file);
* ``False``: never draw.

The CLI's ``--no-progress`` passes False and otherwise None. A leaf module: it imports nothing
(tqdm itself is imported where a bar is drawn, so ``import sedift_data`` stays cheap).
"""

from __future__ import annotations

__all__ = ["tqdm_disable"]


def tqdm_disable(progress: bool | None) -> bool | None:
    """tqdm's ``disable`` argument for a ``progress`` argument (see the module docstring).

    >>> tqdm_disable(None), tqdm_disable(True), tqdm_disable(False)
    (None, False, True)

    Raises:
        TypeError: ``progress`` is not True, False or None.
    """
    if progress is None:
        return None
    if not isinstance(progress, bool):
        raise TypeError(f"progress must be True, False or None, got {progress!r}")
    return not progress
