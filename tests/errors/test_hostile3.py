"""Hostile inputs, round three (issue 27): the environment, FMUs that fork or exit, edges of events.

What the one-line refusals of tests/corpus cannot show: a closed stderr, a deleted working
directory, a stdout whose reader has gone, an FMU that forks or ends the process, a release time
one ulp off the grid, and output names that need quoting. Checkpoint files as untrusted input
and the checks of --checkpoint-out: tests/master/test_checkpoint_hostile.py.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from corpus.cases import BASE_SSD, BASE_SSV, run_command
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toys import HAVE_GCC
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT, EXIT_RUN_FAILED

ROWS = 11  # the base system: t = 0, 0.1, ..., 1
COMMAND = f"{sys.executable} -m vtol_cosim.cli"
IN_THE_WORKER = ("--processes", "2", "--worker-components", "F")
needs_gcc = pytest.mark.skipif(not HAVE_GCC, reason="CFault is compiled with gcc")


def _shell(script: str, cwd, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        ["sh", "-c", script], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )


# -- the environment ----------------------------------------------------------------------------
def test_a_closed_stderr_does_not_stop_a_run(workspace):  # noqa: F811
    """`2>&-`: the run flies (no progress bar asks a missing stderr `isatty()`), and no file the run
    opens takes the number 2 (an FMU's stderr would write into it): results.csv is only rows."""
    folder = workspace.system()
    done = _shell(f"{COMMAND} run {folder} --out {workspace.out} --set F.talk=1 2>&-", workspace.root)
    assert done.returncode == 0, done.stdout
    lines = (workspace.out / "results.csv").read_text().splitlines()
    assert len(lines) == 1 + ROWS and lines[0].startswith("time,")


def test_a_deleted_working_directory_is_named(workspace):  # noqa: F811
    folder = workspace.system()
    script = f"mkdir gone && cd gone && rmdir ../gone && {COMMAND} run {folder} --out {workspace.out}"
    done = _shell(script, workspace.root)
    assert done.returncode == EXIT_BAD_INPUT
    assert done.stderr.strip() == (
        "vtol-cosim: error: the working directory: no longer exists (it was deleted or moved away): "
        "change to an existing folder and run again"
    )
    assert not workspace.out.exists()


def test_a_listing_piped_into_head_ends_quietly(workspace):  # noqa: F811
    done = _shell(f"{COMMAND} list | head -1", workspace.root)
    assert done.returncode == 0 and done.stderr == "", done.stderr
    assert len(done.stdout.splitlines()) == 1


def test_a_closed_stdout_from_the_start_is_no_error(workspace):  # noqa: F811
    done = _shell(f"{COMMAND} list >&-", workspace.root)
    assert done.returncode == 0 and done.stderr == "", done.stderr


def test_a_campaign_piped_into_head_flies_every_flight(workspace, scenario_archive):  # noqa: F811
    import pandas as pd

    out = workspace.root / "camp"
    script = f"{COMMAND} campaign calm --runs 3 --stop 0.5 --workers 1 --out {out} | head -1"
    done = _shell(script, workspace.root, timeout=300)
    assert "Broken pipe" not in done.stderr and "Traceback" not in done.stderr, done.stderr
    rows = pd.read_parquet(out / "runs.parquet")
    assert list(rows["status"]) == ["ok"] * 3


def test_numbers_of_the_build_command_are_ascii_too(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["build", "--fmi-version", "٢"])
    assert exit_.value.code == EXIT_BAD_INPUT
    assert "invalid int value: '٢' (ASCII digits only, no '_')" in capsys.readouterr().err


# -- FMUs that fork or end the process -----------------------------------------------------------
def _rows(path) -> list[float]:
    return [float(line.split(",")[0]) for line in path.read_text().splitlines()[1:]]


@pytest.mark.parametrize("processes", ["1", "2"])
def test_an_fmu_that_forks_in_a_step_leaves_every_row_once(workspace, processes):  # noqa: F811
    """Faulty forks at 0.3 s; its copy of the flight (or of the worker) ends before it records or
    answers anything: 11 rows, each time once, exit 0."""
    options = ["--set", "F.process=1", "--set", "F.t_fail=0.3", "--processes", processes]
    if processes == "2":
        options += ["--worker-components", "F"]
    done = run_command(workspace.run(workspace.system(), *options))
    assert done.returncode == 0, done.stderr
    assert _rows(workspace.out / "results.csv") == pytest.approx([k / 10 for k in range(ROWS)])


@pytest.mark.parametrize(
    "process, call", [("2", "os._exit(0)"), ("6", "os.execv('/bin/true', ...)"), ("7", "os._exit(0)")]
)
def test_an_fmu_that_ends_the_process_fails_the_run_with_its_rows_kept(workspace, process, call):  # noqa: F811
    """os._exit(0) (or os.execv) inside do_step at 0.3 s: refused, the step fails, exit 1 with
    the line saying so, the rows up to 0.3 s kept and summary.json saying why."""
    done = run_command(
        workspace.run(workspace.system(), "--set", f"F.process={process}", "--set", "F.t_fail=0.3")
    )
    assert done.returncode == EXIT_RUN_FAILED
    assert done.stderr.count("\n") == 1 and f"{call} called inside an FMU: refused" in done.stderr
    assert _rows(workspace.out / "results.csv") == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert call in json.loads((workspace.out / "summary.json").read_text())["failure"]


def test_an_fmu_calling_sys_exit_fails_the_run_with_its_rows_kept(workspace):  # noqa: F811
    """sys.exit(0) inside do_step: SystemExit reaches pythonfmu, which reports fmi2Fatal: exit 1."""
    done = run_command(workspace.run(workspace.system(), "--set", "F.process=5", "--set", "F.t_fail=0.3"))
    assert done.returncode == EXIT_RUN_FAILED and "SystemExit(0)" in done.stderr
    assert _rows(workspace.out / "results.csv") == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_an_fmu_that_ends_the_worker_process_fails_the_run_with_its_rows_kept(workspace):  # noqa: F811
    options = ["--set", "F.process=2", "--set", "F.t_fail=0.3", *IN_THE_WORKER]
    done = run_command(workspace.run(workspace.system(), *options))
    assert done.returncode == EXIT_RUN_FAILED and "died (exit code 0)" in done.stderr
    assert _rows(workspace.out / "results.csv") == pytest.approx([0.0, 0.1, 0.2, 0.3])


def _cfault_system(workspace):  # noqa: F811
    """The base system with component F the C toy (CFault, cfault.c)."""
    folder = workspace.system(BASE_SSD.replace('source="Faulty.fmu"', 'source="CFault.fmu"'))
    shutil.copy(workspace.fmu_dir / "CFault.fmu", folder / "CFault.fmu")
    return folder


@needs_gcc
@pytest.mark.parametrize("stop", ["1", "300"], ids=["rows-in-the-run", "rows-in-the-writer-process"])
@pytest.mark.parametrize("mode, status", [(8, 0), (9, 7)], ids=["exit(0)", "exit(7)-in-a-thread"])
def test_a_c_fmu_calling_exit_fails_the_run_with_its_rows_kept(workspace, mode, status, stop):  # noqa: F811
    """A C FMU calling exit() in fmi2DoStep (through fmpy, the GIL released), from the flying
    thread or one it starts: the C-level exit handler keeps every row and summary.json, and the
    process ends with exit 1 and the line, not with the FMU's status."""
    t_fail = float(stop) * 0.3
    options = ["--stop", stop, "--set", f"F.mode={mode}", "--set", f"F.t_fail={t_fail}"]
    done = run_command(workspace.run(_cfault_system(workspace), *options))
    assert done.returncode == EXIT_RUN_FAILED, done.stderr
    line = f"exit({status}) called by an FMU's native code after t = {t_fail:.9g} s: refused"
    assert done.stderr.count("\n") == 1 and line in done.stderr
    times = _rows(workspace.out / "results.csv")
    assert times == pytest.approx([k / 10 for k in range(round(t_fail * 10) + 1)])
    assert line in json.loads((workspace.out / "summary.json").read_text())["failure"]


_EXIT_IN_A_FLIGHT = """
import ctypes, sys
from pathlib import Path
from vtol_cosim.api import ScenarioSpec, run_scenario

def progress(t):
    if t >= 1.0:
        ctypes.CDLL(None).exit(5)  # the C library's exit, as an FMU's native code would call it

run_scenario(ScenarioSpec(Path(sys.argv[1]), out_dir=Path(sys.argv[2]), stop_time=3.0), progress)
"""


def test_a_flight_ended_by_a_c_exit_keeps_its_figures(scenario_archive, tmp_path):
    """exit(5) in the C library while a flight flies (here from the progress callback, in the
    flying thread): exit 1, and summary.json is the flight's summary of the points so far with the
    failure set, as for any failed flight."""
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-c", _EXIT_IN_A_FLIGHT, str(scenario_archive("calm")), str(out)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert done.returncode == EXIT_RUN_FAILED, done.stderr
    assert "exit(5) called by an FMU's native code after t = 1 s" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert "exit(5)" in summary["failure"] and summary["scenario"] == "calm"
    assert _rows(out / "results.csv")[-1] == pytest.approx(1.0)


_FLIGHT_IN_A_DAEMON_THREAD = """
import threading, time
from vtol_cosim.master.process_guard import native_exits_caught

def fly():
    with native_exits_caught(lambda status: print("caught", status, flush=True)):
        time.sleep(30)

threading.Thread(target=fly, daemon=True).start()
time.sleep(0.3)
"""


def test_the_exit_handler_is_gone_before_the_interpreter_finalises():
    """The interpreter's own exit while a flight's handler is armed in a daemon thread: the handler
    is removed as finalisation begins (called after it, the ctypes callback crashed: exit 139)."""
    done = subprocess.run(
        [sys.executable, "-c", _FLIGHT_IN_A_DAEMON_THREAD],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0 and done.stdout == "", (done.returncode, done.stderr)


@needs_gcc
def test_a_c_fmu_calling_underscore_exit_leaves_a_folder_that_says_the_run_did_not_end(workspace):  # noqa: F811
    """_exit(0) runs no handler: the exit status is the FMU's (0), but summary.json, written
    before the flight and replaced only by a run that ended, says so; results.csv ends on a
    complete row (what the CSV writer process had been sent: whole blocks of 1024 rows)."""
    options = ["--stop", "300", "--set", "F.mode=10", "--set", "F.t_fail=150"]
    done = run_command(workspace.run(_cfault_system(workspace), *options))
    assert done.returncode == 0 and done.stderr == ""
    summary = json.loads((workspace.out / "summary.json").read_text())
    assert summary["type"] == "Unfinished" and "the run did not end" in summary["failure"]
    times = _rows(workspace.out / "results.csv")
    assert len(times) == 1024 and times == pytest.approx([k / 10 for k in range(1024)])


@needs_gcc
@pytest.mark.parametrize("installed", [False, True], ids=["python-m", "console-script"])
def test_an_exit_handler_of_a_c_fmu_cannot_change_the_exit_status(workspace, installed):  # noqa: F811
    """CFault registers a C exit handler calling _exit(0), then fails its step: the run still ends
    with exit 1 (the command's own handlers, registered last, run first at exit)."""
    script = Path(sys.executable).parent / "vtol-cosim"
    if installed and not (script.exists() and "import command" in script.read_text(errors="replace")):
        pytest.skip("no vtol-cosim script of cli:command beside this interpreter (pip install -e . again)")
    program = [str(script)] if installed else COMMAND.split()
    argv = workspace.run(_cfault_system(workspace), "--set", "F.mode=11", "--set", "F.t_fail=0.3")
    done = subprocess.run([*program, *argv], capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == EXIT_RUN_FAILED, done.stderr
    assert "CFault refuses the step (mode 11)" in done.stderr


@needs_gcc
@pytest.mark.parametrize("mode", [8, 10], ids=["exit(0)", "_exit(0)"])
def test_a_c_fmu_ending_the_worker_process_fails_the_run_with_its_rows_kept(workspace, mode):  # noqa: F811
    """In the worker process (--processes 2) even _exit(0) is seen: the master reports it died."""
    options = ["--set", f"F.mode={mode}", "--set", "F.t_fail=0.3", *IN_THE_WORKER]
    done = run_command(workspace.run(_cfault_system(workspace), *options))
    assert done.returncode == EXIT_RUN_FAILED and "died (exit code 0)" in done.stderr
    assert _rows(workspace.out / "results.csv") == pytest.approx([0.0, 0.1, 0.2, 0.3])


def test_a_run_that_ends_leaves_no_mark_of_an_unfinished_one(workspace):  # noqa: F811
    """The base system is no flight: a run that ends writes no summary.json (the mark is gone)."""
    done = run_command(workspace.run(workspace.system()))
    assert done.returncode == 0, done.stderr
    assert not (workspace.out / "summary.json").exists() and (workspace.out / "results.csv").exists()


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        found += [int(p) for p in (task / "children").read_text().split()]
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG and /proc")
def test_a_worker_whose_fmu_ignores_sigterm_ends_with_the_master(workspace):  # noqa: F811
    """The worker's FMU ignores SIGTERM and sleeps 30 s in a step; SIGTERM to the master: exit 143
    after a second, and the kernel ends the worker with it (nothing is left running)."""
    options = ["--set", "F.process=4", "--set", "F.t_fail=0.3", *IN_THE_WORKER]
    argv = [sys.executable, "-m", "vtol_cosim.cli", *workspace.run(workspace.system(), *options)]
    master = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not (workspace.out / "results.csv").exists():
        time.sleep(0.1)
    time.sleep(2.0)  # inside the sleeping step
    workers = _children(master.pid)
    assert workers, "no worker process"
    master.send_signal(signal.SIGTERM)
    assert master.wait(timeout=30) == 143
    time.sleep(1.0)
    alive = [w for w in workers if Path(f"/proc/{w}").exists() and "Z" not in _state(w)]
    assert alive == []
    assert _rows(workspace.out / "results.csv") == pytest.approx([0.0, 0.1, 0.2, 0.3])


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


@pytest.fixture
def flight_host(monkeypatch):
    from vtol_cosim.campaign.host import FlightHost

    monkeypatch.setenv("PYTHONPATH", str(Path(__file__).parents[1]))
    host = FlightHost()
    yield host
    host.close()


def test_a_copy_of_the_flight_process_answers_nothing(flight_host):
    """A fork in a flight (both return): only the flight's own process answers, so the next call
    gets its own answer, not the copy's (a campaign recorded flight 0 twice, flight 1 never)."""
    from corpus.forking import fork_and_return

    assert flight_host.call(fork_and_return) > 0  # the process's answer: the copy's pid
    assert flight_host.call(os.getpid) == flight_host.pid


def test_a_forked_process_holding_the_reply_pipe_does_not_stall_the_campaign(flight_host):
    """The flight process dies, leaving a child that holds its reply pipe for 30 s: the call ends
    within seconds (the child is killed with its process group), and the next call is answered."""
    from corpus.forking import fork_a_holder_then_die
    from vtol_cosim.campaign.host import HostDied

    started = time.monotonic()
    with pytest.raises(HostDied):
        flight_host.call(fork_a_holder_then_die)
    assert time.monotonic() - started < 10
    assert flight_host.call(os.getpid) == flight_host.pid


# -- output names and scale ----------------------------------------------------------------------
def test_an_output_name_with_a_comma_and_a_quote_is_quoted_in_the_csv_header(workspace):  # noqa: F811
    """FMI 2.0 allows any name: `y,"z` goes into results.csv quoted as RFC 4180 says (the header
    parses back to the names), and into results.mat as a valid MATLAB field (`y__z`)."""
    import csv

    from vtol_cosim.outputs.mat_file import read_mat

    name = 'y,"z'
    description = workspace.model_description("Gain").replace('name="y"', 'name="y,&quot;z"', 1)
    folder = workspace.system(
        BASE_SSD.replace('startElement="G" startConnector="y"', 'startElement="G" startConnector="y,&quot;z"')
        .replace('<ssd:Connector name="y" kind="output"><ssc:Real unit="m/s"/>',
                 '<ssd:Connector name="y,&quot;z" kind="output"><ssc:Real unit="m/s"/>', 1)
    )  # fmt: skip
    workspace.write(
        folder / "Gain.fmu", workspace.fmu("Gain", {"modelDescription.xml": description.encode()})
    )
    assert main(workspace.run(folder)) == 0
    with open(workspace.out / "results.csv", newline="") as stream:
        rows = list(csv.reader(stream))
    assert f"G.{name}" in rows[0] and len(rows[0]) == len(rows[1]) and len(rows) == 1 + ROWS
    assert "G.y__z" in read_mat(workspace.out / "results.mat").columns


# -- release and branching edges -----------------------------------------------------------------
def test_a_release_one_ulp_after_a_grid_point_is_summarised_where_it_acts(scenario_archive, tmp_path):
    """The stores leave at the first communication point at or after their time, to the FMU's
    tolerance: a release at 0.5 s + 1 ulp acts at 0.5 s, and the summary says 40.47 -> 32.47 kg
    there, as for a release at 0.5 s (it said 32.47 -> 32.47)."""
    import math

    from vtol_cosim.api import ScenarioSpec, run_scenario
    from vtol_cosim.plan.checks import Override

    archive = scenario_archive("simultaneous")
    masses = []
    for t in (0.5, math.nextafter(0.5, 1.0)):
        overrides = (
            Override("PayloadRelease", "t_release_right", t),
            Override("PayloadRelease", "t_release_left", t),
        )
        run = run_scenario(ScenarioSpec(archive, stop_time=1.0, overrides=overrides))
        masses.append([(r.mass_before, r.mass_after) for r in run.summary.releases])
    assert masses[0] == masses[1] and masses[0][0][0] > masses[0][0][1]


def test_a_branching_campaign_with_releases_after_the_stop_flies_them_all(workspace):  # noqa: F811
    """Release times after --stop do not happen in the run: no prefix ends there, every row ok."""
    import pandas as pd

    out = workspace.root / "camp"
    argv = ["campaign", "simultaneous", "--runs", "1", "--branch", "--stop", "1", "--workers", "1"]
    argv += ["--out", str(out), "--vary", "PayloadRelease.t_release_left=5,10,0.5"]
    assert main(argv) == 0
    assert list(pd.read_parquet(out / "runs.parquet")["status"]) == ["ok"] * 3


def test_an_ssv_of_thousands_of_unknown_names_is_summarised(workspace):  # noqa: F811
    """Each unknown name is a warning (SSP 1.0: ignored); a run prints 20 and counts the rest,
    and its one-line messages stay short whatever a value holds."""
    unknown = "".join(
        f'<ssv:Parameter name="nope{k}"><ssv:Real value="1"/></ssv:Parameter>' for k in range(20_000)
    )
    ssv = BASE_SSV.replace("</ssv:Parameters>", unknown + "</ssv:Parameters>")
    done = run_command(workspace.run(workspace.system(ssv=ssv)), timeout=300)
    assert done.returncode == 0, done.stderr[-500:]
    lines = done.stderr.splitlines()
    assert (
        len(lines) == 21
        and lines[-1] == "warning: ... and 19980 more warnings (`vtol-cosim validate` lists them all)"
    )


def test_a_duplicate_among_many_names_is_found_in_linear_time():
    """The duplicate check of parameter sets and connectors: 200 000 names, the twin last."""
    from vtol_cosim.ssp.reader import _second_of_a_name

    names = [f"p{k}" for k in range(200_000)] + ["p7"]
    assert _second_of_a_name(list(range(len(names))), names) == 200_000


def test_a_value_of_200_000_digits_is_not_echoed_whole(workspace, capsys):  # noqa: F811
    digits = "1" * 200_000
    ssv = BASE_SSV.replace('<ssv:Real value="1"/>', f'<ssv:Real value="{digits}"/>')
    assert main(workspace.run(workspace.system(ssv=ssv))) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and len(err) <= 2000 and "characters left out" in err
    assert err.startswith("vtol-cosim: error:") and "I.ssv" in err


# -- decided: what a modelDescription may not say --------------------------------------------------
@pytest.fixture(scope="module")
def ctoys(tmp_path_factory):
    from corpus.cversions import build_ctoy
    from corpus.toys import HAVE_GCC

    if not HAVE_GCC:
        pytest.skip("CToy is compiled with gcc")
    folder = tmp_path_factory.mktemp("ctoys")
    return {version: build_ctoy(folder, version) for version in (2, 3)}


def _doctored(fmu: Path, folder: Path, old: str, new: str) -> Path:
    import zipfile

    with zipfile.ZipFile(fmu) as source:
        entries = [(i.filename, source.read(i)) for i in source.infolist()]
    text = dict(entries)["modelDescription.xml"].decode()
    assert old in text
    path = folder / fmu.name
    with zipfile.ZipFile(path, "w") as target:
        for name, data in entries:
            target.writestr(
                name, text.replace(old, new, 1).encode() if name == "modelDescription.xml" else data
            )
    return path


@pytest.mark.parametrize(
    "version, old, new, words",
    [
        (3, 'name="v" valueReference="1"', 'name="v" valueReference="0"',
         "variables 'u' and 'v' have one value reference 0 (FMI 3.0"),
        (3, '<Output valueReference="4"/>', '<Output valueReference="3333"/>',
         "value reference 3333 is referred to (in ModelStructure, a dimension or a clock) but no variable"),
        (2, '<Real start="1"/>', '<Real start="1" min="5" max="1"/>', "'k': its min 5 is above its max 1"),
        (3, 'name="k" valueReference="2" causality="parameter" variability="fixed" start="1"',
         'name="k" valueReference="2" causality="parameter" variability="fixed" start="1" min="5" max="1"',
         "variable 'k': its min 5 is above its max 1"),
    ],
)  # fmt: skip
def test_what_a_model_description_may_not_say_is_refused_naming_it(ctoys, tmp_path, version, old, new, words):
    from vtol_cosim.errors import ConfigurationError
    from vtol_cosim.plan.model_description import read_fmu_info

    fmu = _doctored(ctoys[version], tmp_path, old, new)
    with pytest.raises(ConfigurationError) as error:
        read_fmu_info(fmu)
    assert words in str(error.value) and str(error.value).startswith(str(fmu))


def test_fmi2_aliases_share_a_value_reference(ctoys, tmp_path):
    """FMI 2.0: variables of one type may share a value reference (aliases): accepted."""
    from vtol_cosim.plan.model_description import read_fmu_info

    fmu = _doctored(ctoys[2], tmp_path, 'name="v" valueReference="1"', 'name="v" valueReference="0"')
    assert read_fmu_info(fmu).variables["v"].valueReference == 0


def test_a_campaign_out_near_path_max_is_refused_before_it_flies(tmp_path, capsys):
    base = f"{tmp_path}/" + "/".join("d" * 200 for _ in range(19))
    out = f"{base}/" + "e" * (4075 - len(base) - 1)
    assert main(["campaign", "calm", "--runs", "1", "--stop", "0.2", "--workers", "1", "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the path of the output folder is too long" in err[0]
    assert not (tmp_path / ("d" * 200)).exists()


def test_a_release_at_the_start_has_no_mass_before_and_summary_json_says_null(scenario_archive, tmp_path):
    """A release within the FMU's tolerance of the start acts at the start: no point lies before it,
    so its mass before is NaN, written as null (it was 'Out of range float values are not JSON
    compliant: nan', or the mass after shown as before)."""
    out = tmp_path / "out"
    argv = ["run", str(scenario_archive("simultaneous")), "--out", str(out), "--stop", "0.3"]
    assert main([*argv, "--set", "PayloadRelease.t_release_left=1e-10"]) == 0
    first = json.loads((out / "summary.json").read_text())["releases"][0]
    assert first["mass_before"] is None and first["mass_after"] > 0
