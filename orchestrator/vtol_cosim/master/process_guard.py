"""A flight's process kept the flight's own, whatever an FMU does to it (docs/errors.md).

pythonfmu runs an FMU's Python code in the master's interpreter, so an FMU can fork the master or
end it. Two guards, both for the time of one flight:

- `OwnProcess`: the pid the flight started in. The recorder asks it at every communication
  point (`guard`); in a process an FMU forked from the flight (both go on from the same step)
  it ends that process at once with `os._exit`, before it records, writes or answers anything,
  so the flight's rows are written once, by the flight's own process, which goes on.
- `exits_refused()`: while the block runs, `os._exit` (or an `os.exec*`, which would replace
  the program) called by code outside vtol_cosim in the flight's own process raises
  `ProcessExitRefused` instead: the FMU's step fails with that error (the master reports the
  failed step, exit 1) and every recorded row and the summary are written. Forked children and
  our own code end (or exec) as they ask.
"""

from __future__ import annotations

import os
import sys
import threading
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
    """`os._exit`, `os.execv` and `os.execve` (which every `os.exec*` calls) from outside vtol_cosim,
    in this process and the thread that flies, raise `ProcessExitRefused` in the block: an FMU's
    step can neither end the flight's process nor replace its program (a process it forked may,
    and other threads: a test harness's timeout, the watchdog of interrupts.py)."""
    own, flying = os.getpid(), threading.get_ident()
    real = {name: getattr(os, name) for name in _ENDING}

    def refusing(name: str):
        def call(*args):
            caller = sys._getframe(1).f_globals.get("__name__", "")
            ours = caller == "vtol_cosim" or caller.startswith("vtol_cosim.")
            if os.getpid() != own or threading.get_ident() != flying or ours:
                return real[name](*args)
            shown = f"{args[0]}" if name == "_exit" else f"{args[0]!r}, ..."
            raise ProcessExitRefused(
                f"os.{name}({shown}) called inside an FMU: refused (it would end the co-simulation "
                "without its results)"
            )

        return call

    for name in _ENDING:
        setattr(os, name, refusing(name))
    try:
        yield
    finally:
        for name, function in real.items():
            setattr(os, name, function)


_ENDING = ("_exit", "execv", "execve")  # what ends or replaces the process in os
