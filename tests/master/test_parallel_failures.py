"""Two processes fail as one does: an FMU failing in the worker gives the serial run's one-line
error (and results.csv up to the failure); a worker killed mid-run gives one line naming its
components and the signal, without hanging; after success, failure and Ctrl-C no process, no
temporary file and no shared memory is left.

The toys of tests/corpus: G and I in a loop, F (Faulty) fed by G and put in the worker.
"""

from __future__ import annotations

import faulthandler
import gc
import os
import platform
import signal
import tempfile
from pathlib import Path

import pytest
from corpus.cases import run_command
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toy_faulty import NAN, RAISE, RAISE_AT_INIT
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.errors import Interrupted, StepFailure, VtolCosimError
from vtol_cosim.master.parallel import jacobi as parallel
from vtol_cosim.plan.checks import Override

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="two processes run on x86-64 only"
)
_BEFORE: list[int] = []
HANG_GUARD = 120.0  # s: a test that takes longer has hung; faulthandler then ends the session loudly


@pytest.fixture(autouse=True)
def hang_guard():
    faulthandler.dump_traceback_later(HANG_GUARD, exit=True)
    yield
    faulthandler.cancel_dump_traceback_later()


@pytest.fixture(autouse=True)
def children_before() -> None:
    """The child processes alive before the test (a session may keep some, e.g. multiprocessing's
    resource tracker): only new ones count as left behind."""
    _BEFORE[:] = children()


@pytest.fixture()
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A temporary folder of its own for everything the run unpacks or creates."""
    folder = tmp_path / "tmp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setenv("TMPDIR", str(folder))
    return folder


def children() -> list[int]:
    """Live child processes of this one (from /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == os.getpid() and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def shared_memory_of_ours() -> list[str]:
    """Descriptors and mappings of our shared block still open in this process, and /dev/shm entries."""
    gc.collect()
    links = []
    for fd in Path("/proc/self/fd").iterdir():
        try:
            links.append(os.readlink(fd))
        except OSError:
            pass
    maps = Path("/proc/self/maps").read_text().splitlines()
    shm = [p.name for p in Path("/dev/shm").iterdir()] if Path("/dev/shm").exists() else []
    return [x for x in links + maps + shm if "vtol-cosim-buffers" in x or "vtol_buffers_" in x]


def assert_nothing_left(private_tmp: Path) -> None:
    left = [pid for pid in children() if pid not in _BEFORE]
    assert left == [], [Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ") for pid in left]
    assert list(private_tmp.iterdir()) == []
    assert shared_memory_of_ours() == []


def spec(folder: Path, mode: int, processes: int, **kwargs) -> ScenarioSpec:
    overrides = (Override("F", "mode", mode), Override("F", "t_fail", 0.3))
    return ScenarioSpec(folder, overrides=overrides, processes=processes, worker_components=("F",), **kwargs)


def failure(spec: ScenarioSpec) -> VtolCosimError:
    """The error the run raises, without its traceback (whose frames would keep the run's buffers)."""
    with pytest.raises(VtolCosimError) as error:
        run_scenario(spec)
    return error.value.with_traceback(None)


@pytest.mark.parametrize("mode", [RAISE, NAN, RAISE_AT_INIT], ids=["raises", "nan", "at-init"])
def test_a_worker_fmu_failing_gives_the_serial_message(mode, workspace, private_tmp):  # noqa: F811
    folder = workspace.system()
    serial = failure(spec(folder, mode, 1))
    two = failure(spec(folder, mode, 2))
    assert type(two) is type(serial) and str(two) == str(serial) and "\n" not in str(two)
    assert (two.component, two.call, two.time) == (serial.component, serial.call, serial.time)
    assert_nothing_left(private_tmp)


def test_the_command_line_reports_a_worker_failure_like_a_serial_one(workspace):  # noqa: F811
    folder = workspace.system()

    def run(processes: str) -> tuple[int, str, str]:
        argv = workspace.run(folder, "--set", f"F.mode={RAISE}", "--set", "F.t_fail=0.3")
        argv += ["--processes", processes, "--worker-components", "F"]
        done = run_command(argv)
        return done.returncode, done.stderr, (workspace.out / "results.csv").read_text()

    assert run("2") == run("1")


def test_success_leaves_nothing(workspace, private_tmp):  # noqa: F811
    run = run_scenario(spec(workspace.system(), 0, 2))
    assert run.report.communication_points == 11 and run.report.timings.waiting > 0
    assert_nothing_left(private_tmp)


def test_ctrl_c_mid_run_leaves_nothing(workspace, private_tmp):  # noqa: F811
    def interrupt(t: float) -> None:
        if t >= 2.0:
            raise KeyboardInterrupt

    long = spec(workspace.system(), 0, 2, stop_time=1e3, step_size=1e-3)
    with pytest.raises(Interrupted) as error:
        run_scenario(long, interrupt)
    error.value.with_traceback(None)
    del error
    assert_nothing_left(private_tmp)


def test_a_killed_worker_ends_the_run_in_one_line(workspace, private_tmp, monkeypatch):  # noqa: F811
    started: list[parallel.WorkerProcess] = []
    original = parallel.WorkerProcess.__init__

    def spy(self) -> None:
        original(self)
        started.append(self)

    monkeypatch.setattr(parallel.WorkerProcess, "__init__", spy)

    def kill_at_one_second(t: float) -> None:
        if t >= 1.0 and started[0].process.poll() is None:
            os.kill(started[0].process.pid, signal.SIGKILL)

    long = spec(workspace.system(), 0, 2, stop_time=1e3, step_size=1e-3)
    with pytest.raises(StepFailure) as error:
        run_scenario(long, kill_at_one_second)
    message = str(error.value.with_traceback(None))
    del error
    started.clear()  # the spy's reference would keep the shared block mapped
    assert message.startswith("F: fmi2DoStep at t = ") and "\n" not in message
    assert message.endswith("the worker process stepping them died (killed by SIGKILL)")
    assert_nothing_left(private_tmp)
