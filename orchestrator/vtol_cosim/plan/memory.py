"""Will the results of a run fit in memory? Checked before it flies, with the numbers.

The run keeps every recorded point in memory (the summary, results.mat and the plots need the
whole result): (points) x (1 + recorded columns) doubles, held up to PEAK_COPIES times at once
(the blocks, their join, the result's time and value arrays). A run that would need more than
the memory available now (Linux: MemAvailable) is refused before any FMU is loaded, instead of
being killed hours later or swapping the machine to a halt.
"""

from __future__ import annotations

import os

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.execution import TimeGrid
from vtol_cosim.plan.resolve import Plan

PEAK_COPIES = 3
BYTES_PER_VALUE = 8


def available_memory() -> int | None:
    """Bytes of memory available to a new allocation now, or None where that cannot be told."""
    try:
        with open("/proc/meminfo", encoding="ascii") as meminfo:
            for line in meminfo:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return None


def results_bytes(plan: Plan, grid: TimeGrid) -> int:
    """The peak memory the recorded results of this run take [bytes]."""
    points = grid.steps + 1 + len(plan.events)
    return points * (1 + len(plan.columns)) * BYTES_PER_VALUE * PEAK_COPIES


def check_memory(plan: Plan, grid: TimeGrid, available: int | None = None) -> None:
    """A ConfigurationError, with the numbers, if the results would not fit in memory."""
    available = available_memory() if available is None else available
    need = results_bytes(plan, grid)
    if available is not None and need > available:
        raise ConfigurationError(
            f"{grid.start:g} s to {grid.stop:g} s at a step of {grid.step:g} s records {grid.steps + 1} "
            f"points of {1 + len(plan.columns)} values: about {need / 1e9:.3g} GB of memory, more than "
            f"the {available / 1e9:.3g} GB available; shorten --stop or lengthen --step",
            element="results",
        )
