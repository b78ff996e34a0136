"""The rows of results.csv: a block's Arrow CSV text appended whole, by the run or by a writer process.

A block is its columns one after the other as little-endian doubles (column 0 the time). Its text
is formatted by Arrow's CSV writer (shortest round-trip decimals) and appended to the file's
descriptor whole: a block that cannot be written whole (a full disk, a file-size limit) is cut off
again, so the file always ends on a complete row. `CsvSink` (recorders.py) does this itself for a
run shorter than one block and otherwise hands the blocks to this module run as a process:

    python -m vtol_cosim.outputs.csv_writer FD WIDTH ROWS_WRITTEN

It reads blocks (the row count as 8 little-endian bytes, then the block) from stdin until a
count of 0 (the end: not EOF, which a process an FMU forked from the run would delay for as long
as it holds the pipe open) or EOF (the run died), and appends them to the file it inherits as
descriptor FD (so neither a link planted in the folder nor an FMU changing the working
directory can redirect it). It imports pyarrow and the standard library only, so it starts in
a fraction of a second; `CsvSink` runs it by its path, so that neither the working directory
nor the package's install need be on its sys.path. It ignores SIGINT (it stops at the end or
EOF, when the run closes the pipe or dies), so an interrupted run's file stays complete; a
block it cannot write (or receive whole) is its last line on stderr and exit status 1.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys


class BlockText:
    """Formats blocks of `width` columns as CSV rows.

    pyarrow is imported here rather than with the module (0.04 s of CPU): a run whose blocks the
    writer process formats never needs it in the run's own process."""

    def __init__(self, width: int) -> None:
        import pyarrow as pa
        import pyarrow.csv as pa_csv

        self.width = width
        self._pa, self._write_csv = pa, pa_csv.write_csv
        self._options = pa_csv.WriteOptions(include_header=False, quoting_style="none")
        self._schema = pa.schema([(str(k), pa.float64()) for k in range(width)])

    def __call__(self, block, rows: int):
        """The CSV text (a pyarrow Buffer) of `rows` rows; `block` is any buffer holding the columns
        one after the other."""
        pa = self._pa
        data, size = pa.py_buffer(block), 8 * rows
        columns = [
            pa.Array.from_buffers(pa.float64(), rows, [None, data.slice(size * k, size)])
            for k in range(self.width)
        ]
        text = pa.BufferOutputStream()
        self._write_csv(pa.Table.from_arrays(columns, schema=self._schema), text, write_options=self._options)
        return text.getvalue()


def append_whole(fd: int, data) -> None:
    """`data` appended to `fd` whole; if it cannot be, the file is cut back to where it was and the
    OSError raised (a descriptor that is no regular file cannot be cut: it is left as it is)."""
    view, good = memoryview(data), os.lseek(fd, 0, os.SEEK_END)
    try:
        while view:
            view = view[os.write(fd, view) :]
    except OSError:
        with contextlib.suppress(OSError):
            os.ftruncate(fd, good)
        raise


def write_failure(error: OSError, rows_kept: int) -> str:
    """What a failed `append_whole` says: the reason, without the file name, and the rows kept."""
    return f"cannot write: {error.strerror or error}; the {rows_kept} complete rows before it are kept"


def main(argv: list[str] | None = None) -> int:
    """The writer process (see the module docstring): exit status 0, or 1 after a failed write."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    fd, width, rows_written = (int(a) for a in (sys.argv[1:] if argv is None else argv))
    text, source = BlockText(width), sys.stdin.buffer
    while head := source.read(8):
        rows = int.from_bytes(head, "little")
        if rows == 0:
            return 0
        block = source.read(8 * rows * width)
        if len(block) < 8 * rows * width:  # the run died while sending it
            sys.stderr.write(f"the run ended inside a block; the {rows_written} rows before it are kept\n")
            return 1
        data = text(block, rows)
        try:
            append_whole(fd, data)
        except OSError as error:
            sys.stderr.write(write_failure(error, rows_written) + "\n")
            return 1
        rows_written += rows
    return 0


END = (0).to_bytes(8, "little")  # the count that ends the blocks (module docstring)


def header(columns: tuple[str, ...]) -> str:
    """The CSV header line `time,Component.variable,...`, each name quoted as RFC 4180 says when it
    holds a comma, a double quote or a line break (an FMI name may hold any of them)."""
    return ",".join(_quoted(name) for name in ("time", *columns)) + "\n"


def _quoted(name: str) -> str:
    if any(c in name for c in ',"\r\n'):
        return '"' + name.replace('"', '""') + '"'
    return name


if __name__ == "__main__":
    sys.exit(main())
