"""An FMU that fails mid-run stops the run with one line naming component, call and time (and the
variable for a non-finite output); results.csv keeps every step before it, summary.json records it,
and every FMU instance is freed - except after fmi2Fatal, after which FMI 2.0 forbids any call.

The Python toy (Faulty, a VtolSlave) raises, discards or outputs NaN; the C toy (CFault) returns
the statuses a pythonfmu FMU cannot (fmi2Error, fmi2Fatal) and records its own instantiate,
terminate and free calls in the file CFAULT_LOG names.
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest
from corpus.cases import BASE_SSD, changed, run_command
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toy_faulty import NAN, RAISE, RAISE_AT_INIT
from corpus.toys import HAVE_GCC, free_log
from fmpy import platform, sharedLibraryExtension
from fmpy.fmi2 import FMU2Slave
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_RUN_FAILED, FmuError, StepFailure
from vtol_cosim.plan.checks import Override

H = 0.1  # communication step of the base system [s]; it fails from the step that starts at 0.3 s
BEFORE_FAILURE = [0.0, 0.1, 0.2, 0.3]  # the points recorded before a failure in the step from 0.3 s
needs_gcc = pytest.mark.skipif(not HAVE_GCC, reason="CFault is compiled with gcc")


@pytest.fixture()
def lifecycle(monkeypatch):
    """Instance names passed to fmpy's instantiate and freeInstance, in order (a spy, calls go through)."""
    calls: dict[str, list[str]] = {"instantiate": [], "free": []}
    instantiate, free = FMU2Slave.instantiate, FMU2Slave.freeInstance

    def spy_instantiate(self, *args, **kwargs):
        calls["instantiate"].append(self.instanceName)
        return instantiate(self, *args, **kwargs)

    def spy_free(self):
        calls["free"].append(self.instanceName)
        return free(self)

    monkeypatch.setattr(FMU2Slave, "instantiate", spy_instantiate)
    monkeypatch.setattr(FMU2Slave, "freeInstance", spy_free)
    return calls


@pytest.fixture()
def cfault_log(tmp_path, monkeypatch):
    """The file CFault records its instantiate, terminate and free calls in."""
    log = tmp_path / "cfault.log"
    monkeypatch.setenv("CFAULT_LOG", str(log))
    return log


def run_cli(workspace, capsys, fmu: str, mode: int, *options: str):  # noqa: F811
    """Run the base system with component F from `fmu` failing in `mode` from t = 0.3 s."""
    folder = workspace.system(changed(BASE_SSD, 'source="Faulty.fmu"', f'source="{fmu}.fmu"'))
    if fmu == "CFault":
        workspace.write(folder / "CFault.fmu", (workspace.fmu_dir / "CFault.fmu").read_bytes())
    code = main(workspace.run(folder, "--set", f"F.mode={mode}", "--set", "F.t_fail=0.3", *options))
    err = capsys.readouterr().err.strip()
    csv = pd.read_csv(workspace.out / "results.csv")
    summary = json.loads((workspace.out / "summary.json").read_text())
    return code, err, csv, summary


def assert_failure_recorded(code, err, csv, summary, times, words):
    assert code == EXIT_RUN_FAILED, err
    assert len(err.splitlines()) == 1 and err.startswith("vtol-cosim: error: F: ") and "Traceback" not in err
    assert all(w in err for w in words), err
    assert list(csv["time"]) == pytest.approx(times, abs=1e-12)  # every point before the failure
    assert csv.notna().all().all()  # and each complete
    assert summary["failure"] == err.removeprefix("vtol-cosim: error: ")
    assert summary["component"] == "F" and summary["communication_points"] == len(times)


@pytest.mark.parametrize(
    "mode, times, words",
    [
        (RAISE, BEFORE_FAILURE, ("fmi2DoStep at t = 0.3 s", "F broke down on purpose")),
        (NAN, BEFORE_FAILURE, ("fmi2GetReal at t = 0.4 s", "output 'y' is nan")),
        (RAISE_AT_INIT, [], ("fmi2ExitInitializationMode at t = 0 s", "cannot initialise")),
    ],
    ids=["raises", "outputs-nan", "raises-at-init"],
)
def test_a_python_fmu_failing_mid_run(mode, times, words, workspace, capsys, lifecycle):  # noqa: F811
    code, err, csv, summary = run_cli(workspace, capsys, "Faulty", mode)
    assert_failure_recorded(code, err, csv, summary, times, words)
    assert sorted(lifecycle["free"]) == sorted(lifecycle["instantiate"]) == ["F", "G", "I"]


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_the_error_names_component_variable_and_time(algorithm, workspace):  # noqa: F811
    folder = workspace.system()
    spec = ScenarioSpec(
        folder, overrides=(Override("F", "mode", NAN), Override("F", "t_fail", 0.3)), algorithm=algorithm
    )
    with pytest.raises(StepFailure) as error:
        run_scenario(spec)
    assert (error.value.component, error.value.call, error.value.time) == ("F", "fmi2GetReal", 0.4)
    assert "output 'y' is nan" in str(error.value)


@needs_gcc
@pytest.mark.parametrize(
    "mode, times, words",
    [
        (1, BEFORE_FAILURE, ("fmi2DoStep at t = 0.3 s", "returned error", "CFault refuses the step")),
        (2, BEFORE_FAILURE, ("fmi2DoStep at t = 0.3 s", "returned discard", "CFault discards the step")),
        (3, BEFORE_FAILURE, ("fmi2DoStep at t = 0.3 s", "returned fatal", "beyond repair")),
        (4, BEFORE_FAILURE, ("fmi2GetReal at t = 0.4 s", "returned error", "cannot tell its outputs")),
        (5, BEFORE_FAILURE, ("fmi2GetReal at t = 0.4 s", "output 'y' is nan")),
        (6, [], ("fmi2EnterInitializationMode at t = 0 s", "returned error", "refuses to initialise")),
    ],
    ids=["error", "discard", "fatal", "get-error", "nan", "init-error"],
)
def test_c_fmu_statuses(mode, times, words, workspace, capsys, lifecycle, cfault_log):  # noqa: F811
    """fmi2Error, fmi2Discard and fmi2Fatal from doStep, fmi2Error from fmi2GetReal and at init, NaN."""
    code, err, csv, summary = run_cli(workspace, capsys, "CFault", mode)
    assert_failure_recorded(code, err, csv, summary, times, words)
    events = free_log(cfault_log)
    assert events["instantiate"] == ["F"]
    if mode == 3:  # fmi2Fatal: "it is not possible to call any other function for any of the FMU instances"
        assert "free" not in events and "terminate" not in events
    else:
        assert events["free"] == ["F"]
    assert sorted(lifecycle["free"]) == sorted(n for n in lifecycle["instantiate"] if n != "F" or mode != 3)


@needs_gcc
@pytest.mark.parametrize("mode", [1, 4], ids=["doStep-error", "getReal-error"])
def test_after_fmi2error_the_instance_is_freed_without_terminate(mode, workspace, capsys, cfault_log):  # noqa: F811
    """FMI 2.0 (2.1.3, fmi2Error): "the simulation cannot be continued ... fmi2FreeInstance or fmi2Reset
    must be called afterwards"; in the state machine, state Error allows only these (and getters for
    debugging), not fmi2Terminate. After fmi2Discard, fmi2Terminate is allowed (the test above)."""
    code, *_ = run_cli(workspace, capsys, "CFault", mode)
    assert code == EXIT_RUN_FAILED
    events = free_log(cfault_log)
    assert events.get("free") == ["F"] and "terminate" not in events


def test_an_fmu_that_cannot_be_loaded_is_an_fmu_error_and_later_runs_still_work(workspace, monkeypatch):  # noqa: F811
    """A modelDescription that validates but whose binary is no library: fmi2Instantiate fails, named.

    fmpy changes into the FMU's binaries folder to load it and stays there when loading fails; the
    folder is then removed with the FMU's files. The run restores the working directory, so the
    failure's outputs go to the relative --out given and the next run in the process still works.
    """
    good = workspace.system()
    broken = workspace.system(name="broken")
    binary = f"binaries/{platform}/Gain{sharedLibraryExtension}"
    workspace.write(broken / "Gain.fmu", workspace.fmu("Gain", {binary: b"not a shared library"}))
    monkeypatch.chdir(workspace.root)
    with pytest.raises(FmuError) as error:
        run_scenario(ScenarioSpec(broken, out_dir=Path("relative-out")))
    assert (error.value.component, error.value.call) == ("G", "fmi2Instantiate")
    assert Path.cwd() == workspace.root
    assert (
        "fmi2Instantiate"
        in json.loads((workspace.root / "relative-out" / "summary.json").read_text())["failure"]
    )
    assert run_scenario(ScenarioSpec(good)).report.communication_points == 11


@pytest.mark.parametrize("mode, words", [(RAISE, "F broke down on purpose"), (NAN, "output 'y' is nan")])
def test_the_installed_command_reports_a_failing_fmu_in_one_line(mode, words, workspace):  # noqa: F811
    argv = workspace.run(workspace.system(), "--set", f"F.mode={mode}", "--set", "F.t_fail=0.3")
    done = run_command(argv)
    assert done.returncode == EXIT_RUN_FAILED
    assert (
        done.stderr.count("\n") == 1
        and done.stderr.startswith("vtol-cosim: error: F: ")
        and words in done.stderr
    )
