"""The worker's side of the two-process Jacobi: initialisation calls, then the stepping loop.

See jacobi.py for the protocol and why it is safe. A failure of one of the worker's FMUs (or
anything else) is sent to the master as the error it is (pickled: errors.py) and marked in the
shared block's FAILED word; the worker then frees its instances (as `Slave.close` does: none
after fmi2Fatal, no fmi2Terminate after fmi2Error) and exits.
"""

from __future__ import annotations

import os
from contextlib import ExitStack
from multiprocessing.connection import Connection

import numpy as np

from vtol_cosim.master.algorithms import FlatStep, raise_if_ended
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
from vtol_cosim.master.process_guard import OwnProcess
from vtol_cosim.master.routing import Router, SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.master.slaves import make_slave
from vtol_cosim.plan.resolve import Plan
from vtol_cosim.ssp.archive import UnpackedFmus

INITIALIZATION = -1  # FAILED word: a failure before the first step


def serve(
    connection: Connection, plan: Plan, setup: dict, block_fd: int, parent: int, stack: ExitStack
) -> None:
    """Build the worker's slaves over the shared block and answer the master until told to stop."""
    block = SharedBlock(setup["block_bytes"], fd=block_fd)
    block.release_fd()
    buffers = SignalBuffers(plan, block.memory, CONTROL_BYTES)
    share: tuple[int, ...] = setup["share"]
    failed = False
    folders = UnpackedFmus()  # this process's own, removed after its slaves are freed
    stack.callback(folders.close)
    try:
        slaves = {
            k: stack.enter_context(make_slave(plan.components[k], k, buffers, setup["read_all"][k], folders))
            for k in share
        }
    except Exception as error:  # noqa: BLE001 - sent to the master, which raises it
        _send_error(connection, error)
        return
    connection.send(("ok",))
    with np.errstate(invalid="ignore", over="ignore"):
        while True:
            try:
                message = connection.recv()
            except (EOFError, OSError):
                return
            if message[0] == "call":
                if failed:
                    connection.send(("skipped",))
                    continue
                _, k, method, args = message
                try:
                    getattr(slaves[k], method)(*args)
                except Exception as error:  # noqa: BLE001 - sent to the master, which raises it
                    failed = True
                    _send_error(connection, error)
                    block.words[word(FAILED)] = INITIALIZATION
                    continue
                connection.send(("ok",))
            elif message[0] == "run" and not failed:
                try:
                    _loop(block, Router(plan, buffers, into=share), [slaves[k] for k in share], parent)
                except Exception as error:  # noqa: BLE001 - sent to the master, which raises it
                    _send_error(connection, error)
                    block.words[word(FAILED)] = max(1, int(block.words[word(GO)]))
                break
            else:
                break
    stack.close()
    try:
        connection.send(("closed",))
    except OSError:
        pass


def _send_error(connection: Connection, error: Exception) -> None:
    """Send `error` to the master, which raises it; one that does not pickle (not one of ours: a
    bug) goes as a RuntimeError with its type and text."""
    try:
        connection.send(("error", error))
    except Exception:  # noqa: BLE001 - pickling fails before anything is sent
        connection.send(("error", RuntimeError(f"in the worker process: {type(error).__name__}: {error}")))


def _loop(block: SharedBlock, router: Router, slaves: list[Slave], parent: int) -> None:
    """Step the worker's share each time GO moves on, until STOP (or the parent is gone)."""
    words, floats = block.words, block.floats
    go, stop, routed, done, main_routed = word(GO), word(STOP), word(ROUTED), word(DONE), word(MAIN_ROUTED)
    t_word, h_word = word(T), word(H)
    calls = FlatStep(slaves)
    route = router.route_all
    own = OwnProcess()  # a copy of this process an FMU forks ends before it touches the block
    n = 0

    def idle() -> bool:
        return not words[stop] and os.getppid() == parent

    while True:
        n += 1
        if words[go] < n and not spin_until(words, go, n, idle):
            return
        t, h = floats[t_word], floats[h_word]
        route()
        words[routed] = n
        calls.set_and_step(t, h)
        own.guard()
        if words[main_routed] < n and not spin_until(words, main_routed, n, idle):
            return
        calls.get(t + h)
        words[done] = n
        if calls.ended:  # the master records t + h, then meets the end at its next step
            raise_if_ended(calls.ended)
