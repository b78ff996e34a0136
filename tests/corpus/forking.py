"""What an FMU may do to the process that runs it, as plain functions a campaign's flight process
can be asked to call (campaign/host.py): importable there with tests/ on PYTHONPATH."""

from __future__ import annotations

import os
import time


def fork_and_return() -> int:
    """os.fork(): both the process and its copy return (what an FMU forking in do_step leaves)."""
    return os.fork()


def fork_a_holder_then_die() -> None:
    """A child that sleeps 30 s holding every descriptor (the reply pipe too); the process dies."""
    if os.fork() == 0:
        time.sleep(30)
        os._exit(0)
    os._exit(1)
