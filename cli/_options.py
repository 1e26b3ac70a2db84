"""Click options that several commands share: one definition, one help text each.

Each is a decorator (``@DEVICE``); ``options(a, b, ...)`` applies several in the order given.
"""

from __future__ import annotations

import pathlib
from collections.abc import Callable
from typing import Any, TypeVar

import click

from sedift_cli._types import NumberTuple

__all__ = [
    "DEFAULT_POSITION",
    "DEFAULT_TZ",
    "DEVICE",
    "NO_PROGRESS",
    "WEATHER_STORE",
    "no_progress_option",
    "options",
]

F = TypeVar("F", bound=Callable[..., Any])

#: ``--default-position LAT,LON`` -> ``(lat, lon)`` or None.
DEFAULT_POSITION = click.option(
    "--default-position",
    type=NumberTuple(2, metavar="LAT,LON"),
    default=None,
    help="Position (signed degrees) for captures without GPS (otherwise they are left out "
    "with the reason no-position).",
)

#: ``--default-tz ZONE`` -> an IANA zone name or None (the project default: no guess).
DEFAULT_TZ = click.option(
    "--default-tz",
    default=None,
    metavar="ZONE",
    help="IANA zone for local capture times when the position gives none (e.g. Europe/Berlin); "
    "without it such captures are left out with the reason no-time-zone.",
)

#: ``--store PATH``: the weather store (SQLite), or None for the library's default.
WEATHER_STORE = click.option(
    "--store",
    type=click.Path(dir_okay=False, path_type=pathlib.Path),
    envvar="SEDIFT_WEATHER_STORE",
    default=None,
    help="The SQLite weather store (cache and offline source). Default: "
    "$SEDIFT_WEATHER_STORE or <user cache dir>/sedift/weather.sqlite.",
)

#: ``--device``: a torch device name.
DEVICE = click.option(
    "--device",
    default="auto",
    show_default=True,
    help="Torch device: auto (CUDA if available), cpu, cuda or cuda:N.",
)

def _progress_value(ctx: click.Context, param: click.Parameter, off: bool) -> bool | None:
    """The flag -> the library's ``progress``: False (never), else None (on a terminal only)."""
    return False if off else None


def no_progress_option(*names: str, help: str = "") -> Callable[[F], F]:
    """``--no-progress`` (and any alias in ``names``) -> the parameter ``progress``.

    The command gets ``progress: bool | None``, False with the flag and None without it, which
    it hands to the library as is: bars only when stderr is a terminal (see
    :mod:`sedift_data.progress`), none with the flag.
    """
    text = help or "No progress bars (they are drawn only when stderr is a terminal anyway)."
    return click.option(
        "--no-progress", *names, "progress", is_flag=True, callback=_progress_value, help=text
    )


#: ``--no-progress`` -> ``progress`` (False, or None: bars only when stderr is a terminal).
NO_PROGRESS = no_progress_option()


def options(*decorators: Callable[[F], F]) -> Callable[[F], F]:
    """Apply several option decorators; they appear in ``--help`` in the order given."""

    def apply(func: F) -> F:
        for decorator in reversed(decorators):
            func = decorator(func)
        return func

    return apply
