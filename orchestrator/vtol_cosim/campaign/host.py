"""A fresh Python process that runs flights one after another: where every campaign flight runs.

Each worker (a local one, or a thread of a Dask worker) owns one `FlightHost`: a child process
started as `python -m vtol_cosim.campaign.host` (a new interpreter, never a fork), fed pickled
calls on its stdin and answering on its stdout. Why a process of our own:

- pythonfmu runs every FMU's Python code in the interpreter of the process that loads it, one
  interpreter and one module cache per process, holding the GIL: flights in one process can only
  run one after another, so parallel flights need one process each.
- A fresh interpreter inherits nothing: a fork would copy the parent's loaded FMU libraries
  (pythonfmu's static interpreter state with its std::thread, fmpy's ctypes handles), any FMU
  instance alive in the parent and locks held by its other threads (tqdm's monitor, the Dask
  client's event loop, our own scheduling threads) at the instant of the fork.
- pythonfmu leaks some memory per FMU instance (the class objects it re-creates on every
  fmi2Instantiate stay referenced, and it prepends each instance's resources folder to sys.path):
  about 0.1 MB per flight. The process is therefore replaced after `recycle_after` flights, which
  bounds its memory whatever the length of the campaign.
- A flight that kills its process (a crash in native code) takes only that process: the call
  raises `HostDied`, the next call starts a new one. A concurrent.futures process pool would
  instead break and fail every pending flight, and it cannot be used inside Dask's workers, which
  are daemonic processes that multiprocessing forbids to have children.

The child runs in a session of its own, so a Ctrl-C at the terminal reaches only the scheduling
process, which decides what to stop and kills its hosts itself; a child whose parent is gone
(killed: the command, or the Dask worker of a lost node) ends within `ORPHAN_POLL` seconds, in the
middle of a flight too, rather than fly a flight nobody will read. Anything the flight prints
goes to stderr, never into the replies.
A call may have a timeout: the child's process group is then killed (`HostTimedOut`). A child
that ends without answering is noticed when it ends, not when its reply pipe closes (a process
an FMU forked may hold it open): its group is killed after a second (`_receive`); a child that
is recycled or closed takes its group with it; a copy of the child an FMU forks answers nothing
(master/process_guard.py). Every child
gets a private TMPDIR, removed when it ends, so a killed flight leaves no unpacked FMU behind.
Every child also runs its numerical libraries on one thread (`ONE_THREAD`, unless the caller's
environment says otherwise), as Dask's nanny starts its workers: a flight's numpy work is scalar,
the campaign's parallelism is its processes, and OpenBLAS's own thread, started with numpy, spins
about 0.1 s of CPU away from the other flights at every process start (measured: importing numpy
and sleeping 0.5 s costs 0.24 CPU s, 0.13 with one thread).

A host can be started before its first call (`start`): the child imports the flight's modules
(vtol_cosim.campaign.flight: numpy, the master) at once, while the scheduling process still
prepares the campaign. At the end of its input the child leaves with `os._exit`: the FMU
instances it keeps for the next flight (master/kept.py) and the interpreter are not torn down
one by one, the system frees them (its TMPDIR is the parent's to remove); closing several hosts
ends every child's input first, then waits for them together (`close_all`).
"""

from __future__ import annotations

import importlib
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, MutableMapping
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any, BinaryIO

from vtol_cosim.errors import describe_exit
from vtol_cosim.master.process_guard import OwnProcess

if TYPE_CHECKING:
    from vtol_cosim.session import Session

RECYCLE_AFTER = 50
CLOSE_TIMEOUT = 10.0
ORPHAN_POLL = 1.0  # s between the child's looks at whether its parent is still there
HOST_FOLDER_PREFIX = "vtol_host_"  # of each child's private TMPDIR
ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


class HostDied(Exception):
    """The flight process ended during a call (killed, crashed, or closed)."""


class HostTimedOut(HostDied):
    """The call took longer than its timeout: the flight process was killed."""


class HostError(Exception):
    """The call raised in the flight process; the message is the exception's type and text."""


@dataclass(frozen=True)
class ByName:
    """A function named by its module and name, imported where it is called: how the scheduling
    process hands a flight process `campaign.flight.fly` without importing it (and the master behind
    it: the flight processes import that while the campaign is prepared)."""

    module: str
    name: str

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        return getattr(importlib.import_module(self.module), self.name)(*args, **kwargs)


@dataclass(frozen=True)
class InSession:
    """A call the child makes with its own `vtol_cosim.Session` as the keyword `session`: the
    flights of one child share it (the instances one keeps, the next takes)."""

    function: Callable[..., Any]


@dataclass(frozen=True)
class _Child:
    """A running child process and its two pipes: calls go in on `requests`, replies come on `replies`."""

    process: subprocess.Popen[bytes]
    requests: IO[bytes]
    replies: IO[bytes]


class FlightHost:
    """One child process that runs calls one after another; started on first use, replaced after
    `recycle_after` calls or when it dies. Not thread-safe: one host per worker thread."""

    def __init__(self, recycle_after: int = RECYCLE_AFTER) -> None:
        if recycle_after < 1:
            raise ValueError(f"recycle_after must be at least 1, got {recycle_after}")
        self.recycle_after = recycle_after
        self._child: _Child | None = None
        self._folder: Path | None = None  # the child's TMPDIR
        self._calls = 0
        self._closed = False

    @property
    def pid(self) -> int | None:
        return None if self._child is None else self._child.process.pid

    def call(self, function: Callable[..., Any] | InSession, *args: Any, timeout: float | None = None) -> Any:
        """`function(*args)` in the child process; both must pickle. After `timeout` seconds the
        child is killed and HostTimedOut raised."""
        if self._closed:
            raise HostDied("the flight process was stopped")
        child = self._child
        if child is None or self._calls >= self.recycle_after:
            self._end()
            child = self._start()
        killed = threading.Event()
        timer = None if timeout is None else threading.Timer(timeout, _kill_group, (child.process, killed))
        if timer is not None:
            timer.daemon = True
            timer.start()
        try:
            pickle.dump((function, args), child.requests, protocol=pickle.HIGHEST_PROTOCOL)
            child.requests.flush()
            succeeded, value = _receive(child)
        except (EOFError, OSError, pickle.UnpicklingError):
            code = child.process.wait()
            self._child = None
            _close(child.requests)
            _close(child.replies)
            self._remove_folder()
            if killed.is_set():
                raise HostTimedOut(f"killed after the --timeout of {timeout:g} s") from None
            raise HostDied(f"the flight process died ({describe_exit(code)})") from None
        finally:
            if timer is not None:
                timer.cancel()
        if killed.is_set():  # the answer came as the time ran out: the process is gone all the same
            self._end()
        self._calls += 1
        if not succeeded:
            raise HostError(value)
        return value

    def start(self) -> None:
        """Start the child now rather than at the first call (nothing if it runs or the host is closed)."""
        if self._child is None and not self._closed:
            self._start()

    def close(self) -> None:
        """Stop the child for good: see `_end`."""
        self._closed = True
        self._end()

    def end_input(self) -> None:
        """End the child's input without waiting: it leaves at once (after its call, if it is in one)."""
        if self._child is not None:
            _close(self._child.requests)

    def _end(self) -> None:
        """End the child's input and wait for it to exit (killed if it has not within CLOSE_TIMEOUT)."""
        child, self._child = self._child, None
        if child is None:
            return
        _close(child.requests)
        try:
            child.process.wait(CLOSE_TIMEOUT)
        except subprocess.TimeoutExpired:
            pass
        _kill_group(child.process)  # it, if it has not ended, and whatever its FMUs forked and left
        child.process.wait()
        _close(child.replies)
        self._remove_folder()

    def _remove_folder(self) -> None:
        folder, self._folder = self._folder, None
        if folder is not None:
            shutil.rmtree(folder, ignore_errors=True)

    def interrupt(self) -> None:
        """Ask the child to stop (SIGINT: its flight ends at the next communication point, cleaning
        up); the call in progress raises HostDied, no call is taken any more. `close` waits for it."""
        self._closed = True
        if self._child is not None and self._child.process.poll() is None:
            self._child.process.send_signal(signal.SIGINT)

    def _start(self) -> _Child:
        self._folder = Path(tempfile.mkdtemp(prefix=HOST_FOLDER_PREFIX))
        environ = {**os.environ, "TMPDIR": str(self._folder)}
        one_thread_each(environ)
        process = subprocess.Popen(
            [sys.executable, "-m", "vtol_cosim.campaign.host"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            close_fds=True,
            start_new_session=True,
            env=environ,
        )
        if process.stdin is None or process.stdout is None:  # never: both pipes were asked for above
            raise HostDied("the flight process was started without its pipes")
        self._child = _Child(process, process.stdin, process.stdout)
        self._calls = 0
        return self._child


def one_thread_each(environ: MutableMapping[str, str]) -> None:
    """Give `environ` the ONE_THREAD settings it does not have (see the module docstring)."""
    for name, value in ONE_THREAD.items():
        environ.setdefault(name, value)


def _receive(child: _Child) -> Any:
    """The child's reply. A child that ends without one gives EOF, unless a process it forked (an
    FMU's) still holds the reply pipe: so once the child has ended, its process group (the forked
    ones with it) is killed after a grace period, and the read ends instead of waiting for them."""
    answered = threading.Event()
    watcher = threading.Thread(target=_end_orphans, args=(child.process, answered), daemon=True)
    watcher.start()
    try:
        return pickle.load(child.replies)
    finally:
        answered.set()


def _end_orphans(process: subprocess.Popen[bytes], answered: threading.Event) -> None:
    while not answered.wait(_LOOK_EVERY):
        if process.poll() is not None:
            if not answered.wait(_GRACE):
                _kill_group(process)
            return


_LOOK_EVERY = 0.2  # s between looks whether a child that has not answered yet has ended
_GRACE = 1.0  # s for the rest of a dead child's reply to arrive before what holds the pipe is killed


def _kill_group(process: subprocess.Popen[bytes], killed: threading.Event | None = None) -> None:
    """SIGKILL the child and whatever it started (its own session: the group is its pid)."""
    if killed is not None:
        killed.set()
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except (ProcessLookupError, PermissionError):
        pass


def _close(pipe: IO[bytes]) -> None:
    try:
        pipe.close()
    except OSError:
        pass


def serve(requests: BinaryIO, replies: BinaryIO, session: Session) -> None:
    """The child's loop: read (function, args), answer (True, result) or (False, "Type: message");
    an `InSession` call gets `session`, the child's."""
    own = OwnProcess()
    while True:
        try:
            function, args = pickle.load(requests)
        except EOFError:
            return
        if isinstance(function, InSession):
            function = partial(function.function, session=session)
        try:
            reply = pickle.dumps((True, function(*args)), protocol=pickle.HIGHEST_PROTOCOL)
        except Exception as error:  # noqa: BLE001 - reported to the caller, the process goes on
            reply = pickle.dumps((False, f"{type(error).__name__}: {error}"))
        own.guard()  # a copy an FMU forked from this process answers nothing (master/process_guard.py)
        try:
            replies.write(reply)
            replies.flush()
        except BrokenPipeError:
            return


def close_all(hosts: list[FlightHost]) -> None:
    """Close every host, their children ending together."""
    for host in hosts:
        host.end_input()
    for host in hosts:
        host.close()


def _end_when_orphaned(parent: int) -> None:
    """In the child: leave at once when the parent is gone (the child is then re-parented), removing
    the private TMPDIR the parent would have removed (unpacked FMUs)."""
    while os.getppid() == parent:
        time.sleep(ORPHAN_POLL)
    folder = os.environ.get("TMPDIR", "")
    if Path(folder).name.startswith(HOST_FOLDER_PREFIX):
        shutil.rmtree(folder, ignore_errors=True)
    os._exit(1)


def main() -> None:
    # `interrupt` stops the flight with SIGINT: honoured even when this process was started with
    # SIGINT ignored (a campaign run as a background job of a shell, or under nohup), which Python
    # would otherwise keep
    signal.signal(signal.SIGINT, signal.default_int_handler)
    threading.Thread(target=_end_when_orphaned, args=(os.getppid(),), daemon=True).start()
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    import vtol_cosim.campaign.flight  # noqa: F401 - warm: loaded before the first call arrives
    from vtol_cosim.campaign import host  # this module by its name (run as __main__): its InSession
    from vtol_cosim.session import Session

    try:
        host.serve(sys.stdin.buffer, replies, Session())  # the process's, never closed: see below
    except KeyboardInterrupt:
        sys.exit(128 + signal.SIGINT)
    sys.stdout.flush()  # what the flights printed (to stderr, see above)
    sys.stderr.flush()
    os._exit(0)  # nothing left to save: the system frees the session's kept FMU instances


if __name__ == "__main__":
    main()
