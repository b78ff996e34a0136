"""libcosim (the OSP C++ master, through libcosimpy) runs our pythonfmu FMUs (issue 6).

What is shown: one FMU alone with libcosimpy's own API (time in integer nanoseconds); which thread
calls the FMU and why that cannot deadlock (libcosimpy loads libcosimc with ctypes.CDLL, which
releases the GIL around every C call); the cost of libcosim's worker thread; the toy chain from an
SSP against its closed form and against our orchestrator in Jacobi mode.
"""

from __future__ import annotations

import ctypes
import math
import textwrap
import threading

import numpy as np
import pytest
from interop_fmus import toy_ssp
from interop_fmus.fixtures import run_python
from libcosimpy.CosimExecution import CosimExecution  # a test dependency: missing, the tests fail
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
from vtol_cosim.interop import LibcosimError, run_with_libcosim

NS = 1_000_000_000
ONE_WORKER = toy_ssp.SSD
NO_WORKER = toy_ssp.SSD.replace('baseStepSize="0.01"', 'baseStepSize="0.01" numWorkerThreads="0"')


@pytest.fixture()
def chain(toys, tmp_path):
    """The toy chain as .ssp archives: libcosim's default thread pool, and numWorkerThreads="0"."""
    return {
        "one worker": toy_ssp.write_ssp(tmp_path / "one.ssp", toys, ONE_WORKER),
        "no worker": toy_ssp.write_ssp(tmp_path / "none.ssp", toys, NO_WORKER),
    }


def test_libcosimpy_runs_one_pythonfmu_alone(toys):
    """CosimExecution + CosimLocalSlave + last-value observer, step 10 ms = 10_000_000 ns, 1 s:
    the oscillator's exact stepping gives 3 cos(2 t) to rounding (1e-12 m)."""
    execution = CosimExecution.from_step_size(10_000_000)
    slave = CosimLocalSlave(str(toys["InteropOscillator"]), "oscillator")
    index = execution.add_local_slave(slave)
    refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer)
    assert execution.real_initial_value(index, refs["omega"], 2.0)
    assert execution.real_initial_value(index, refs["x0"], 3.0)
    assert execution.simulate_until(1 * NS)
    assert execution.status().current_time == 1 * NS
    x, v = observer.last_real_values(index, [refs["x"], refs["v"]])
    assert math.isclose(x, 3.0 * math.cos(2.0), abs_tol=1e-12)
    assert math.isclose(v, -6.0 * math.sin(2.0), abs_tol=1e-12)


def test_libcosimpy_releases_the_gil_so_pythonfmu_can_take_it_from_a_worker_thread():
    """libcosimc is loaded as a ctypes.CDLL (not a PyDLL): the GIL is released while libcosim steps,
    so pythonfmu's PyGILState_Ensure on libcosim's worker thread gets it."""
    from libcosimpy._internal import libcosimc

    library = libcosimc()
    assert isinstance(library, ctypes.CDLL) and not isinstance(library, ctypes.PyDLL)


def test_stepping_with_the_gil_held_deadlocks_unless_libcosim_has_no_worker_thread(chain):
    """The mechanism behind the previous test, shown: call cosim_execution_step through a PyDLL
    (which keeps the GIL). With the default pool the worker thread waits for the GIL that the
    waiting caller holds: deadlock (killed after 10 s). With numWorkerThreads="0" the FMU runs on
    the caller's thread, which already holds the GIL, and the same call returns."""
    code = textwrap.dedent("""
        import ctypes, sys
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy._internal import libcosimc
        execution = CosimExecution.from_ssp_file(sys.argv[1])
        step = ctypes.PyDLL(libcosimc()._name).cosim_execution_step
        step.argtypes, step.restype = [ctypes.c_void_p, ctypes.c_int64], ctypes.c_int
        print("returned", step(ctypes.cast(execution._CosimExecution__ptr, ctypes.c_void_p), 10), flush=True)
    """)
    import subprocess
    import sys

    with pytest.raises(subprocess.TimeoutExpired):
        subprocess.run(
            [sys.executable, "-c", code, str(chain["one worker"])],
            capture_output=True,
            timeout=10,
            check=False,
        )
    done = subprocess.run(
        [sys.executable, "-c", code, str(chain["no worker"])],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert "returned 0" in done.stdout, done.stderr


def test_fmu_calls_run_on_libcosims_single_worker_thread_or_on_the_caller(chain):
    """On this 2-core machine libcosim's pool has hardware_concurrency - 1 = 1 worker: every FMI call
    of the run comes from that one thread, not the caller's. numWorkerThreads="0" in the OSP
    annotation puts them on the caller's thread. Results are identical to the last bit."""
    import os

    main = threading.get_native_id()
    pooled = run_with_libcosim(chain["one worker"], None, 0.5)
    inline = run_with_libcosim(chain["no worker"], None, 0.5)
    worker_ids = set(pooled["Oscillator.thread_id"])
    assert len(worker_ids) == 1 and main not in worker_ids
    if os.cpu_count() == 2:
        assert set(inline["Oscillator.thread_id"]) == {main}
    columns = [c for c in pooled.columns if not c.endswith("thread_id")]
    assert pooled[columns].equals(inline[columns])


def test_chain_from_ssp_matches_its_closed_form(chain):
    """.ssv and inline parameters (Real, Integer, Boolean), a LinearTransformation, Real and Boolean
    connections, the OSP step: libcosim gives the closed-form Jacobi trajectory (1e-12)."""
    frame = run_with_libcosim(chain["one worker"], None, 1.0)
    reference = toy_ssp.chain_reference(100, 0.01)
    assert np.array_equal(frame["time"], np.arange(101) * 1e7 / NS)
    for column, attribute in (
        ("Oscillator.x", "oscillator_x"),
        ("Gain.y", "gain_y"),
        ("Integrator.x", "integrator_x"),
    ):
        np.testing.assert_allclose(
            frame[column], [getattr(r, attribute) for r in reference], rtol=0, atol=1e-12
        )


def test_our_jacobi_master_and_libcosim_agree_on_the_chain(chain):
    """Same SSP, same step: the orchestrator in Jacobi mode and libcosim give the same outputs at every
    point, initialisation included (Gain.y at t = 0 comes from initialisation-mode values in both):
    1e-12, rounding only."""
    from vtol_cosim.master.execution import Execution, TimeGrid
    from vtol_cosim.outputs.recorders import MemorySink
    from vtol_cosim.plan.resolve import make_plan
    from vtol_cosim.ssp.reader import open_system

    with open_system(chain["one worker"]) as system:
        sink = MemorySink()
        Execution(make_plan(system), TimeGrid(0.0, 2.0, 0.01), "jacobi", [sink]).run()
    ours = sink.result()
    theirs = run_with_libcosim(chain["one worker"], 0.01, 2.0)
    np.testing.assert_allclose(ours.time, theirs["time"], rtol=0, atol=1e-12)
    for column in ("Oscillator.x", "Oscillator.v", "Gain.y", "Integrator.x"):
        np.testing.assert_allclose(ours[column], theirs[column], rtol=0, atol=1e-12, err_msg=column)


def test_runner_refuses_what_would_crash_libcosim(chain, toys, tmp_path):
    """No step and no OSP annotation: libcosimpy would crash the interpreter (segmentation fault,
    shown in a subprocess); the runner says why instead. An explicit step runs it."""
    bare = toy_ssp.write_ssp(tmp_path / "bare.ssp", toys, toy_ssp.SSD.replace(toy_ssp.OSP_STEP, ""))
    with pytest.raises(LibcosimError, match="no osp:FixedStepAlgorithm"):
        run_with_libcosim(bare, None, 1.0)
    assert len(run_with_libcosim(bare, 0.01, 0.1)) == 11
    crash = run_python(
        f"from libcosimpy.CosimExecution import CosimExecution\n"
        f"CosimExecution.from_ssp_file({str(bare)!r}).step(1)"
    )
    assert crash.returncode < 0, "libcosimpy no longer crashes here: the runner's guard may go"


def test_runner_errors_name_the_problem(chain, tmp_path):
    """Bad arguments: one line naming the file or value."""
    with pytest.raises(LibcosimError, match="no such file"):
        run_with_libcosim(tmp_path / "missing.ssp", 0.01, 1.0)
    with pytest.raises(LibcosimError, match="whole number of nanoseconds"):
        run_with_libcosim(chain["one worker"], 1e-10, 1.0)
    with pytest.raises(LibcosimError, match="not a step of"):
        run_with_libcosim(chain["one worker"], 0.01, 0.015)
    with pytest.raises(LibcosimError, match="no Real or Integer output Gain.nope"):
        run_with_libcosim(chain["one worker"], 0.01, 0.1, variables=["Gain.nope"])
