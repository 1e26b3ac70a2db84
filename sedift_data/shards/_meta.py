"""Coercion of one meta row to the schema's column kinds (private to the shards package)."""

from __future__ import annotations

import datetime as dt
import math
import os
from collections.abc import Mapping
from typing import Any

from sedift_data.errors import ShardSchemaError
from sedift_data.shards._schema import META_COLUMNS, RESERVED_META_COLUMNS


def coerce_row(
    row: Mapping[str, Any], *, path: str | os.PathLike[str], index: int
) -> dict[str, Any]:
    """Check that ``row`` has every required column and coerce each to its kind.

    Strings: ``None`` becomes ``""``; floats: ``None`` becomes NaN; times: aware datetimes,
    ``pandas.Timestamp`` or ISO 8601 strings with a zone become UTC, ``None`` becomes NaT.
    Extra columns pass through unchanged (pandas infers their dtype).

    Raises:
        ShardSchemaError: A required column is missing, a reserved one is present, or a value
            cannot be coerced (a naive time, text in a float column).
    """
    missing = [name for name in META_COLUMNS if name not in row]
    if missing:
        raise ShardSchemaError(
            f"sample {index}: meta lacks required column(s) {', '.join(missing)}", path=path
        )
    reserved = [name for name in RESERVED_META_COLUMNS if name in row]
    if reserved:
        raise ShardSchemaError(
            f"sample {index}: meta column(s) {', '.join(reserved)} are reserved for the reader",
            path=path,
        )
    out = dict(row)
    for name, kind in META_COLUMNS.items():
        value = row[name]
        try:
            if kind == "str":
                out[name] = "" if value is None else str(value)
            elif kind == "float":
                out[name] = math.nan if value is None else float(value)
            else:
                out[name] = _to_utc(value)
        except (TypeError, ValueError) as err:
            raise ShardSchemaError(
                f"sample {index}: meta column {name!r} must be {kind}, got {value!r} ({err})",
                path=path,
            ) from None
    return out


def _to_utc(value: Any) -> Any:
    import pandas as pd

    if value is None:
        return pd.NaT
    if isinstance(value, str):
        value = pd.Timestamp(value)
    if isinstance(value, dt.datetime):  # pandas.Timestamp is a datetime too
        ts = pd.Timestamp(value)
        if ts is pd.NaT:
            return pd.NaT
        if ts.tzinfo is None:
            raise ValueError("a time without a zone is ambiguous; give UTC")
        return ts.tz_convert("UTC")
    if value is pd.NaT:
        return pd.NaT
    raise TypeError(f"expected an aware datetime, got {type(value).__name__}")


def frame_from_rows(rows: list[dict[str, Any]]) -> Any:
    """The meta DataFrame of coerced rows, with the schema's dtypes (required columns first)."""
    import pandas as pd

    df = pd.DataFrame(rows)
    extra = [c for c in df.columns if c not in META_COLUMNS]
    df = df[[*META_COLUMNS, *extra]]
    for name in extra:
        df[name] = _coerce_extra(df[name])
    for name, kind in META_COLUMNS.items():
        if kind == "str":
            df[name] = df[name].astype(str)
        elif kind == "float":
            df[name] = df[name].astype("float64")
        else:
            df[name] = pd.to_datetime(df[name], utc=True)
    return df


def _coerce_extra(column: Any) -> Any:
    """Make an extra column storable in a PyTables table: text with gaps becomes text ("" for
    a gap), numbers with gaps become float64 (NaN for a gap); other columns are left as they
    are (pandas refuses truly mixed ones, and the writer reports that)."""
    import numbers

    import pandas as pd

    if isinstance(column.dtype, pd.StringDtype):  # pandas >= 3 infers it for text
        return column.fillna("")
    if column.dtype != object:
        return column
    values = [v for v in column if v is not None and not (isinstance(v, float) and math.isnan(v))]
    if values and all(isinstance(v, str) for v in values):
        return column.map(lambda v: v if isinstance(v, str) else "").astype(str)
    if values and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in values):
        return pd.to_numeric(column, errors="coerce").astype("float64")
    if not values:
        return column.map(lambda v: "").astype(str)
    return column
