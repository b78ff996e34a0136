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
- `native_exits_caught(on_exit)`: while the block runs, a C `exit()` (or `exit(N)`) in the
  flight's own process, from an FMU's native code in any thread, calls `on_exit(N)` before the
  process ends: it keeps the results and ends the process with the documented code itself. The
  handler is a C-level exit handler (glibc `__cxa_atexit` with a handle of the block's own,
  removed again at the block's end by `__cxa_finalize`, or when the interpreter begins to finalise
  (a flight in a daemon thread), so that no Python code is ever called after it has). `_exit()`,
  `abort()` and signals run no handler: they cannot be caught in the process (docs/errors.md
  says what is left then).
"""

from __future__ import annotations

import atexit
import ctypes
import os
import sys
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from vtol_cosim.errors import VtolCosimError, one_line
from vtol_cosim.ssp.archive import remove_live_folders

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
    """`os._exit`, `os.execv` and `os.execve` (which every `os.exec*` calls; also as `posix`'s)
    from outside vtol_cosim, in this process and the thread that flies, raise `ProcessExitRefused`
    in the block: an FMU's step can neither end the flight's process nor replace its program (a
    process it forked may, and other threads: a test harness's timeout, the watchdog of
    interrupts.py)."""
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

    modules = [m for m in (os, sys.modules.get("posix"), sys.modules.get("nt")) if m is not None]
    for module in modules:  # os's own C module too: `import posix; posix._exit(0)` reaches past os
        for name in _ENDING:
            setattr(module, name, refusing(name))
    try:
        yield
    finally:
        for module in modules:
            for name, function in real.items():
                setattr(module, name, function)


_ENDING = ("_exit", "execv", "execve")  # what ends or replaces the process in os

_EXIT_HANDLER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)  # glibc passes (arg, status)


@contextmanager
def native_exits_caught(on_exit: Callable[[int], None]) -> Iterator[None]:
    """A C `exit(status)` in this process while the block runs calls `on_exit(status)` first
    (which should end the process with `os._exit`; if it returns, the exit goes on). A copy an
    FMU forked that exits is left to exit. Where the C library has no `__cxa_atexit` and
    `__cxa_finalize` (not glibc), nothing is caught."""
    libc = ctypes.CDLL(None)
    register, remove = getattr(libc, "__cxa_atexit", None), getattr(libc, "__cxa_finalize", None)
    if register is None or remove is None:
        yield
        return
    own, armed = os.getpid(), [True]

    def handler(_argument: int | None, status: int) -> None:
        if armed[0] and os.getpid() == own:
            armed[0] = False
            on_exit(status)

    thunk = _EXIT_HANDLER(handler)
    handle = ctypes.create_string_buffer(1)  # its address names this block's handler to the C library

    def disarm() -> None:
        armed[0] = False
        remove(ctypes.addressof(handle))  # calls it once (disarmed: it does nothing) and removes it

    register.argtypes, remove.argtypes = [_EXIT_HANDLER, ctypes.c_void_p, ctypes.c_void_p], [ctypes.c_void_p]
    register(thunk, None, ctypes.addressof(handle))
    atexit.register(disarm)  # a flight in a thread the interpreter's own exit outlives: gone before it
    try:
        yield
    finally:
        atexit.unregister(disarm)
        disarm()


def end_process(error: VtolCosimError) -> None:
    """The last resort once the results are kept: remove the private folders, print the error's
    one line and end the process with its exit code (no exit handler runs again)."""
    remove_live_folders()
    sys.stderr.write(f"vtol-cosim: error: {one_line(str(error))}\n")
    sys.stderr.flush()
    os._exit(error.exit_code)


def exit_status_pinned(code: int) -> None:
    """The process's exit status is `code`, whatever exit handler an FMU's library registered with
    the C library (one calling `_exit(0)` would turn a failed run into a success): two C-level
    handlers, registered last so run first (the C library runs them in reverse order), after the
    interpreter has finalised, flush C's streams and end the process with `_exit(code)`. For the
    command line's own process only (a program calling `cli.main` keeps its exit)."""
    libc = ctypes.CDLL(None)
    register = getattr(libc, "__cxa_atexit", None)
    if register is None:
        return
    register.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    end, flush = ctypes.cast(libc._exit, ctypes.c_void_p), ctypes.cast(libc.fflush, ctypes.c_void_p)
    register(end, code, None)  # _exit(code): the C library passes the argument first
    register(flush, None, None)  # fflush(NULL), run before it
