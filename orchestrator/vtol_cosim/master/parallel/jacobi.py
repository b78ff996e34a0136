"""The two-process Jacobi: a Jacobi step's FMUs are independent, so a worker process steps some.

pythonfmu runs every FMU in its process's one interpreter, under one GIL, so threads cannot
step two FMUs at once; two processes can. `ParallelJacobi` is the algorithm (the interface of
master/algorithms.py, made by its registry for `processes` 2): it owns the worker process and the
shared block, and nothing outside master/parallel/ knows of them. It starts the worker fresh
(`python -m vtol_cosim.master.parallel.worker`, never fork) in `start_early`, which the caller
calls before it reads the system, so that the worker's start-up overlaps that. Both processes
map one shared block (shared_block.py) and build the same plan-derived `SignalBuffers` over it;
every `Slave`, in either process, reads and writes its slots of those buffers through its ctypes
pointers exactly as in one process.

Initialisation (instantiate, parameters, setupExperiment, the init-mode iterations, exit) goes
over the socket: each `RemoteSlave` call is sent at once and answered in order; the master
waits for the answers only before it reads outputs (`get_all_outputs`), where the first error
an answer carries is raised as it was raised in the worker.

A communication step n from t to t + h (words of the shared block's control area):

    master                                      worker
    write T = t, H = h, then GO = n       --->  wait for GO >= n; read T, H
    route into its components (outputs at t)    route into its components (outputs at t)
    MAIN_ROUTED = n                       --->  ROUTED = n
    set, doStep its components                  set, doStep its components
                                                wait for MAIN_ROUTED >= n (long since true)
    wait for ROUTED >= n                  <---  get its components (outputs at t + h)
    get its components (outputs at t + h)
    wait for DONE >= n                    <---  DONE = n
    (return: the caller checks every output is finite and records t + h)

GO comes first so that the worker's routing overlaps the master's: nothing stands between the
master seeing DONE and the worker starting but the master's own checks and recording.

Why no output is read while it is written, and every read sees the value it should:
- the worker reads the outputs at t (routing) after GO = n, which the master writes after it
  has read the worker's outputs at t (it waited for DONE = n - 1 in step n - 1) and checked and
  recorded them: all outputs at t are complete, and no checking or recording reads them any more;
- the worker overwrites its outputs (gets at t + h) only after MAIN_ROUTED = n: the master has
  then finished reading the outputs at t (its routing);
- the master overwrites its outputs (gets at t + h) only after ROUTED = n: the worker has then
  finished reading the outputs at t;
- the master checks and records t + h after DONE = n: the worker's outputs at t + h are written;
- each process writes only its own components' input slots, and T and H before GO.
Each side writes its data before the counter that publishes it and reads the counter before
the data; x86-64 keeps stores in order and loads in order (total store order) and every such
access here is a separate store or load of CPython or numpy C code, so program order is what
the other core sees. Other architectures would need fences: two processes run on x86-64 only
(partition.py).

Liveness: while the master waits it checks every millisecond that the worker lives and has not
failed; if it died, the run ends with one line naming the worker's components and the signal or
exit code. The worker checks its parent likewise and stops when it is gone (worker_loop.py).
"""

from __future__ import annotations

import os
import pickle
import socket
import subprocess
import sys
import time
from contextlib import ExitStack
from dataclasses import replace
from multiprocessing.connection import Connection

from vtol_cosim.errors import StepFailure, describe_exit
from vtol_cosim.master.algorithms import CoupledRun, FixedPoints, FlatStep, raise_if_ended
from vtol_cosim.master.parallel.partition import worker_share
from vtol_cosim.master.parallel.shared_block import (
    CONTROL_BYTES,
    DONE,
    FAILED,
    GO,
    MAIN_ROUTED,
    ROUTED,
    STOP,
    H,
    SharedBlock,
    T,
    word,
)
from vtol_cosim.master.parallel.spin import spin_until
from vtol_cosim.master.routing import ReadWhole, Router, SignalBuffers, buffer_bytes
from vtol_cosim.master.slave import Slave
from vtol_cosim.master.slaves import make_slave
from vtol_cosim.plan.resolve import Plan
from vtol_cosim.ssp.archive import UnpackedFmus, new_private_folder, remove_private_folder

CLOSE_WAIT = 30.0  # s for the worker to free its instances and exit before it is killed
_GO, _T, _H, _MAIN_ROUTED, _ROUTED, _DONE = (word(slot) for slot in (GO, T, H, MAIN_ROUTED, ROUTED, DONE))


class WorkerProcess:
    """The worker: its process, socket and a private temporary folder (its FMUs unpack there).

    Use as a context manager: on exit it is told to stop, waited for (killed if it hangs) and its
    folder removed, whatever happened, so no process and no file outlives the run."""

    def __init__(self) -> None:
        self._folder = new_private_folder("vtol_worker_")
        ours, theirs = socket.socketpair()
        self._socket = ours
        self._connection = Connection(os.dup(ours.fileno()))
        self.process = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "vtol_cosim.master.parallel.worker",
                str(theirs.fileno()),
                str(os.getpid()),
            ],
            pass_fds=(theirs.fileno(),),
            env={**os.environ, "TMPDIR": str(self._folder)},
            start_new_session=True,
        )
        theirs.close()
        self._pending = 0
        self._error: Exception | None = None
        self.block: SharedBlock | None = None
        self.names: tuple[str, ...] = ()
        self._closed = False

    def __enter__(self) -> WorkerProcess:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- initialisation: calls over the socket -------------------------------------------------
    def setup(
        self, plan: Plan, share: tuple[int, ...], block: SharedBlock, read_all: tuple[ReadWhole, ...]
    ) -> None:
        """Send the plan, the worker's share and the shared block; it builds its slaves from them."""
        self.block = block
        self.names = tuple(plan.components[k].name for k in share)
        slim = replace(plan, system=None, warnings=())  # type: ignore[arg-type] # the worker needs no SSD
        setup = {"plan": pickle.dumps(slim), "share": share, "read_all": read_all, "block_bytes": block.size}
        self._send(("setup", setup))
        assert block.fd is not None, "the block's descriptor was released before the worker got it"
        socket.send_fds(self._socket, [b"\0"], [block.fd])

    def _send(self, message: tuple) -> None:
        """Send a message that the worker answers (setup or a call)."""
        try:
            self._connection.send(message)
        except OSError:
            self._died("initialisation", None)
        self._pending += 1

    def call(self, k: int, method: str, *args) -> None:
        """Have the worker call `method(*args)` on its slave of component k (answered later)."""
        self._send(("call", k, method, args))

    def sync(self, call: str, time: float | None) -> None:
        """Wait for every answer; raise the first error the worker met (a dead worker is one)."""
        while self._pending:
            try:
                answer = self._connection.recv()
            except (EOFError, OSError):
                self._died(call, time)
            self._pending -= 1
            if answer[0] == "error" and self._error is None:
                self._error = answer[1]
        if self._error is not None:
            raise self._error

    def proxy(self, plan: Plan, k: int) -> RemoteSlave:
        return RemoteSlave(self, k, plan.components[k].name)

    # -- the stepping loop ----------------------------------------------------------------------
    def start_loop(self) -> None:
        self.sync("initialisation", None)
        self._connection.send(("run",))

    def idle_check(self, call: str, time: float) -> bool:
        """Raise the worker's error if it failed, a StepFailure if it died; else True (go on waiting)."""
        if self.block is not None and self.block.words[word(FAILED)]:
            self._raise_failure(call, time)
        if self.process.poll() is not None:
            if self._connection.poll():
                self._raise_failure(call, time)
            self._died(call, time)
        return True

    def _raise_failure(self, call: str, time: float) -> None:
        try:
            answer = self._connection.recv()
        except (EOFError, OSError):
            self._died(call, time)
        if answer[0] != "error":
            self._died(call, time)
        raise answer[1]

    def _died(self, call: str, time: float | None) -> None:
        try:
            code = self.process.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            code = None
        how = "stopped answering" if code is None else f"died ({describe_exit(code)})"
        raise StepFailure(
            ", ".join(self.names) or "worker", call, time, f"the worker process stepping them {how}"
        )

    # -- the end --------------------------------------------------------------------------------
    def stop(self) -> None:
        """Tell the worker to stop (in its loop or between calls); it frees its instances and exits."""
        if self.block is not None:
            self.block.words[word(STOP)] = 1
        try:
            self._connection.send(("close",))
        except OSError:
            pass

    def close(self) -> None:
        """Stop the worker, wait for it (kill it after CLOSE_WAIT), remove its folder."""
        if self._closed:
            return
        self._closed = True
        self.stop()
        try:
            deadline = time.monotonic() + CLOSE_WAIT
            while time.monotonic() < deadline and self._connection.poll(
                max(0.0, deadline - time.monotonic())
            ):
                if self._connection.recv()[0] == "closed":
                    break
        except (EOFError, OSError):
            pass
        try:
            self.process.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        self._connection.close()
        self._socket.close()
        if self.block is not None:
            self.block.release_fd()
        remove_private_folder(self._folder)


class RemoteSlave:
    """The master's stand-in for a slave in the worker, offering what initialisation calls."""

    def __init__(self, worker: WorkerProcess, k: int, name: str) -> None:
        self.name = name
        self._worker = worker
        self._k = k

    def instantiate(self) -> None:
        self._worker.call(self._k, "instantiate")

    def set_parameters(self) -> None:
        self._worker.call(self._k, "set_parameters")

    def setup_experiment(self, start_time: float, stop_time: float) -> None:
        self._worker.call(self._k, "setup_experiment", start_time, stop_time)

    def enter_initialization_mode(self, time: float) -> None:
        self._worker.call(self._k, "enter_initialization_mode", time)

    def exit_initialization_mode(self, time: float) -> None:
        self._worker.call(self._k, "exit_initialization_mode", time)

    def set_inputs(self, time: float) -> None:
        self._worker.call(self._k, "set_inputs", time)

    def get_all_outputs(self, time: float) -> None:
        """Read every output into the shared buffers; returns once the worker has (and all before)."""
        self._worker.call(self._k, "get_all_outputs", time)
        self._worker.sync("fmi2GetReal", time)


class ParallelJacobi(FixedPoints):
    """Jacobi over two processes: this one steps its share, the worker the rest (protocol above).

    `worker_components`: the names the worker steps, or None for partition.worker_share's split."""

    name = "jacobi"

    def __init__(self, worker_components: tuple[str, ...] | None = None) -> None:
        self._names = worker_components
        self._worker: WorkerProcess | None = None
        self._block: SharedBlock | None = None
        self._share: tuple[int, ...] = ()

    def __enter__(self) -> ParallelJacobi:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc: object) -> None:
        """Stop and reap the worker (if started) and close the block's descriptor if the worker never
        took it (a run refused once the buffers exist); closing twice is harmless."""
        if self._worker is not None:
            self._worker.close()
        if self._block is not None:
            self._block.release_fd()

    def start_early(self) -> None:
        """Start the worker process now (if not yet): its start-up overlaps what the caller does next."""
        if self._worker is None:
            self._worker = WorkerProcess()

    def buffers(self, plan: Plan) -> SignalBuffers:
        """The worker's share of `plan` (a ConfigurationError for bad `worker_components`) and the
        buffers, in a shared block that both processes map."""
        self._share = worker_share(plan, self._names)
        self._block = SharedBlock(CONTROL_BYTES + buffer_bytes(plan))
        return SignalBuffers(plan, self._block.memory, CONTROL_BYTES)

    def open_slaves(
        self,
        plan: Plan,
        buffers: SignalBuffers,
        stack: ExitStack,
        read_all: tuple[ReadWhole, ...],
        folders: UnpackedFmus,
    ) -> list[Slave | RemoteSlave]:
        """Our share as `Slave`s, the worker's as `RemoteSlave`s (the worker builds the real ones)."""
        self.start_early()
        worker, block = self._worker, self._block
        assert worker is not None and block is not None  # started; `buffers` made the block
        worker.setup(plan, self._share, block, read_all)
        slaves = [
            worker.proxy(plan, k)
            if k in self._share
            else stack.enter_context(make_slave(c, k, buffers, read_all[k], folders))
            for k, c in enumerate(plan.components)
        ]
        stack.callback(worker.stop)  # before our slaves are freed: it frees its own meanwhile
        return slaves

    def start(self, run: CoupledRun) -> None:
        local = tuple(k for k in range(len(run.slaves)) if k not in self._share)
        self._route = Router(run.plan, run.buffers, into=local).route_all
        self._timings = run.timings
        self._calls = FlatStep([run.slaves[k] for k in local])
        worker, block = self._worker, self._block
        assert worker is not None and block is not None  # `open_slaves` set them up
        self._words, self._floats = block.words, block.floats
        self._n = 0
        self._started = worker
        worker.start_loop()

    def _wait(self, index: int, n: int, t: float) -> None:
        spin_until(self._words, index, n, lambda: self._started.idle_check("fmi2DoStep", t))

    def step(self, t: float, h: float) -> None:
        clock, calls = time.perf_counter, self._calls
        words, floats = self._words, self._floats
        n = self._n = self._n + 1
        t0 = clock()
        floats[_T] = t
        floats[_H] = h
        words[_GO] = n
        self._route()
        words[_MAIN_ROUTED] = n
        t1 = clock()
        calls.set_and_step(t, h)
        t2 = clock()
        if words[_ROUTED] < n:
            self._wait(_ROUTED, n, t)
        t3 = clock()
        calls.get(t + h)
        t4 = clock()
        if words[_DONE] < n:
            self._wait(_DONE, n, t)
        t5 = clock()
        self._timings.routing += t1 - t0
        self._timings.fmi += (t2 - t1) + (t4 - t3)
        self._timings.waiting += (t3 - t2) + (t5 - t4)
        if calls.ended:
            raise_if_ended(calls.ended)
