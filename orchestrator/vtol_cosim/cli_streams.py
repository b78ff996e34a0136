"""The command's standard streams and working directory as the environment left them, made safe.

- A closed stdin, stdout or stderr (`2>&-`) is opened on /dev/null: else the next file the
  run opens would take its number and an FMU writing to "stderr" would write into results.csv;
  and Python's `sys.stderr` would be None (a progress bar asking `isatty()` would fail).
- A stdout whose reader went away (`vtol-cosim list | head -1`, a campaign piped into `head`)
  is sent to /dev/null from the first write that fails: the command goes on (a campaign flies
  every flight, its results are in its folder) and says nothing about a broken pipe.
- A working directory that no longer exists is refused in one line before anything runs.
"""

from __future__ import annotations

import errno
import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO

from vtol_cosim.errors import ConfigurationError


@contextmanager
def standard_streams() -> Iterator[None]:
    """The block runs with fds 0-2 open, `sys.stdout` tolerant of a closed pipe, `sys.stderr`
    not None; `sys.stdout` is put back after it (a broken one stays on /dev/null)."""
    for fd in (0, 1, 2):
        _open_if_closed(fd)
    if sys.stderr is None:
        sys.stderr = open(2, "w", encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    if sys.stdout is None:
        sys.stdout = open(1, "w", encoding="utf-8", errors="backslashreplace", closefd=False)  # noqa: SIM115
    original = sys.stdout
    sys.stdout = _PipeTolerant(original)
    try:
        yield
    finally:
        try:
            sys.stdout.flush()
        finally:
            sys.stdout = original


def require_working_directory() -> None:
    """A ConfigurationError if the working directory was deleted (relative paths would mean nothing)."""
    try:
        os.getcwd()
    except FileNotFoundError:
        raise ConfigurationError(
            "no longer exists (it was deleted or moved away): change to an existing folder and run again",
            element="the working directory",
        ) from None


def _open_if_closed(fd: int) -> None:
    try:
        os.fstat(fd)
    except OSError:
        null = os.open(os.devnull, os.O_RDWR)
        if null != fd:
            os.dup2(null, fd)
            os.close(null)


class _PipeTolerant:
    """A text stream that, once a write meets a closed pipe, sends this and every later write of
    the process's stdout to /dev/null instead of raising BrokenPipeError."""

    def __init__(self, stream: TextIO) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            self._silence()
            return len(text)

    def flush(self) -> None:
        try:
            self._stream.flush()
        except BrokenPipeError:
            self._silence()
        except OSError as error:
            if error.errno != errno.EPIPE:
                raise
            self._silence()

    def _silence(self) -> None:
        """fd 1 on /dev/null (what is still buffered then goes there, without an error at exit)."""
        try:
            fd = self._stream.fileno()
        except (OSError, ValueError, AttributeError):
            return
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, fd)
        os.close(null)

    def __getattr__(self, name: str):
        return getattr(self._stream, name)
