"""Dataclass <-> JSON-ready dict: the one helper behind every ``to_dict`` / ``from_dict``.

``to_jsonable(obj)`` writes every field of a dataclass instance, in field order, as JSON-ready
values: tuples and lists as lists, numpy arrays as (nested) lists, dates, times and paths as
strings, enums as their values, and a nested dataclass by its own ``to_dict`` (or by
``to_jsonable`` when it has none). Other values (numbers, strings, numpy scalars) are kept as
they are, as :func:`dataclasses.asdict` keeps them.

``from_mapping(cls, data)`` is its inverse, driven by the field annotations: lists become
``tuple[...]`` (fixed length or ``...``), ``list[...]``, ``dict[str, ...]`` or numpy arrays of
the annotated dtype (``npt.NDArray[np.float64]``), strings become ``Path``, ``date`` and
``datetime``, values become enum members, mappings become nested dataclasses (by their own
``from_dict`` when they have one), and ``X | None`` takes ``None``. Every value is checked
against its annotation (``Literal`` choices included; an ``int`` is a ``float``, a ``bool`` is
neither), and an unknown key, a missing required key or a wrongly typed value raises
:class:`~sedift_data.errors.MappingError` naming the class and the key. The class's own
``__post_init__`` then validates what the annotation cannot say.

A field's JSON form can be adjusted with ``dataclasses.field(metadata=field_options(...))``:

* ``key="size"``: the JSON key differs from the field name;
* ``skip=True``: the field is neither written nor read (caches, bulky arrays);
* ``required=True``: the key must be present in a mapping even though the constructor has a
  default for the field;
* ``nan_as_null=True``: non-finite floats (also inside lists and dicts) are written as
  ``null`` (strict JSON has no NaN) and a ``null`` in a ``float`` slot is read back as NaN;
* ``round_to=4``: floats (also inside lists and dicts) are written rounded to 4 decimals.

A class whose file format truly differs from its fields (a format tag, derived values in the
middle, keys it keeps for unknown fields) writes its own method and says why there.

>>> from dataclasses import dataclass, field
>>> @dataclass(frozen=True)
... class Box:
...     size_hw: tuple[int, int] = field(default=(2, 3), metadata=field_options(key="size"))
>>> to_jsonable(Box())
{'size': [2, 3]}
>>> from_mapping(Box, {"size": [4, 5]})
Box(size_hw=(4, 5))
>>> from_mapping(Box, {"size": [4, "5"]})
Traceback (most recent call last):
...
sedift_data.errors.MappingError: Box.size[1]: expected int, got str '5'
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import enum
import functools
import math
import numbers
import types
import typing
from collections.abc import Collection, Mapping
from pathlib import PurePath
from typing import Any, Literal, TypeVar

import numpy as np

from sedift_data.errors import MappingError

__all__ = ["FieldOptions", "MappingError", "field_options", "from_mapping", "to_jsonable"]

T = TypeVar("T")
_META_KEY = "sedift_data.serde"



class _Mismatch(Exception):
    """The value is not of the annotated type at this place (a ``X | Y`` tries the next);
    :func:`from_mapping` turns it into a :class:`MappingError`."""


@dataclasses.dataclass(frozen=True)
class FieldOptions:
    """How one field is written and read (see the module docstring)."""

    key: str | None = None
    skip: bool = False
    required: bool = False
    nan_as_null: bool = False
    round_to: int | None = None


_PLAIN = FieldOptions()


def field_options(
    *,
    key: str | None = None,
    skip: bool = False,
    required: bool = False,
    nan_as_null: bool = False,
    round_to: int | None = None,
) -> dict[str, FieldOptions]:
    """The ``metadata`` of a :func:`dataclasses.field` that adjusts its JSON form.

    Args:
        key: JSON key instead of the field name.
        skip: Neither write nor read the field (it needs a default to be read back).
        required: The key must be in a mapping even though the field has a default.
        nan_as_null: Write non-finite floats as ``null``; read ``null`` floats as NaN.
        round_to: Write floats rounded to this many decimals.
    """
    return {_META_KEY: FieldOptions(key=key, skip=skip, required=required,
                                    nan_as_null=nan_as_null, round_to=round_to)}


@functools.cache
def _fields(cls: type) -> tuple[tuple[dataclasses.Field[Any], FieldOptions, str], ...]:
    return tuple(
        (f, opt, opt.key or f.name)
        for f in dataclasses.fields(cls)
        for opt in [f.metadata.get(_META_KEY, _PLAIN)]
    )


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


# -- writing ------------------------------------------------------------------------------
def to_jsonable(obj: Any) -> dict[str, Any]:
    """Every field of the dataclass instance ``obj`` (but skipped ones) as JSON-ready values.

    Raises:
        TypeError: If ``obj`` is not a dataclass instance.
    """
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"to_jsonable needs a dataclass instance, got {type(obj).__name__}")
    return {
        key: _encode(getattr(obj, f.name), opt)
        for f, opt, key in _fields(type(obj))
        if not opt.skip
    }


def _encode(value: Any, opt: FieldOptions) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        to_dict = getattr(value, "to_dict", None)
        return to_dict() if callable(to_dict) else to_jsonable(value)
    if isinstance(value, Mapping):
        return {k: _encode(v, opt) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_encode(v, opt) for v in value]
    if isinstance(value, np.ndarray):
        return _encode(value.tolist(), opt)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, dt.date | dt.time):
        return value.isoformat()
    if isinstance(value, PurePath):
        return str(value)
    if isinstance(value, float | np.floating):
        if opt.nan_as_null:
            if not math.isfinite(value):
                return None
            value = float(value)
        if opt.round_to is not None:
            value = round(value, opt.round_to)
    return value


# -- reading ------------------------------------------------------------------------------
def from_mapping(cls: type[T], data: Mapping[str, Any], *, ignore: Collection[str] = ()) -> T:
    """Build the dataclass ``cls`` from a :func:`to_jsonable` dict (or any mapping).

    Keys of fields with ``init=False`` are accepted and dropped (they are derived).

    Args:
        cls: The dataclass.
        data: Its JSON form.
        ignore: Further keys to accept and drop (a format tag, values derived for readers).

    Raises:
        MappingError: An unknown key, a missing required key, or a value that does not fit
            the field's annotation (the message names the class and the key).
        ValueError: If ``cls`` itself rejects a value (its ``__post_init__``).
        TypeError: If ``cls`` is not a dataclass.
    """
    if not (dataclasses.is_dataclass(cls) and isinstance(cls, type)):
        raise TypeError(f"from_mapping needs a dataclass, got {cls!r}")
    name = cls.__name__
    if not isinstance(data, Mapping):
        raise MappingError(f"{name}: expected a mapping (JSON object), got {_show(data)}")
    fields = {key: (f, opt) for f, opt, key in _fields(cls) if not opt.skip}
    dropped = {key for key, (f, _) in fields.items() if not f.init} | set(ignore)
    unknown = sorted((k for k in data if k not in fields and k not in dropped), key=str)
    if unknown:
        raise MappingError(f"unknown {name} fields: {unknown}")
    missing = [
        key for key, (f, opt) in fields.items()
        if f.init and key not in data and (opt.required or (
            f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING))
    ]
    if missing:
        raise MappingError(f"{name} lacks required fields {missing}")
    hints = _hints(cls)
    try:
        values = {
            f.name: _decode(data[key], hints.get(f.name, Any), opt, f"{name}.{key}")
            for key, (f, opt) in fields.items()
            if f.init and key in data
        }
    except _Mismatch as err:
        raise MappingError(str(err)) from None
    return cls(**values)


def _show(value: Any) -> str:
    text = repr(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def _mismatch(where: str, expected: str, value: Any) -> _Mismatch:
    return _Mismatch(f"{where}: expected {expected}, got {_show(value)}")


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _decode(value: Any, hint: Any, opt: FieldOptions, where: str) -> Any:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any or hint is object or isinstance(hint, TypeVar):
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        for arg in args:
            if arg is not type(None):
                try:
                    return _decode(value, arg, opt, where)
                except _Mismatch:
                    continue
        raise _mismatch(where, " | ".join(_name(a) for a in args), value)
    if origin is Literal:
        if not any(value == a and type(value) is type(a) for a in args):
            raise _mismatch(where, f"one of {list(args)}", value)
        return value
    if hint is type(None):
        if value is not None:
            raise _mismatch(where, "null", value)
        return None
    if hint is bool:
        if not isinstance(value, bool | np.bool_):
            raise _mismatch(where, "bool", value)
        return value
    if hint is int:
        if not (_is_number(value) and isinstance(value, numbers.Integral)):
            raise _mismatch(where, "int", value)
        return value
    if hint is float:
        if value is None and opt.nan_as_null:
            return math.nan
        if not _is_number(value):
            raise _mismatch(where, "float", value)
        return value
    if hint is str:
        if not isinstance(value, str):
            raise _mismatch(where, "str", value)
        return value
    if origin is tuple or hint is tuple:
        if not isinstance(value, list | tuple):
            raise _mismatch(where, _name(hint), value)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif not args:
            return tuple(value)
        elif len(value) != len(args):
            raise _mismatch(where, f"{len(args)} values", value)
        return tuple(_decode(v, a, opt, f"{where}[{i}]") for i, (v, a) in
                     enumerate(zip(value, args, strict=True)))
    if origin is list or hint is list:
        if not isinstance(value, list | tuple):
            raise _mismatch(where, _name(hint), value)
        item = args[0] if args else Any
        return [_decode(v, item, opt, f"{where}[{i}]") for i, v in enumerate(value)]
    if origin in (dict, Mapping) or hint in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise _mismatch(where, "a mapping", value)
        item = args[1] if len(args) == 2 else Any
        return {k: _decode(v, item, opt, f"{where}[{k!r}]") for k, v in value.items()}
    if origin is np.ndarray or hint is np.ndarray:
        return _decode_array(value, args, where)
    if not isinstance(hint, type):
        return value  # an annotation this helper does not interpret (Callable, ...)
    if dataclasses.is_dataclass(hint):
        return _decode_dataclass(value, hint, where)
    if isinstance(value, hint):
        return value
    if issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            raise _mismatch(where, f"one of {[m.value for m in hint]}", value) from None
    if issubclass(hint, PurePath | dt.date | dt.time) and isinstance(value, str):
        try:
            return hint(value) if issubclass(hint, PurePath) else hint.fromisoformat(value)
        except ValueError:
            raise _mismatch(where, f"an ISO {hint.__name__}", value) from None
    if issubclass(hint, PurePath | dt.date | dt.time | numbers.Number | str | bytes):
        raise _mismatch(where, hint.__name__, value)
    return value  # another class: left to the dataclass's own validation


def _decode_array(value: Any, args: tuple[Any, ...], where: str) -> np.ndarray[Any, Any]:
    dtype = None
    if len(args) == 2:
        scalar = typing.get_args(args[1])
        if scalar and isinstance(scalar[0], type) and issubclass(scalar[0], np.generic):
            dtype = np.dtype(scalar[0])
    if not isinstance(value, list | tuple | np.ndarray):
        raise _mismatch(where, "an array (list)", value)
    try:
        return np.asarray(value, dtype=dtype)
    except (TypeError, ValueError):
        raise _mismatch(where, f"a rectangular {dtype or ''} array".replace("  ", " "),
                        value) from None


def _decode_dataclass(value: Any, hint: type, where: str) -> Any:
    if isinstance(value, hint):
        return value
    if not isinstance(value, Mapping):
        raise _mismatch(where, f"a {hint.__name__} mapping", value)
    from_dict = getattr(hint, "from_dict", None)
    try:
        return from_dict(value) if callable(from_dict) else from_mapping(hint, value)
    except (TypeError, ValueError) as err:
        raise MappingError(f"{where}: {err}") from err


def _name(hint: Any) -> str:
    if hint is type(None):
        return "null"
    return hint.__name__ if isinstance(hint, type) and not typing.get_args(hint) else str(hint)
