"""One block of memory shared by the master and its worker process: control words, then the buffers.

The block is a memfd (Linux) or an unnamed temporary file: it has no name anywhere, so nothing can
be left behind on any path (success, error, Ctrl-C, SIGKILL); its pages are freed when the last
process unmaps them. The worker gets the file descriptor over its socket (SCM_RIGHTS) and maps it too.
No `multiprocessing.shared_memory`: in Python 3.11 a process that only attaches still registers
the segment with its resource tracker, which unlinks it (and warns) when that process exits.

The control area holds 64-bit counters, each on a cache line of its own (no false sharing between
the two spinning processes), and the step's time and size as doubles.
"""

from __future__ import annotations

import mmap
import os
import tempfile

CACHE_LINE = 64
CONTROL_BYTES = 16 * CACHE_LINE
WORD = 8
# control slots (index of an int64 / float64 word; each on its own cache line)
GO = 0  # main -> worker: number of the step the worker may do (its inputs read from outputs at t)
STOP = 1  # main -> worker: 1 when the loop ends
T = 2  # main -> worker: t of step GO [s] (a float64 word)
H = 3  # main -> worker: h of step GO [s] (a float64 word)
ROUTED = 4  # worker -> main: last step whose inputs the worker has routed (outputs at t read)
DONE = 5  # worker -> main: last step whose outputs at t + h the worker has written
FAILED = 6  # worker -> main: step (or -1 in initialisation) at which it failed; 0 while all is well
MAIN_ROUTED = 7  # main -> worker: last step whose inputs the main has routed (outputs at t read)
SLOTS = 8


def word(slot: int) -> int:
    """Index of control slot `slot` in the block viewed as 64-bit words."""
    return slot * CACHE_LINE // WORD


class SharedBlock:
    """`size` bytes of shared memory mapped here; `fd` is handed to the worker, then `release_fd()`."""

    def __init__(self, size: int, fd: int | None = None) -> None:
        """Create a new block (fd None) or map the block whose descriptor the creator passed."""
        self.size = max(size, CONTROL_BYTES)
        if fd is None:
            fd = _anonymous_file(self.size)
        self.fd: int | None = fd
        self.memory = mmap.mmap(fd, self.size)
        view = memoryview(self.memory)
        self.words = view.cast("q")  # control counters, read and written by index
        self.floats = view.cast("d")

    def release_fd(self) -> None:
        """Close the descriptor (the mapping stays): once the worker has it, nothing else needs it."""
        if self.fd is not None:
            os.close(self.fd)
            self.fd = None


def _anonymous_file(size: int) -> int:
    """A descriptor of `size` zeroed bytes that no path leads to."""
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("vtol-cosim-buffers", os.MFD_CLOEXEC)
    else:  # other POSIX systems: a temporary file unlinked at once
        with tempfile.TemporaryFile(prefix="vtol_buffers_") as handle:
            fd = os.dup(handle.fileno())
    os.ftruncate(fd, size)
    return fd
