"""Waiting on a counter in shared memory: spin briefly, then yield the CPU, then nap.

A communication step takes tens of microseconds, so a process waiting for its partner spins
(about `SPIN_SECONDS`) to see the counter the moment it moves; after that it calls
`os.sched_yield()` between polls, and after `NAP_AFTER` it sleeps `NAP` between polls, so that a
machine with more busy processes than cores (a campaign, CI) slows down instead of live-locking.
Every `CHECK_EVERY` of waiting it calls `idle()`, which checks the partner is alive.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

SPIN_SECONDS = 50e-6
CHECK_EVERY = 1e-3
NAP_AFTER = 20e-3
NAP = 200e-6


def spin_until(words: memoryview, index: int, n: int, idle: Callable[[], bool]) -> bool:
    """Wait until `words[index] >= n` (True); False as soon as `idle()` says to give up."""
    clock = time.perf_counter
    started = clock()
    spin_end = started + SPIN_SECONDS
    while words[index] < n:
        if clock() > spin_end:
            break
    else:
        return True
    check = clock() + CHECK_EVERY
    yield_cpu, sleep = os.sched_yield, time.sleep
    while words[index] < n:
        now = clock()
        if now >= check:
            if not idle():
                return False
            check = now + CHECK_EVERY
        if now - started > NAP_AFTER:
            sleep(NAP)
        else:
            yield_cpu()
    return True
