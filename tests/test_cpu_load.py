"""What other work keeps the CPUs busy (cpu_load.py): ours is never counted as other work, other
processes' is, and the load average stands in where the window cannot tell."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from vtol_cosim import cpu_load

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc (Linux)")

BURN = "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end: pass\n"


def _window_over(seconds: float) -> cpu_load.Window:
    first = cpu_load.sample()
    time.sleep(seconds)
    return cpu_load.window(first, cpu_load.sample())


def test_a_child_burning_a_cpu_is_our_own_work():
    child = subprocess.Popen([sys.executable, "-c", BURN.format(seconds=1.0)])
    time.sleep(0.2)  # past its start
    measured = _window_over(0.5)
    child.wait()
    assert measured.own == pytest.approx(1.0, abs=0.15)
    assert measured.machine >= measured.own - 0.1  # ours is part of the machine's (within the ticks)


def test_a_process_not_ours_burning_a_cpu_is_other_work():
    """An orphan (its parent, a shell, has exited): not our descendant, so its CPU is others'."""
    shell = subprocess.run(
        ["sh", "-c", f'"{sys.executable}" -c "$0" >/dev/null 2>&1 & echo $!', BURN.format(seconds=1.0)],
        capture_output=True,
        text=True,
        check=True,
    )
    orphan = int(shell.stdout)
    time.sleep(0.2)
    measured = _window_over(0.5)
    assert measured.others >= 0.8  # other load on the machine only adds to it
    assert measured.own < 0.1
    _wait_gone(orphan)


def test_without_a_window_the_load_average_stands_in(monkeypatch):
    monkeypatch.setattr(cpu_load.os, "getloadavg", lambda: (3.25, 0.0, 0.0))
    monkeypatch.setattr(cpu_load, "_start", None)
    assert cpu_load.others_busy() == 3.25
    old = cpu_load.CpuSample(time.monotonic() - 2 * cpu_load.MAX_WINDOW_S, 0.0, 0.0)
    monkeypatch.setattr(cpu_load, "_start", old)  # too old to be current
    assert cpu_load.others_busy() == 3.25


def test_with_a_window_the_load_average_is_not_asked(monkeypatch):
    """The load average still holds the command before this one; the window does not. Asked at
    once after the start, the window is first made long enough to tell (the clock's ticks)."""
    monkeypatch.setattr(cpu_load.os, "getloadavg", lambda: pytest.fail("load average asked"))
    monkeypatch.setattr(cpu_load, "_start", cpu_load.sample())
    busy = cpu_load.others_busy()
    assert time.monotonic() - cpu_load._start.at >= cpu_load.MIN_WINDOW_S
    assert 0.0 <= busy <= len(os.sched_getaffinity(0))


def _wait_gone(pid: int) -> None:
    end = time.monotonic() + 5
    while time.monotonic() < end:
        try:
            with open(f"/proc/{pid}/stat") as stat:
                if stat.read().rpartition(")")[2].split()[0] == "Z":
                    return
        except FileNotFoundError:
            return
        time.sleep(0.05)


def test_each_command_measures_from_its_own_start(monkeypatch):
    monkeypatch.setattr(cpu_load, "_start", cpu_load.CpuSample(time.monotonic() - 3600, 0.0, 0.0))
    cpu_load.start()
    assert time.monotonic() - cpu_load._start.at < 1.0  # not the hour-old window of an earlier command
