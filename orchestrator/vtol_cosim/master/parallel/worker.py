"""The worker process of the two-process Jacobi.

Run as `python -m vtol_cosim.master.parallel.worker SOCKET_FD PARENT_PID`.

Started fresh by the master (never forked: pythonfmu's embedded interpreter state must not be
copied). It ignores SIGINT and SIGTERM: the master handles them and tells it to stop. It gets
the plan, its share of the components and the shared block over its socket; builds the same
buffers over the block and real `Slave`s for its components; serves the initialisation calls;
then steps its share each time the master lets it (protocol in jacobi.py). It stops when told,
when its socket reaches EOF or when its parent is gone (checked every millisecond while waiting),
and frees its instances on every path; on Linux the kernel kills it when its parent ends, so an
FMU that ignores signals or never returns from a step is not left running after the master.
"""

from __future__ import annotations

import os
import pickle
import signal
import socket
import sys
from contextlib import ExitStack
from multiprocessing.connection import Connection


def main(argv: list[str]) -> int:
    for number in (signal.SIGINT, signal.SIGTERM):
        signal.signal(number, signal.SIG_IGN)
    fd, parent = int(argv[1]), int(argv[2])
    _killed_with_parent()
    if os.getppid() != parent:  # gone before the line above took effect
        return 0
    raw = socket.socket(fileno=fd)
    connection = Connection(os.dup(fd))
    from vtol_cosim.master.parallel.worker_loop import (
        serve,
    )  # the heavy imports (numpy, fmpy) after the signals are ignored

    try:
        message = connection.recv()
        if message[0] != "setup":  # the run ended before it needed us
            return 0
        setup = message[1]
        _, fds, _, _ = socket.recv_fds(raw, 1, 1)
    except (EOFError, OSError):
        return 0
    with ExitStack() as stack:
        serve(connection, pickle.loads(setup["plan"]), setup, fds[0], parent, stack)
    return 0


def _killed_with_parent() -> None:
    """Linux: SIGKILL this process when the master's process ends, however it ends, even while an
    FMU's step here does not return (or an FMU ignores signals): nothing is left running."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    try:
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass  # then the worker ends when it next sees its parent gone (worker_loop.py)


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


if __name__ == "__main__":
    sys.exit(main(sys.argv))
