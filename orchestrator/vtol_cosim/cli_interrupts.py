"""The command line's Ctrl-C (SIGINT) and SIGTERM while FMUs run: stop at the next communication
point, cleanly, and within a second even when an FMU's step does not return.

Only the command line and the processes it runs flights in (a campaign's flight processes,
campaign/host.py) handle signals (`guard_run`): the library installs no handler and never ends
the process, so a notebook that runs flights keeps its kernel.

Python raises KeyboardInterrupt wherever the main thread happens to be when the signal arrives;
during a run that is almost always inside an FMU's own Python code (pythonfmu runs it in this
interpreter), and pythonfmu 0.7 turns an exception escaping there into fmi2Fatal and a later
crash of the process. So while FMUs run (`deferred_interrupts`), the handlers only note the
signal; the master raises `Interrupted` at its next safe point (`raise_if_interrupted`, one of
the execution's `checks`: after every communication point of the Python loop, between the
compiled loop's calls, about every 2 ms of steps), where the FMU instances can still be freed
and the results closed.

Python runs a handler only when the main thread executes Python code again, which it does not
while an FMU's native step runs. The C-level handler also writes the signal's number to a
wakeup socket (`signal.set_wakeup_fd`), read by a watchdog thread: if the master has not reached
its safe point GRACE seconds after the signal, or a second signal arrives, the watchdog calls the
run's `on_overdue(signal_number)`, which keeps what the run has recorded and ends the process
with 128 + the signal number (the FMU still inside its step is not freed: the process ends).

Outside a run, `terminate_like_interrupt` makes SIGTERM raise `Interrupted` as Ctrl-C raises
KeyboardInterrupt, so that temporary folders are removed on `kill` too. Signal handlers can only
be installed in the main thread; elsewhere (a campaign's worker threads) nothing changes.
"""

from __future__ import annotations

import os
import select
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import TYPE_CHECKING

from vtol_cosim.errors import Interrupted
from vtol_cosim.ssp.archive import remove_live_folders

if TYPE_CHECKING:
    from vtol_cosim.master.execution import Execution

SIGNALS = (signal.SIGINT, signal.SIGTERM)
GRACE = 0.5  # [s] from a signal to the emergency stop, if the master has not reached a safe point

_pending: list[int] = []
_acknowledged = threading.Event()

OnOverdue = Callable[[int], None]


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _note(signal_number: int, frame: FrameType | None) -> None:
    if signal_number not in _pending:
        _pending.append(signal_number)


def raise_if_interrupted(time: float | None = None) -> None:
    """Raise `Interrupted` (stamped `time`) if a signal arrived since the deferral began."""
    if _pending:
        _acknowledged.set()
        raise Interrupted(_pending[0], time)


def exit_now(signal_number: int, at: float | None = None) -> None:
    """The last resort: remove the private folders, say so in one line and end the process."""
    remove_live_folders()
    stopped = Interrupted(signal_number, at)
    sys.stderr.write(f"vtol-cosim: {stopped} (the FMU step in progress was abandoned)\n")
    sys.stderr.flush()
    os._exit(128 + signal_number)


class _Watchdog:
    """The thread that reads the wakeup socket and stops the process if the master is overdue."""

    def __init__(self, on_overdue: OnOverdue) -> None:
        self._on_overdue = on_overdue
        self._reader, self._writer = socket.socketpair()
        self._writer.setblocking(False)
        self._previous_fd = signal.set_wakeup_fd(self._writer.fileno(), warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name="vtol-interrupts", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        first, count, deadline = 0, 0, None
        while True:
            wait = None if deadline is None else max(0.0, deadline - time.monotonic())
            readable, _, _ = select.select([self._reader], [], [], wait)
            if readable:
                data = self._reader.recv(64)
                if not data or 0 in data:  # the deferral ended
                    return
                numbers = [n for n in data if n in SIGNALS]
                if not numbers:
                    continue
                first, count = first or numbers[0], count + len(numbers)
                deadline = deadline or time.monotonic() + GRACE
            overdue = deadline is not None and time.monotonic() >= deadline and not _acknowledged.is_set()
            if count > 1 or overdue:
                self._on_overdue(first)
                return
            if _acknowledged.is_set():
                deadline = None  # the master is stopping: only a second signal hurries it

    def stop(self) -> None:
        signal.set_wakeup_fd(self._previous_fd)
        try:
            self._writer.send(b"\0")
        except OSError:
            pass
        self._thread.join(timeout=1.0)
        self._reader.close()
        self._writer.close()


@contextmanager
def deferred_interrupts(on_overdue: OnOverdue | None = None) -> Iterator[None]:
    """While it lasts, SIGINT and SIGTERM are noted, not raised (see the module docstring);
    `on_overdue` (default `exit_now`) must end the process."""
    if not _in_main_thread() or signal.getsignal(signal.SIGINT) is _note:
        yield
        return
    _pending.clear()
    _acknowledged.clear()
    previous = {s: signal.signal(s, _note) for s in SIGNALS}
    watchdog = _Watchdog(on_overdue or exit_now)
    try:
        yield
    finally:
        watchdog.stop()
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_DFL if handler is None else handler)
        pending = list(_pending)
        _pending.clear()
    if pending:
        raise Interrupted(pending[0])


def _raise_interrupted(signal_number: int, frame: FrameType | None) -> None:
    raise Interrupted(signal_number)


def terminate_like_interrupt() -> None:
    """Make SIGTERM raise `Interrupted` (main thread only), so that cleanup code runs on `kill`."""
    if _in_main_thread():
        signal.signal(signal.SIGTERM, _raise_interrupted)


@contextmanager
def guard_run(execution: Execution, keep_recorded: Callable[[BaseException], None]) -> Iterator[None]:
    """While `execution` runs under the command line: a signal stops it at its next communication
    point (an observer raising `Interrupted`); if it does not get there in time, `keep_recorded`
    writes what was recorded and the process ends (`exit_now`)."""

    def overdue(signal_number: int) -> None:
        try:
            keep_recorded(Interrupted(signal_number, execution.recorder.last_time))
        finally:
            exit_now(signal_number, execution.recorder.last_time)

    execution.checks.append(raise_if_interrupted)
    with deferred_interrupts(overdue):
        yield
