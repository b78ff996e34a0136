"""Rows (dicts) into a pyarrow Table without pyarrow's Python-object conversion, which imports pandas.

pyarrow's `pa.array`, `Table.from_pylist` and even `Schema.empty_table` ask, the first time one of
them runs in a process, whether pandas is installed, and so import it: about 0.3-0.5 s of CPU, and
0.15 s more when the interpreter exits, in a campaign command that otherwise never needs pandas
(measured on this project's 2-CPU machine: a third of the command's own CPU, taken from the
flights it runs beside). The columns are built here from their buffers instead
(`pa.Array.from_buffers`: the values as numpy lays them out, the nulls as a validity bitmap) for
the four types runs.parquet holds; the table equals `Table.from_pylist`'s, value for value and
schema for schema (tests/campaign/test_columns.py). Reading (`pq.ParquetFile.read`), filtering,
sorting and concatenating tables do not import pandas; `pq.read_table` does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pyarrow as pa

_NUMBERS = {pa.float64(): np.float64, pa.int64(): np.int64}


def table(rows: Sequence[Mapping[str, Any]], schema: pa.Schema) -> pa.Table:
    """The rows as a table of `schema`: a missing key or None is a null, keys not in it are ignored."""
    columns = [array([row.get(f.name) for row in rows], f.type) for f in schema]
    return pa.Table.from_arrays(columns, schema=schema)


def array(values: Sequence[Any], kind: pa.DataType) -> pa.Array:
    """`values` (None: null) as an array of `kind`: float64, int64, bool or string."""
    count = len(values)
    valid = np.array([value is not None for value in values], dtype=bool)
    nulls = count - int(valid.sum())
    validity = None if nulls == 0 else pa.py_buffer(np.packbits(valid, bitorder="little"))
    if kind in _NUMBERS:
        refused = (str, bytes, bool, np.bool_) if kind == pa.int64() else (str, bytes)
        if any(isinstance(value, refused) for value in values):  # pyarrow refuses them too
            raise TypeError(f"text or a truth value in a column of type {kind}")
        numbers = np.array([0 if value is None else value for value in values], dtype=_NUMBERS[kind])
        return pa.Array.from_buffers(kind, count, [validity, pa.py_buffer(numbers)], nulls)
    if kind == pa.bool_():
        if not all(value is None or isinstance(value, (bool, np.bool_)) for value in values):
            raise TypeError("a value that is not a truth value in a bool column")
        bits = np.packbits(np.array([bool(value) for value in values], dtype=bool), bitorder="little")
        return pa.Array.from_buffers(kind, count, [validity, pa.py_buffer(bits)], nulls)
    if kind == pa.string():
        encoded = [b"" if value is None else _text(value).encode() for value in values]
        offsets = np.zeros(count + 1, dtype=np.int32)
        np.cumsum([len(text) for text in encoded], out=offsets[1:])
        buffers = [validity, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded))]
        return pa.Array.from_buffers(kind, count, buffers, nulls)
    raise TypeError(f"no column of type {kind} in runs.parquet")


def _text(value: Any) -> str:
    if not isinstance(value, str):
        raise TypeError(f"expected a str for a string column, got {type(value).__name__}: {value!r}")
    return value
