"""The CSV writer process (outputs/csv_writer.py) on its own: the framing it reads and what it keeps."""

from __future__ import annotations

import os
import resource
import subprocess
import sys

import numpy as np


def _frame(rows: np.ndarray) -> bytes:
    """A block as the run sends it: the row count, then the columns one after the other."""
    return len(rows).to_bytes(8, "little") + np.ascontiguousarray(rows.T, dtype="<f8").tobytes()


def _writer(fd: int, width: int, rows_written: int) -> subprocess.Popen:
    command = [sys.executable, "-m", "vtol_cosim.outputs.csv_writer", str(fd), str(width), str(rows_written)]
    return subprocess.Popen(command, stdin=subprocess.PIPE, stderr=subprocess.PIPE, pass_fds=(fd,))


def test_the_writer_appends_every_block_it_is_sent(tmp_path):
    path = tmp_path / "results.csv"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    os.write(fd, b"time,A.x\n")
    writer = _writer(fd, 2, 0)
    _, err = writer.communicate(
        _frame(np.array([[0.0, 0.5], [0.1, -2.0]])) + _frame(np.array([[0.2, 1e300]]))
    )
    os.close(fd)
    assert writer.returncode == 0 and err == b""
    assert path.read_text() == "time,A.x\n0,0.5\n0.1,-2\n0.2,1e+300\n"


def test_a_block_cut_short_by_a_dying_run_is_not_written(tmp_path):
    """The run died while it sent its second block: the writer keeps the first, says so on one line."""
    path = tmp_path / "results.csv"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND)
    writer = _writer(fd, 2, 1024)
    half = _frame(np.array([[0.3, 4.0], [0.4, 5.0]]))[:20]
    _, err = writer.communicate(_frame(np.array([[0.0, 1.0], [0.1, 2.0], [0.2, 3.0]])) + half)
    os.close(fd)
    assert writer.returncode == 1
    assert err.decode() == "the run ended inside a block; the 1027 rows before it are kept\n"
    assert path.read_text() == "0,1\n0.1,2\n0.2,3\n"


def test_a_block_past_the_file_size_limit_is_cut_off_again(tmp_path):
    """RLIMIT_FSIZE of 40 bytes: the block's first write stops at the limit, the next fails (EFBIG);
    the writer cuts the file back to its last complete row and names the rows kept."""
    path = tmp_path / "results.csv"
    path.write_bytes(b"time,A.x\n0,1\n")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND)
    command = [sys.executable, "-m", "vtol_cosim.outputs.csv_writer", str(fd), "2", "1"]
    limit = lambda: resource.setrlimit(resource.RLIMIT_FSIZE, (40, 40))  # noqa: E731
    rows = np.column_stack([np.arange(10) * 0.1, np.arange(10) + 0.25])
    done = subprocess.run(command, input=_frame(rows), capture_output=True, pass_fds=(fd,), preexec_fn=limit)
    os.close(fd)
    assert done.returncode == 1
    assert done.stderr.decode() == "cannot write: File too large; the 1 complete rows before it are kept\n"
    assert path.read_bytes() == b"time,A.x\n0,1\n"
