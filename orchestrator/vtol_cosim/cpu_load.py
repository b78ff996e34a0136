"""How many CPUs other work keeps busy while this command runs: what `--processes auto` and the
plots' fork go by (two processes that wait on each other at every step on a busy machine run
several times slower than one, and a fork only pays with a CPU to spare).

The 1-minute load average, which they went by before, still holds the command that ran just
before this one (the previous flight of a shell loop or of a benchmark) for a minute after it has
ended: on a free machine every other run then took one process. Measured instead, from the start
of a `CpuWindow` (each command's session starts one first thing) to the question: the CPU time
the whole machine spent (/proc/stat) less what this process and its descendants spent
(/proc/PID/stat), over the time between. Where
that cannot be measured (no /proc, no window, a window too short to tell or too old to be current)
the load average stands in.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

MIN_WINDOW_S = 0.1  # shorter, the 10 ms clock ticks cannot tell a busy CPU from an idle one
MAX_WINDOW_S = 60.0  # longer, the 1-minute load average is as current


@dataclass(frozen=True)
class CpuSample:
    """The machine's busy CPU time and ours (this process and its descendants), in seconds, at `at`."""

    at: float
    machine: float
    own: float


@dataclass(frozen=True)
class Window:
    """CPUs busy on average between two samples: all of them (`machine`), ours (`own`)."""

    seconds: float
    machine: float
    own: float

    @property
    def others(self) -> float:
        """CPUs busy with other work: at least none, at most all of them (a short window's clock
        ticks can count a little more time than it had)."""
        return min(max(0.0, self.machine - self.own), float(os.cpu_count() or 1))


@dataclass(frozen=True)
class CpuWindow:
    """What other work keeps busy, measured from `start` (None: not measured, the load average
    stands in). A `vtol_cosim.Session` owns one: each command measures from its own start."""

    start: CpuSample | None = None

    @classmethod
    def started(cls) -> CpuWindow:
        """A window beginning now."""
        return cls(sample())

    def others_busy(self) -> float:
        """The CPUs busy with other work than ours: over the window (asked sooner than
        `MIN_WINDOW_S` after its start, this waits until then), else the load average (0 where
        neither is known)."""
        first = self.start
        if first is not None and time.monotonic() - first.at <= MAX_WINDOW_S:
            time.sleep(max(0.0, first.at + MIN_WINDOW_S - time.monotonic()))
            now = sample()
            if now is not None:
                return window(first, now).others
        return load_average()


def load_average() -> float:
    """The 1-minute load average (0 where there is none)."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):  # no load average (Windows)
        return 0.0


def window(first: CpuSample, last: CpuSample) -> Window:
    seconds = last.at - first.at
    return Window(seconds, (last.machine - first.machine) / seconds, (last.own - first.own) / seconds)


def sample() -> CpuSample | None:
    """Now's sample; None without /proc (not Linux)."""
    try:
        at = time.monotonic()
        return CpuSample(at, _machine_busy(), _own_busy())
    except (OSError, ValueError, IndexError):
        return None


_TICK = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100


def _machine_busy() -> float:
    """CPU seconds all CPUs spent on anything but idling and waiting for I/O, since boot."""
    with open("/proc/stat") as stat:
        user, nice, system, _idle, _iowait, irq, softirq, steal = map(int, stat.readline().split()[1:9])
    return (user + nice + system + irq + softirq + steal) / _TICK


def _own_busy() -> float:
    """CPU seconds of this process and its descendants, alive or reaped, since each began."""
    total, pending = 0, [os.getpid()]
    while pending:
        pid = pending.pop()
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
            total += sum(map(int, fields[11:15]))  # utime, stime, cutime, cstime
            tasks = Path(f"/proc/{pid}/task").iterdir()
            pending += [int(child) for task in tasks for child in _children(task)]
        except FileNotFoundError:  # ended meanwhile: its time is in its parent's cutime once reaped
            continue
    return total / _TICK


def _children(task: Path) -> list[str]:
    try:
        return (task / "children").read_text().split()
    except FileNotFoundError:
        return []
