"""Recording every output of every component: streamed CSV, MATLAB .mat, and an in-memory Result.

The `Recorder` copies the flat output buffers into a block of rows (one numpy copy per type and
step) and hands full blocks to its sinks, so results reach the disk as the run goes and a run
that fails keeps every step up to the failure. Observers only read.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Protocol

import numpy as np

if sys.platform == "linux":  # the only system whose pipes can be resized (fcntl.F_SETPIPE_SZ)
    import fcntl

from vtol_cosim.errors import OutputError
from vtol_cosim.master.process_guard import OwnProcess
from vtol_cosim.master.routing import ReadWhole, SignalBuffers
from vtol_cosim.outputs import csv_writer
from vtol_cosim.outputs.files import create_exclusive
from vtol_cosim.plan.resolve import SIGNAL_TYPES, Plan

BLOCK_ROWS = 1024


@dataclass(frozen=True)
class Result:
    """Recorded outputs: `time` [s] and one column per `Component.variable`."""

    time: np.ndarray
    columns: tuple[str, ...]
    values: np.ndarray

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        try:
            return self.values[:, self.columns.index(name)]
        except ValueError:
            raise KeyError(name) from None

    def get(self, name: str) -> np.ndarray | None:
        """The column, or None if the result has none of that name."""
        try:
            return self[name]
        except KeyError:
            return None

    def __contains__(self, name: str) -> bool:
        return name == "time" or name in self.columns

    def to_pandas(self):
        """A DataFrame indexed by `time`, one column per `Component.variable`."""
        import pandas as pd

        return pd.DataFrame(self.values, index=pd.Index(self.time, name="time"), columns=list(self.columns))


class Sink(Protocol):
    """Where blocks of rows go (column 0 is time)."""

    def open(self, columns: tuple[str, ...]) -> None: ...

    def write(self, rows: np.ndarray) -> None: ...

    def close(self) -> None: ...


_PIPE_BYTES = 1 << 20  # room for two blocks: a writer still starting never stalls the run
_WRITER_WAIT = 60.0  # s, for the writer to finish its last blocks at close


class CsvSink:
    """`results.csv`: header `time,Component.variable,...`, values as shortest round-trip decimals.

    Values are formatted by Arrow's CSV writer (csv_writer.py): about 5 us a row, against 21 us
    for Python's `repr` (integral values are written without `.0`, as `0` or `1`). It takes the
    GIL while it works, so a thread would stall the run; instead full blocks go through a pipe to
    csv_writer.py run as a process on another core, started with the first full block. A run
    shorter than one block writes its rows here at `close`. `close` waits until every row is on
    disk. The file is created anew (files.create_exclusive) and written through its descriptor
    only; a write that fails (a full disk) is cut back to the last complete row and raises
    `OutputError`, the same message from either path.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(os.path.abspath(path))
        self._width = 0
        self._rows = 0
        self._fd: int | None = None
        self._text: csv_writer.BlockText | None = None
        self._writer: _WriterProcess | None = None

    def open(self, columns: tuple[str, ...]) -> None:
        self._fd = fd = create_exclusive(self.path)
        self._width = len(columns) + 1
        self._append(fd, csv_writer.header(columns).encode("utf-8"), 0)

    def write(self, rows: np.ndarray) -> None:
        fd = self._fd
        if fd is None:  # it failed (and said so): the rows of a run that goes on are not written
            return
        data = np.ascontiguousarray(rows.T, dtype="<f8")  # column-major; a copy, the block is reused
        if self._writer is None and len(rows) < BLOCK_ROWS:
            self._write_here(fd, data)
            return
        if self._writer is None:
            self._writer = self._start_writer(fd)
        try:
            self._writer.stdin.write(len(rows).to_bytes(8, "little"))
            self._writer.stdin.write(data.data)
        except BrokenPipeError:
            self._fail(self._writer)
        self._rows += len(rows)

    def _write_here(self, fd: int, columns: np.ndarray) -> None:
        if self._text is None:  # made when first needed: a run whose writer process formats needs no pyarrow
            self._text = csv_writer.BlockText(self._width)
        self._append(fd, self._text(columns, columns.shape[1]), columns.shape[1])

    def _append(self, fd: int, data, rows: int) -> None:
        """`data` appended whole (see csv_writer.append_whole), else an OutputError."""
        try:
            csv_writer.append_whole(fd, data)
        except OSError as error:
            self._close_file()
            raise OutputError(self.path, csv_writer.write_failure(error, self._rows)) from None
        self._rows += rows

    def _close_file(self) -> None:
        fd, self._fd = self._fd, None
        if fd is not None:
            os.close(fd)

    def _start_writer(self, fd: int) -> _WriterProcess:
        process = subprocess.Popen(
            [sys.executable, csv_writer.__file__, str(fd), str(self._width), str(self._rows)],
            stdin=subprocess.PIPE,
            stderr=subprocess.PIPE,
            start_new_session=True,
            pass_fds=(fd,),
        )
        if process.stdin is None or process.stderr is None:  # Popen opens both (PIPE)
            raise OutputError(self.path, "the CSV writer process has no pipes")
        writer = _WriterProcess(process, process.stdin, process.stderr)
        if sys.platform == "linux":
            try:
                fcntl.fcntl(writer.stdin.fileno(), fcntl.F_SETPIPE_SZ, _PIPE_BYTES)
            except OSError:
                pass  # a smaller pipe only means the run may wait for the writer now and then
        return writer

    def _fail(self, writer: _WriterProcess) -> None:
        self._writer = None
        try:
            writer.stdin.close()
        except BrokenPipeError:
            pass
        message = writer.stderr.read().decode("utf-8", "replace").strip().splitlines()
        writer.process.wait()
        self._close_file()
        raise OutputError(
            self.path,
            f"the CSV writer failed: {message[-1] if message else f'exit {writer.process.returncode}'}",
        )

    def close(self) -> None:
        writer = self._writer
        if writer is None:
            self._close_file()
            return
        try:
            writer.stdin.write(csv_writer.END)
            writer.stdin.close()
            status = writer.process.wait(timeout=_WRITER_WAIT)
        except BrokenPipeError:
            status = -1
        except subprocess.TimeoutExpired:
            writer.process.kill()
            status = -1
        if status != 0:
            self._fail(writer)
        writer.stderr.close()
        self._writer = None
        self._close_file()


@dataclass(frozen=True)
class _WriterProcess:
    """csv_writer.py run as a process, with the pipes Popen opened to it."""

    process: subprocess.Popen[bytes]
    stdin: IO[bytes]
    stderr: IO[bytes]


class MemorySink:
    """Keeps every block; `result()` joins them."""

    def __init__(self) -> None:
        self._blocks: list[np.ndarray] = []
        self._columns: tuple[str, ...] = ()

    def open(self, columns: tuple[str, ...]) -> None:
        self._columns = columns
        self._blocks = []

    def write(self, rows: np.ndarray) -> None:
        self._blocks.append(rows.copy())

    def close(self) -> None:
        pass

    def rows(self) -> np.ndarray:
        """Every row so far, column 0 the time."""
        return np.vstack(self._blocks) if self._blocks else np.zeros((0, len(self._columns) + 1))

    def result(self) -> Result:
        if not self._blocks:
            return Result(np.zeros(0), self._columns, np.zeros((0, len(self._columns))))
        time = np.concatenate([block[:, 0] for block in self._blocks])
        return Result(time, self._columns, np.concatenate([block[:, 1:] for block in self._blocks]))


def _recorded_slots(plan: Plan, columns: tuple[str, ...] | None) -> dict[str, np.ndarray]:
    """Per type, the plan's output slots of `columns` (None: all), in the plan's order."""
    wanted = None if columns is None else set(columns)
    slots, first = {}, 0
    for t in SIGNAL_TYPES:
        names = plan.columns[first : first + plan.output_offsets[t][-1]]
        first += len(names)
        slots[t] = np.array([i for i, n in enumerate(names) if wanted is None or n in wanted], np.intp)
    return slots


def outputs_read(plan: Plan, columns: tuple[str, ...] | None, recording: bool) -> tuple[ReadWhole, ...]:
    """Per component: the types of which recording `columns` (None: all) needs every output of it
    after each step, not only the connected ones that every step reads anyway."""
    unconnected: set[tuple[int, str]] = set()
    if recording:
        for t, slots in _recorded_slots(plan, columns).items():
            connected = {int(s) for routes in plan.routes for s in routes[t].source}
            owner = np.searchsorted(plan.output_offsets[t], slots, side="right") - 1
            unconnected.update((int(k), t) for s, k in zip(slots, owner) if int(s) not in connected)
    return tuple(tuple(t for t in SIGNAL_TYPES if (k, t) in unconnected) for k in range(len(plan.components)))


class Recorder:
    """Samples the output buffers at each communication point into blocks for its sinks.

    A sample is one row copy per type into that type's block (a gather where the buffers hold
    connected outputs first, see routing.py) and the time into a time block; full blocks are joined
    into rows (column 0 the time) for the sinks, the columns recorded in another unit than their
    FMU's (vc:ContractNames) converted there. Without sinks there is nothing to do. A lock makes each
    sample whole against a `close` from another thread.

    `columns`: record only these of the plan's columns (those the system has, in the plan's order;
    None: every output). `reads_all[k]`: the types of which component k must give every output
    after each step, not only its connected ones (which every step reads anyway): those of which
    one recorded output is not connected (a campaign flight records only what its summary reads,
    summary.py: of the Plant's outputs only its Booleans then, for `on_ground`).
    """

    def __init__(
        self, plan: Plan, buffers: SignalBuffers, sinks: list[Sink], columns: tuple[str, ...] | None = None
    ) -> None:
        wanted = None if columns is None else set(columns)
        self.columns = tuple(n for n in plan.columns if wanted is None or n in wanted)
        index = {name: 1 + k for k, name in enumerate(self.columns)}
        self._maps = [
            (index[plan.columns[k]], affine.factor, affine.offset)
            for k, affine in plan.column_maps
            if plan.columns[k] in index
        ]
        self._times = np.zeros(BLOCK_ROWS)
        self._copies = []
        for t, slots in _recorded_slots(plan, columns).items():
            source, position = buffers.outputs[t], buffers.output_position[t]
            if len(slots):
                gather = position[slots]
                in_order = bool(np.array_equal(gather, np.arange(len(source))))
                block = np.zeros((BLOCK_ROWS, len(slots)), source.dtype)
                self._copies.append((block, source, None if in_order else gather))
        self._rows = np.zeros((BLOCK_ROWS, 1 + len(self.columns)))
        self._row = 0
        self._sinks = sinks
        self.active = bool(sinks)
        self.reads_all = outputs_read(plan, columns, self.active)
        self._last_time: float | None = None  # of the last row sampled
        # rows a compiled loop has written while it runs (compiled_loop.py), before `commit` takes
        # them: an emergency close from another thread (an interrupt the run cannot reach, an FMU
        # ending the process) keeps them too
        self.written = np.zeros(1, np.intp)
        self._lock = threading.Lock()
        self._closed = False
        self._process = OwnProcess()  # a copy of the flight an FMU forked ends here (process_guard.py)

    def open(self) -> None:
        for sink in self._sinks:
            sink.open(self.columns)

    def sample(self, time: float) -> None:
        self._process.guard()
        with self._lock:
            if self._closed:
                return
            row = self._row
            self._times[row] = time
            for block, source, gather in self._copies:
                block[row] = source if gather is None else source[gather]
            self._row = row + 1
            self._last_time = time
            if self._row == BLOCK_ROWS:
                self.flush()

    @property
    def last_time(self) -> float | None:
        """The time of the last row recorded (sampled, or written by a compiled loop), if any."""
        written = int(self.written[0])
        return float(self._times[written - 1]) if written > self._row else self._last_time

    # -- rows a compiled loop writes (master/compiled_loop.py) ----------------------------------
    @property
    def blocks(self) -> tuple[np.ndarray, list[tuple[np.ndarray, np.ndarray, np.ndarray | None]]]:
        """The time block and each type's (block, source buffer, gather or None): where `sample`
        copies a row, for a compiled loop to write rows itself."""
        return self._times, self._copies

    @property
    def free_rows(self) -> int:
        """Rows left in the current blocks before they are handed to the sinks."""
        return BLOCK_ROWS - self._row

    def commit(self, first_row: int, count: int) -> None:
        """Take the `count` rows a compiled loop wrote from `first_row` on (as `sample` would have,
        one by one), handing full blocks to the sinks; nothing once closed."""
        self._process.guard()
        with self._lock:
            if self._closed or count == 0 or self._row != first_row:  # closed meanwhile (a watchdog's close)
                return
            self._row = first_row + count
            self.written[0] = 0
            self._last_time = float(self._times[self._row - 1])
            if self._row == BLOCK_ROWS:
                self.flush()

    def replay(self, rows: np.ndarray) -> None:
        """Hand rows recorded earlier (a checkpoint's, column 0 the time) to the sinks, after those
        sampled so far."""
        with self._lock:
            self.flush()
            if len(rows):
                for sink in self._sinks:
                    sink.write(rows)
                self._last_time = float(rows[-1, 0])

    def flush(self) -> None:
        count = self._row
        if count:
            rows = self._rows[:count]
            rows[:, 0] = self._times[:count]
            start = 1
            for block, _, _ in self._copies:
                rows[:, start : start + block.shape[1]] = block[:count]
                start += block.shape[1]
            for column, factor, offset in self._maps:
                rows[:, column] = factor * rows[:, column] + offset
            self._row = 0  # first: a sink that fails must not have the block handed to the others again
            for sink in self._sinks:
                sink.write(rows)

    def close(self) -> None:
        """Hand the last rows to the sinks and close them; once only, from whichever thread comes first
        (the run's end, or the watchdog of cli_interrupts.py when an FMU's step does not return)."""
        with self._lock:
            if self._closed:
                return
            self._process.guard()
            self._closed = True
            written = int(self.written[0])
            if written > self._row:  # a compiled loop's rows, closed from another thread while it runs
                self._row, self._last_time = written, float(self._times[written - 1])
            self.flush()
            for sink in self._sinks:
                sink.close()
