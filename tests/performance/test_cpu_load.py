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

# burns CPU time, not wall time: however busy the machine, the child spends what the test counts
BURN = "import time\nwhile time.process_time() < {seconds}: pass\n"
TICKS = 0.05  # [CPU s] what /proc's 10 ms clock ticks and the interpreter's exit may leave uncounted


def test_a_child_burning_a_cpu_is_our_own_work():
    """Its 0.5 s of CPU, once it is reaped, are in our own time (and in the machine's)."""
    first = cpu_load.sample()
    subprocess.run([sys.executable, "-c", BURN.format(seconds=0.5)], check=True)
    last = cpu_load.sample()
    own = last.own - first.own
    assert 0.5 - TICKS <= own <= 1.5  # the burn, the interpreter's start-up and ours on top
    assert last.machine - first.machine >= own - TICKS  # ours is part of the machine's


def test_a_process_not_ours_burning_a_cpu_is_other_work():
    """An orphan (its parent, a shell, has exited): not our descendant, so its CPU is others'."""
    first = cpu_load.sample()
    shell = subprocess.run(
        ["sh", "-c", f'"{sys.executable}" -c "$0" >/dev/null 2>&1 & echo $!', BURN.format(seconds=0.5)],
        capture_output=True,
        text=True,
        check=True,
    )
    _wait_gone(int(shell.stdout))
    last = cpu_load.sample()
    own = last.own - first.own
    assert own < 0.4  # the shell, not the orphan
    assert (last.machine - first.machine) - own >= 0.5 - TICKS  # other load on the machine only adds


def test_other_work_is_never_more_than_every_cpu():
    """Over a short window the machine's ticks can count more CPU time than it had (2.06 CPUs of 2):
    other work is then every CPU, no more; and never less than none."""
    cpus = os.cpu_count() or 1
    first = cpu_load.CpuSample(10.0, 100.0, 5.0)
    assert cpu_load.window(first, cpu_load.CpuSample(10.1, 100.0 + 0.1 * (cpus + 0.06), 5.0)).others == cpus
    assert cpu_load.window(first, cpu_load.CpuSample(10.1, 100.0, 5.05)).others == 0.0
    assert 0.0 <= cpu_load.window(first, cpu_load.CpuSample(10.5, 100.3, 5.1)).others == pytest.approx(0.4)


def test_without_a_window_the_load_average_stands_in(monkeypatch):
    monkeypatch.setattr(cpu_load.os, "getloadavg", lambda: (3.25, 0.0, 0.0))
    assert cpu_load.CpuWindow().others_busy() == 3.25
    old = cpu_load.CpuSample(time.monotonic() - 2 * cpu_load.MAX_WINDOW_S, 0.0, 0.0)
    assert cpu_load.CpuWindow(old).others_busy() == 3.25  # too old to be current


def test_with_a_window_the_load_average_is_not_asked(monkeypatch):
    """The load average still holds the command before this one; the window does not. Asked at
    once after the start, the window is first made long enough to tell (the clock's ticks)."""
    monkeypatch.setattr(cpu_load.os, "getloadavg", lambda: pytest.fail("load average asked"))
    start = cpu_load.CpuSample(time.monotonic(), 100.0, 10.0)
    now = cpu_load.CpuSample(start.at + 0.5, 100.9, 10.2)  # the load injected: 0.7 CPU s of others'
    monkeypatch.setattr(cpu_load, "sample", lambda: now)
    assert cpu_load.CpuWindow(start).others_busy() == pytest.approx(1.4)
    assert time.monotonic() - start.at >= cpu_load.MIN_WINDOW_S


def test_the_window_measured_on_this_machine_is_within_its_cpus(monkeypatch):
    monkeypatch.setattr(cpu_load.os, "getloadavg", lambda: pytest.fail("load average asked"))
    assert 0.0 <= cpu_load.CpuWindow.started().others_busy() <= (os.cpu_count() or 1)


def _wait_gone(pid: int) -> None:
    """Until `pid` has ended (a zombie or gone): its 0.5 s of CPU may take long on a busy machine."""
    end = time.monotonic() + 120
    while time.monotonic() < end:
        try:
            with open(f"/proc/{pid}/stat") as stat:
                if stat.read().rpartition(")")[2].split()[0] == "Z":
                    return
        except FileNotFoundError:
            return
        time.sleep(0.05)


def test_each_command_measures_from_its_own_start(monkeypatch):
    """Each command's session starts its own window (cli.main), not the hour-old one of an earlier."""
    from vtol_cosim import cli

    started = []
    monkeypatch.setattr(cli, "_handle", lambda args: started.append(args.session.cpu.start) or 0)
    before = time.monotonic()
    for _ in range(2):
        assert cli.main(["list"]) == 0
    assert before <= started[0].at < started[1].at
