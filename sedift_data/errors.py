"""The errors sedift raises on purpose.

Every error a user can cause names the file (when there is one) and what is wrong, and also
inherits the builtin a caller would naturally catch (``ValueError`` for bad content,
``FileNotFoundError`` for a missing input, ``ConnectionError`` for an unreachable service), the
zarr/torchgeo pattern. The CLI turns any :class:`SediftError` into a one-line message.
"""

from __future__ import annotations

import os

__all__ = [
    "CalibrationError",
    "CaptureFormatError",
    "CaptureTimeError",
    "CheckpointError",
    "DatasetError",
    "FlirFormatError",
    "InputNotFoundError",
    "MappingError",
    "MissingDependencyError",
    "RigFileError",
    "SediftError",
    "ShardSchemaError",
    "SynthOutputError",
    "WeatherFileError",
    "WeatherGapError",
    "WeatherRateLimitError",
    "WeatherUnavailableError",
]


class SediftError(Exception):
    """Root of every error sedift raises on purpose.

    Args:
        message: What was expected, what arrived, and how to fix it.
        path: The file (or folder) the problem is in, if any; it prefixes the message.
    """

    def __init__(self, message: str, *, path: str | os.PathLike[str] | None = None) -> None:
        self.path = None if path is None else os.fspath(path)
        self.message = message
        super().__init__(f"{self.path}: {message}" if self.path is not None else message)

    def __reduce__(self) -> tuple[object, ...]:
        # Keep errors picklable across worker processes (keyword-only path).
        return (_rebuild, (type(self), self.message, self.path, self.__dict__))


def _rebuild(
    cls: type[SediftError], message: str, path: str | None, state: dict[str, object]
) -> SediftError:
    err = cls.__new__(cls)
    SediftError.__init__(err, message, path=path)
    err.__dict__.update(state)
    return err


class InputNotFoundError(SediftError, FileNotFoundError):
    """A file or folder the user named does not exist or holds nothing usable."""


class CaptureFormatError(SediftError, ValueError):
    """A capture (image file, paired layout, CSV) cannot be read or is inconsistent."""


class FlirFormatError(CaptureFormatError):
    """A FLIR radiometric JPEG/FFF file is malformed: missing segment, bad chunk, bad record."""


class RigFileError(SediftError, ValueError):
    """A rig file is missing, of an unknown schema, or inconsistent."""


class CalibrationError(SediftError, ValueError):
    """A calibration cannot be solved: no board, too few views, mismatched pairs."""


class ShardSchemaError(SediftError, ValueError):
    """A shard does not follow the schema the reader needs."""


class DatasetError(SediftError, ValueError):
    """A dataset folder is inconsistent with its manifest, or a build cannot proceed."""


class MappingError(SediftError, ValueError):
    """A JSON object does not fit its dataclass (:mod:`sedift_data.serde`): an unknown or missing
    key, or a value of the wrong type; the message names the class and the key."""


class WeatherUnavailableError(SediftError, ConnectionError):
    """Weather data cannot be obtained (service down, offline store lacks it)."""


class WeatherRateLimitError(WeatherUnavailableError):
    """The weather service refused more requests (HTTP 429); rerun later to resume."""


class WeatherGapError(SediftError, ValueError):
    """A capture's 72-hour history has a gap too long to interpolate, or at its edges."""


class CheckpointError(SediftError, ValueError):
    """A model checkpoint is missing, corrupt, or from an incompatible configuration."""


class WeatherFileError(SediftError, ValueError):
    """A weather file (CSV series, DWD product file or station list) is malformed."""


class SynthOutputError(SediftError, FileExistsError):
    """The synthetic-session output folder holds something other than an earlier session."""


class CaptureTimeError(SediftError, ValueError):
    """A capture's instant cannot be known: no time at all, or a local time without a zone.

    Attributes:
        reason: ``"no-time"`` or ``"no-time-zone"`` (the reject reasons of a dataset build).
    """

    def __init__(
        self, message: str, *, reason: str, path: str | os.PathLike[str] | None = None
    ) -> None:
        super().__init__(message, path=path)
        self.reason = reason


class MissingDependencyError(SediftError, ImportError):
    """An optional package that this input or option needs is not installed (the message
    names it and the extra to install)."""
