"""columns.py builds the tables of runs.parquet from their buffers: the same tables, and the same
parquet bytes, as pyarrow's own `Table.from_pylist` (the independent reference), without pandas."""

from __future__ import annotations

import io
import json
import math
import subprocess
import sys

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from vtol_cosim.campaign import columns

SCHEMA = pa.schema(
    [
        pa.field("run_id", pa.string(), metadata={"unit": "", "description": "identity"}),
        pa.field("seed", pa.int64(), metadata={"unit": "", "description": "seed"}),
        pa.field("excursion", pa.float64(), metadata={"unit": "m", "description": "excursion"}),
        pa.field("recovered", pa.bool_(), metadata={"unit": "", "description": "recovered"}),
    ]
)
VALUES = {
    "run_id": st.none() | st.text(),
    "seed": st.none() | st.integers(-(2**63), 2**63 - 1),
    "excursion": st.none() | st.floats(allow_nan=False) | st.just(math.nan),
    "recovered": st.none() | st.booleans(),
}
ROWS = st.lists(st.fixed_dictionaries({}, optional=VALUES), max_size=40)


def _marked(rows: list[dict]) -> list[dict]:
    """NaN as a word, so that equal rows compare equal (NaN is a value here, not a null)."""
    return [{k: "NaN" if isinstance(v, float) and math.isnan(v) else v for k, v in r.items()} for r in rows]


def _parquet(table: pa.Table) -> bytes:
    stream = io.BytesIO()
    pq.write_table(table, stream)
    return stream.getvalue()


@settings(max_examples=300, deadline=None)
@given(ROWS)
def test_a_table_is_pyarrows_own_and_writes_the_same_bytes(rows):
    ours, reference = columns.table(rows, SCHEMA), pa.Table.from_pylist(rows, schema=SCHEMA)
    assert ours.schema == reference.schema and ours.schema.metadata == reference.schema.metadata
    assert [f.metadata for f in ours.schema] == [f.metadata for f in reference.schema]
    assert _marked(ours.to_pylist()) == _marked(reference.to_pylist())
    assert [c.null_count for c in ours.columns] == [c.null_count for c in reference.columns]
    assert _parquet(ours) == _parquet(reference)


def test_an_empty_table_has_the_schema_and_no_rows():
    empty = columns.table([], SCHEMA)
    assert empty.num_rows == 0 and empty.equals(SCHEMA.empty_table())


@pytest.mark.parametrize(
    ("values", "kind"),
    [
        (["1.5"], pa.float64()),
        ([b"7"], pa.int64()),
        ([True], pa.int64()),
        ([math.nan], pa.int64()),
        ([1], pa.bool_()),
        (["yes"], pa.bool_()),
        ([1.5], pa.string()),
    ],
)
def test_what_pyarrow_would_refuse_is_refused(values, kind):
    with pytest.raises((TypeError, pa.ArrowException)):
        pa.array(values, kind)  # the reference refuses it too
    with pytest.raises((TypeError, ValueError)):
        columns.array(values, kind)


def test_a_type_runs_parquet_does_not_hold_is_refused():
    with pytest.raises(TypeError, match="no column of type timestamp"):
        columns.array([1], pa.timestamp("s"))


def test_a_campaign_store_writes_reads_and_filters_without_pandas(tmp_path):
    """The store of a new folder and of one resumed: pyarrow's conversion (and pq.read_table)
    would import pandas; columns.py and ParquetFile do not."""
    code = (
        "import json, sys\n"
        "from pathlib import Path\n"
        "import pyarrow as pa\n"
        "from vtol_cosim.campaign.store import RunStore\n"
        "schema = pa.schema([('run_id', pa.string()), ('status', pa.string()), ('x', pa.float64())])\n"
        f"folder = Path({str(tmp_path)!r})\n"
        "first = RunStore(folder, schema)\n"
        "first.add({'run_id': 'a', 'status': 'ok', 'x': 1.0})\n"
        "first.add({'run_id': 'b', 'status': 'crashed', 'x': None})\n"
        "first.compact(['run_id'])\n"
        "first.add({'run_id': 'c', 'status': 'ok', 'x': 3.0})\n"
        "again = RunStore(folder, schema)\n"
        "print(json.dumps([sorted(again.done()), again.table().to_pylist(), 'pandas' in sys.modules]))\n"
    )
    done, rows, pandas = json.loads(subprocess.run([sys.executable, "-c", code], capture_output=True,
                                                   text=True, check=True).stdout)  # fmt: skip
    assert done == ["a", "c"]
    assert rows == [
        {"run_id": "a", "status": "ok", "x": 1.0},
        {"run_id": "b", "status": "crashed", "x": None},
        {"run_id": "c", "status": "ok", "x": 3.0},
    ]
    assert pandas is False
