"""A flight's process kept the flight's own, whatever an FMU does to it (docs/errors.md).

pythonfmu runs an FMU's Python code in the master's interpreter, so an FMU can fork the master or
end it. Two guards, both for the time of one flight:

- `OwnProcess`: the pid the flight started in. The recorder asks it at every communication
  point (`guard`); in a process an FMU forked from the flight (both go on from the same step)
  it ends that process at once with `os._exit`, before it records, writes or answers anything,
  so the flight's rows are written once, by the flight's own process, which goes on.
- `exits_refused()`: while the block runs, `os._exit` called by code outside vtol_cosim in the
  flight's own process raises `ProcessExitRefused` instead of ending it: the FMU's step fails
  with that error (the master reports the failed step, exit 1) and every recorded row and the
  summary are written. Forked children and our own code end as they ask.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

FORKED_CHILD_EXIT = 0  # the status of a forked copy of the flight ended by `OwnProcess.guard`


class ProcessExitRefused(Exception):
    """An FMU asked to end the flight's process (os._exit): refused, so that the flight ends truthfully."""


@dataclass(frozen=True)
class OwnProcess:
    """The process a flight runs in; `guard` ends any other process that reaches it (a fork's copy)."""

    pid: int = field(default_factory=os.getpid)

    def guard(self) -> None:
        if os.getpid() != self.pid:
            os._exit(FORKED_CHILD_EXIT)


@contextmanager
def exits_refused() -> Iterator[None]:
    """`os._exit` from outside vtol_cosim in this process raises `ProcessExitRefused` in the block."""
    real_exit, own = os._exit, os.getpid()

    def refused_exit(status: int) -> None:
        caller = sys._getframe(1).f_globals.get("__name__", "")
        if os.getpid() != own or caller == "vtol_cosim" or caller.startswith("vtol_cosim."):
            real_exit(status)
        raise ProcessExitRefused(
            f"os._exit({status}) called inside an FMU: refused (it would end the co-simulation "
            "without its results)"
        )

    os._exit = refused_exit  # type: ignore[assignment]
    try:
        yield
    finally:
        os._exit = real_exit
