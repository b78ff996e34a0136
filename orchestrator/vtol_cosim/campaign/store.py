"""runs.parquet, kept as flights finish: a campaign killed at any instant loses only the flights
that were still in the air.

Each finished flight is written at once to its own part file `DIR/runs.parts/<run_id>.parquet`,
under a temporary name of its own then renamed (outfiles.atomic_file: a link planted in the
folder is never followed), so a part is whole or absent (about 1.3 ms; no fsync: a kill
of the process loses nothing, a power cut may lose the last parts, which then fly again).
`compact()` writes every row into a new runs.parquet (temporary name, fsync, rename) and deletes
the parts it holds; it runs every minute or so while the campaign goes and at its end, also when
it is interrupted. The store keeps its rows in memory, so a merge writes, never re-reads. On
opening, parts left by a killed command are read back (unreadable ones are dropped: their flights
fly again); a part wins over a row of runs.parquet with the same run id (it is newer: a crashed
flight flown again), so a kill between the rename and the deletion loses nothing. One campaign
command at a time per folder (folder.py holds its lock).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from vtol_cosim.campaign import columns
from vtol_cosim.campaign.outcome import FLY_AGAIN
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.outputs.files import atomic_file

RUNS_FILE = "runs.parquet"
PARTS_DIR = "runs.parts"


def _write(table: pa.Table, path: Path, durable: bool) -> None:
    with atomic_file(path, durable) as stream:
        pq.write_table(table, stream)


def _read_file(path: Path) -> pa.Table:
    with pq.ParquetFile(path) as file:
        return file.read()


def _without(table: pa.Table, run_ids: list[str]) -> pa.Table:
    if not run_ids or not len(table):
        return table
    dropped = columns.array(run_ids, pa.string())
    return table.filter(pc.invert(pc.is_in(table["run_id"], value_set=dropped)))


class RunStore:
    """The rows of every flight run into one folder, as a table with a fixed schema."""

    def __init__(self, out_dir: Path, schema: pa.Schema) -> None:
        """The folder's rows are read (and checked against `schema`) now if it holds any (`held`).
        Tables are made with columns.py and read with `pq.ParquetFile`: pyarrow's own conversion
        and `pq.read_table` would import pandas, which a campaign command never needs."""
        self.path = out_dir / RUNS_FILE
        self.parts = out_dir / PARTS_DIR
        self.schema = schema
        self.held = self.path.exists() or (self.parts.is_dir() and any(self.parts.glob("*.parquet")))
        self._merged_parts: list[Path] = []
        self._new: list[dict[str, Any]] = []
        self._rows = self._load()

    def _load(self) -> pa.Table:
        """runs.parquet and the parts left by a command that did not finish (the newest row of a run)."""
        schema = self.schema
        if not self.held:
            return columns.table([], schema)
        rows = self._read(self.path) if self.path.exists() else columns.table([], schema)
        leftovers = []
        for part in sorted(self.parts.glob("*.parquet")) if self.parts.is_dir() else []:
            self._merged_parts.append(part)
            try:
                leftovers.append(_read_file(part))
            except (OSError, pa.ArrowException):
                continue
            self._check_schema(leftovers[-1].schema, part)
        if leftovers:
            parts = pa.concat_tables([t.cast(schema) for t in leftovers])
            rows = pa.concat_tables([_without(rows, parts["run_id"].to_pylist()), parts])
        return rows

    def _read(self, path: Path) -> pa.Table:
        table = _read_file(path)
        self._check_schema(table.schema, path)
        return table.cast(self.schema)

    def _check_schema(self, found: pa.Schema, where: Path) -> None:
        if found.remove_metadata() != self.schema.remove_metadata():
            expected = {f.name: f.type for f in self.schema}
            seen = {f.name: f.type for f in found}
            differ = sorted({n for n, _ in set(expected.items()) ^ set(seen.items())})
            raise ConfigurationError(
                f"holds another campaign (columns differ: {', '.join(differ[:4])}); use another --out",
                file=where,
            )

    def add(self, row: dict[str, Any]) -> None:
        """Persist one finished flight now."""
        self.parts.mkdir(parents=True, exist_ok=True)
        part = self.parts / f"{row['run_id']}.parquet"
        _write(columns.table([row], self.schema), part, durable=False)
        self._new.append(row)
        self._merged_parts.append(part)

    def table(self) -> pa.Table:
        """Every flight's row, the newest for each run id."""
        if not self._new:
            return self._rows
        new = columns.table(self._new, self.schema)
        return pa.concat_tables([_without(self._rows, new["run_id"].to_pylist()), new])

    def done(self) -> set[str]:
        """Run ids that need not fly again: every row except crashed and timed-out ones."""
        if not self.held and not self._new:
            return set()
        table = self.table()
        again = columns.array(FLY_AGAIN, pa.string())
        return set(table.filter(pc.invert(pc.is_in(table["status"], value_set=again)))["run_id"].to_pylist())

    def compact(self, sort_keys: list[str]) -> Path:
        """Write every row, sorted by `sort_keys`, into runs.parquet and delete the parts it holds."""
        table = self.table()
        if len(table):
            table = table.sort_by([(key, "ascending") for key in sort_keys])
        _write(table, self.path, durable=True)
        self._rows, self._new = table, []
        stale = sorted(self.parts.glob("*.partial")) if self.parts.is_dir() else []
        for part in self._merged_parts + stale:
            part.unlink(missing_ok=True)
        self._merged_parts = []
        if self.parts.is_dir() and not any(self.parts.iterdir()):
            self.parts.rmdir()
        return self.path
