"""The flight process every campaign flight runs in: fresh, recycled, and isolating crashes."""

from __future__ import annotations

import ctypes
import os
import threading
import time
from pathlib import Path

import pytest
from vtol_cosim.campaign.host import FlightHost, HostDied, HostError


@pytest.fixture()
def host():
    host = FlightHost(recycle_after=2)
    yield host
    host.close()


def test_calls_run_in_a_child_that_is_replaced_after_recycle_after_calls(host):
    pids = [host.call(os.getpid) for _ in range(5)]
    assert os.getpid() not in pids
    assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4]


def test_flight_processes_run_numpy_on_one_thread_unless_told_otherwise(host, monkeypatch):
    """OpenBLAS starts no thread of its own in a flight process (ONE_THREAD); a caller's own setting
    wins. The threads counted are the child's, numpy loaded (a flight process loads it at start)."""
    assert host.call(os.getenv, "OPENBLAS_NUM_THREADS") == "1"
    one = len(host.call(os.listdir, "/proc/self/task"))
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    other = FlightHost()
    try:
        assert other.call(os.getenv, "OPENBLAS_NUM_THREADS") == "2"
        threads = len(other.call(os.listdir, "/proc/self/task"))
        assert threads == one + 1, "OpenBLAS's second thread: the setting reached numpy"
    finally:
        other.close()


def test_a_crash_takes_only_the_flight_process(host):
    """A native crash (SIGSEGV from reading address 0) and an exit end the call, not the host."""
    first = host.call(os.getpid)
    with pytest.raises(HostDied, match="killed by SIGSEGV"):
        host.call(ctypes.string_at, 0)
    with pytest.raises(HostDied, match="exit code 3"):
        host.call(os._exit, 3)
    assert host.call(os.getpid) not in (first, None)


def test_exceptions_come_back_as_one_line_and_prints_do_not_corrupt_replies(host):
    with pytest.raises(HostError, match="ValueError: invalid literal for int"):
        host.call(int, "seven")
    assert host.call(print, "stray output goes to stderr") is None
    assert host.call(sum, (1, 2, 3)) == 6


def test_an_interrupted_call_ends_at_once_and_the_host_takes_no_more(host):
    """SIGINT to the child during a 60 s sleep: the call ends with the signal, not with the sleep."""
    host.call(os.getpid)
    threading.Timer(0.5, host.interrupt).start()
    started = time.monotonic()
    with pytest.raises(HostDied, match="exit code 130"):
        host.call(time.sleep, 60)
    assert time.monotonic() - started < 60, "the call waited for the sleep instead of the signal"
    with pytest.raises(HostDied, match="stopped"):
        host.call(os.getpid)


def test_a_flight_process_whose_parent_is_killed_ends_mid_flight(tmp_path):
    """SIGKILL the process that owns the host while the host is in a long call: the flight process
    leaves within seconds instead of flying on for nobody, and removes its private TMPDIR."""
    import signal
    import subprocess
    import sys

    script = (
        "import sys, threading, time\n"
        "from vtol_cosim.campaign.host import FlightHost\n"
        "host = FlightHost()\n"
        "import os, tempfile\n"
        "print(host.call(os.getpid), host.call(tempfile.gettempdir), flush=True)\n"
        "threading.Thread(target=host.call, args=(time.sleep, 600), daemon=True).start()\n"
        "time.sleep(600)\n"
    )
    owner = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    pid, folder = owner.stdout.readline().split()
    child = int(pid)
    assert Path(folder).is_dir()
    time.sleep(0.5)  # the long call has started
    os.kill(owner.pid, signal.SIGKILL)
    owner.wait()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            os.kill(child, 0)
        except ProcessLookupError:
            assert not Path(folder).exists()
            return
        time.sleep(0.1)
    os.kill(child, signal.SIGKILL)
    pytest.fail("the flight process outlived its parent")
