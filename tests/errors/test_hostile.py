"""Hostile inputs, round two (issue 13): output folders, temporary space, misbehaving FMUs, signals.

What the one-line refusals of tests/corpus cannot show: that a link planted in the output
folder is replaced and its target left alone, that a run removes an earlier run's files, that a
full disk keeps every complete row and no partial .mat, that an FMU changing the working
directory loses nothing, that components sharing an FMU unpack it once into folders the master
names, and that a signal stops a run whose FMU is inside a step that does not return.
"""

from __future__ import annotations

import json
import os
import platform
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from corpus.cases import BASE_SSD, changed, run_command
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toys import CFAULT_DESCRIPTION, HAVE_GCC
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT, EXIT_RUN_FAILED, OutputError
from vtol_cosim.outputs.mat_file import read_mat
from vtol_cosim.outputs.recorders import CsvSink
from vtol_cosim.plan import fmu_contents, memory
from vtol_cosim.ssp import archive

needs_gcc = pytest.mark.skipif(not HAVE_GCC, reason="CFault is compiled with gcc")
VICTIM = "belongs to someone else\n"
ROWS = 11  # the base system: t = 0, 0.1, ..., 1


def plant(workspace, name: str):  # noqa: F811
    """A symbolic link `out/name` to a file outside the folder; returns that file."""
    victim = workspace.root / f"victim-{name}"
    victim.write_text(VICTIM)
    workspace.out.mkdir(exist_ok=True)
    (workspace.out / name).symlink_to(victim)
    return victim


def data_rows(path) -> list[str]:
    text = path.read_text()
    assert text.endswith("\n")  # the last row is complete
    return text.splitlines()[1:]


# -- output folders -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["results.csv", "results.mat", "summary.json"])
def test_a_link_planted_in_the_folder_is_replaced_not_followed(name, workspace, capsys):  # noqa: F811
    """(A run of a system that is not a flight writes summary.json only when it fails: the link is gone.)"""
    victim = plant(workspace, name)
    assert main(workspace.run(workspace.system())) == 0, capsys.readouterr().err
    assert victim.read_text() == VICTIM
    written = workspace.out / name
    assert not written.is_symlink() and (not written.exists() or written.stat().st_size > 0)
    assert len(data_rows(workspace.out / "results.csv")) == ROWS


def test_a_dangling_link_does_not_create_its_target(workspace, capsys):  # noqa: F811
    workspace.out.mkdir()
    target = workspace.root / "created-through-the-link.csv"
    (workspace.out / "results.csv").symlink_to(target)
    assert main(workspace.run(workspace.system())) == 0
    assert not target.exists() and len(data_rows(workspace.out / "results.csv")) == ROWS


def test_a_flights_plots_replace_links_too(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    victim = tmp_path / "victim.png"
    victim.write_text(VICTIM)
    (out / "altitude.png").symlink_to(victim)
    assert main(["run", "calm", "--stop", "2", "--out", str(out)]) == 0
    assert victim.read_text() == VICTIM
    assert (out / "altitude.png").read_bytes().startswith(b"\x89PNG")
    assert not list(out.glob(".*partial"))  # no temporary file left


def test_every_file_a_flight_writes_is_one_a_run_claims(tmp_path):
    """RUN_FILES (what a run removes of an earlier run) covers every plot flight_plots draws."""
    from vtol_cosim.api import PLOT_FILES, RUN_FILES, ScenarioSpec, run_scenario

    run = run_scenario(ScenarioSpec("simultaneous", out_dir=tmp_path, stop_time=1.0))
    assert {p.name for p in run.files} <= set(RUN_FILES)
    assert {p.name for p in run.files} >= set(PLOT_FILES)


def test_a_failed_run_leaves_no_earlier_outputs_beside_its_own(workspace, capsys):  # noqa: F811
    workspace.out.mkdir()
    for stale in ("altitude.png", "wind.png", "results.mat", "summary.json"):
        (workspace.out / stale).write_text("from an earlier run")
    folder = workspace.system()
    code = main(workspace.run(folder, "--set", "F.mode=1", "--set", "F.t_fail=0.3"))
    assert code == EXIT_RUN_FAILED
    assert not (workspace.out / "altitude.png").exists() and not (workspace.out / "wind.png").exists()
    assert json.loads((workspace.out / "summary.json").read_text())["component"] == "F"
    assert len(read_mat(workspace.out / "results.mat").time) == 4  # t = 0 .. 0.3: this run's


def test_a_refused_run_keeps_the_earlier_results(workspace, capsys):  # noqa: F811
    """Bad input is refused before the folder is claimed: nothing of the earlier run is lost."""
    assert main(workspace.run(workspace.system())) == 0
    before = (workspace.out / "results.csv").read_bytes()
    assert main(workspace.run(workspace.system(), "--set", "F.mode=9")) == EXIT_BAD_INPUT
    assert (workspace.out / "results.csv").read_bytes() == before


def test_an_output_folder_name_that_does_not_encode_is_refused_before_flying(workspace):  # noqa: F811
    out = os.fsencode(workspace.root) + b"/out-\xff"
    command = [sys.executable, "-m", "vtol_cosim.cli", "run", str(workspace.system()), "--out", out]
    done = subprocess.run(command, capture_output=True, text=True, timeout=60, check=False)
    assert done.returncode == EXIT_BAD_INPUT, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "not valid UTF-8" in done.stderr
    assert not os.path.exists(out)


def _limit_file_size(limit: int):
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails with EFBIG instead
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


def assert_kept_whole(out, step: float) -> int:
    rows = data_rows(out / "results.csv")
    frame = pd.read_csv(out / "results.csv")
    assert frame.notna().all().all() and len(frame) == len(rows)
    assert list(frame["time"]) == pytest.approx([k * step for k in range(len(frame))], abs=1e-9)
    mat = out / "results.mat"
    assert not mat.exists() or len(read_mat(mat).time) > 0  # a .mat is whole or absent, never 0 bytes
    assert not [p for p in out.iterdir() if p.name.endswith(".partial")]
    return len(rows)


@pytest.mark.slow
def test_a_full_disk_names_the_file_and_keeps_every_complete_row(workspace):  # noqa: F811
    """RLIMIT_FSIZE makes every write past 1 MB fail (EFBIG), as a full disk makes them fail
    (ENOSPC): the run ends with exit 1 naming results.csv, and what it wrote ends on a whole row."""
    argv = workspace.run(workspace.system(), "--stop", "100", "--step", "0.001")
    done = subprocess.run(
        [sys.executable, "-m", "vtol_cosim.cli", *argv],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
        preexec_fn=_limit_file_size(1_000_000),
    )
    assert done.returncode == EXIT_RUN_FAILED, done.stderr
    err = done.stderr.strip()
    assert len(err.splitlines()) == 1 and "results.csv" in err and "File too large" in err, err
    kept = assert_kept_whole(workspace.out, 0.001)
    assert 1024 <= kept < 100_000 and f"the {kept} complete rows before it are kept" in err


def test_a_full_disk_in_a_short_run_keeps_the_rows_before_it(tmp_path):
    """Rows of a run shorter than a block are written by the run itself: the same message, and
    the file keeps what it had (here /dev/full behind the descriptor, as a disk that just filled)."""
    sink = CsvSink(tmp_path / "results.csv")
    sink.open(("A.x",))
    sink.write(np.array([[0.0, 1.0], [0.1, 2.0], [0.2, 3.0]]))
    full = os.open("/dev/full", os.O_WRONLY)
    os.dup2(full, sink._fd)
    os.close(full)
    with pytest.raises(OutputError, match="No space left on device; the 3 complete rows before it are kept"):
        sink.write(np.array([[0.3, 4.0]]))
    sink.close()
    assert (tmp_path / "results.csv").read_text() == "time,A.x\n0,1\n0.1,2\n0.2,3\n"


def test_enospc_on_a_small_file_system(workspace):  # noqa: F811
    """The same with a real ENOSPC: a 512 kB tmpfs (needs root and mount; skipped elsewhere)."""
    mount_point = workspace.root / "small"
    mount_point.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(mount_point)],
        capture_output=True,
        check=False,
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")
    try:
        out = mount_point / "out"
        done = run_command(
            ["run", str(workspace.system()), "--out", str(out), "--stop", "100", "--step", "0.001"]
        )
        assert done.returncode == EXIT_RUN_FAILED, done.stderr
        assert "results.csv" in done.stderr and "No space left on device" in done.stderr
        assert assert_kept_whole(out, 0.001) >= 1024
    finally:
        subprocess.run(["umount", str(mount_point)], check=False)


def test_an_fmu_changing_the_working_directory_loses_no_row(workspace, capsys, monkeypatch):  # noqa: F811
    """Faulty with wander=1 changes to / in every step; the writer process, started after 1024
    rows, still writes the relative --out's results.csv, and the run's cwd is restored."""
    monkeypatch.chdir(workspace.root)
    folder = workspace.system()
    argv = ["run", str(folder), "--out", "out", "--stop", "300", "--set", "F.wander=1"]
    assert main(argv) == 0, capsys.readouterr().err
    assert os.getcwd() == str(workspace.root)
    assert len(data_rows(workspace.root / "out" / "results.csv")) == 3001


# -- temporary space --------------------------------------------------------------------------------
TWIN_GAIN = """
      <ssd:Component name="Evil" source="Gain.fmu">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>"""


def test_components_sharing_an_fmu_unpack_it_once_into_folders_the_master_names(
    workspace,  # noqa: F811
    capsys,
    monkeypatch,
    tmp_path,
):
    unpacked = []
    extract = archive.extract_archive

    def spy(source, dest, *args):
        unpacked.append((source.name, dest.name))
        return extract(source, dest, *args)

    monkeypatch.setattr(archive, "extract_archive", spy)
    monkeypatch.setattr("tempfile.tempdir", str(tmp_path))
    folder = workspace.system(changed(BASE_SSD, "\n    </ssd:Elements>", TWIN_GAIN))
    assert main(workspace.run(folder)) == 0, capsys.readouterr().err
    assert sorted(source for source, _ in unpacked) == ["Faulty.fmu", "Gain.fmu", "Integrator.fmu"]
    assert all(dest.startswith("vtol_fmu_") for _, dest in unpacked)
    assert [p for p in tmp_path.iterdir() if p.name.startswith("vtol_")] == []  # all removed
    frame = pd.read_csv(workspace.out / "results.csv")
    assert list(frame["Evil.y"]) == [0.0] * ROWS  # its input is unconnected (0): k * 0


# -- misbehaving FMUs ---------------------------------------------------------------------------
def _with_entry(workspace, fmu: str, entry: str, text: str) -> bytes:  # noqa: F811
    return workspace.fmu(fmu, add=[(entry, text.encode())])


def test_validate_lists_python_module_clashes_naming_both_fmus(workspace, capsys):  # noqa: F811
    folder = workspace.system()
    workspace.write(
        folder / "Integrator.fmu", _with_entry(workspace, "Integrator", "resources/helper.py", "A = 1\n")
    )
    workspace.write(
        folder / "Faulty.fmu", _with_entry(workspace, "Faulty", "resources/helper/__init__.py", "A = 2\n")
    )
    assert main(["validate", str(folder)]) == EXIT_BAD_INPUT
    out = capsys.readouterr().out.splitlines()
    assert any(
        "Integrator.fmu (component I) and Faulty.fmu (component F)" in line and "'helper'" in line
        for line in out
    ), out


def test_identical_bundled_modules_are_no_clash(workspace, capsys, monkeypatch):  # noqa: F811
    monkeypatch.setattr(fmu_contents, "_loaded", {})  # what this process loaded: this test's only
    folder = workspace.system()
    for fmu in ("Gain", "Faulty"):
        workspace.write(
            folder / f"{fmu}.fmu", _with_entry(workspace, fmu, "resources/helper.py", "SAME = 1\n")
        )
    assert main(workspace.run(folder)) == 0, capsys.readouterr().err


def test_a_module_an_earlier_run_of_the_process_loaded_clashes_too(
    workspace,  # noqa: F811
    capsys,
    monkeypatch,
):
    """pythonfmu's modules stay in sys.modules after a run: the next run's FMU with another
    `helper` would run the first one's, so it is refused, naming the FMU and the earlier one."""
    monkeypatch.setattr(fmu_contents, "_loaded", {})
    first, second = workspace.system(name="first"), workspace.system(name="second")
    workspace.write(first / "Gain.fmu", _with_entry(workspace, "Gain", "resources/helper.py", "A = 1\n"))
    workspace.write(second / "Gain.fmu", _with_entry(workspace, "Gain", "resources/helper.py", "A = 2\n"))
    assert main(workspace.run(first)) == 0, capsys.readouterr().err
    assert main(workspace.run(second)) == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert (
        "bundles another Python module 'helper' than Gain.fmu (component G), loaded by an earlier run" in err
    )


def _cfault_folder(workspace, description: str = CFAULT_DESCRIPTION):  # noqa: F811
    folder = workspace.system(changed(BASE_SSD, 'source="Faulty.fmu"', 'source="CFault.fmu"'))
    workspace.write(
        folder / "CFault.fmu", workspace.fmu("CFault", {"modelDescription.xml": description.encode()})
    )
    return folder


@needs_gcc
def test_validate_reports_a_guid_of_another_build(workspace, capsys):  # noqa: F811
    other = changed(
        CFAULT_DESCRIPTION, "{5c0d9a1e-cfa0-4000-8000-000000000001}", "{9c0d9a1e-cfa0-4000-8000-0000000000ff}"
    )
    assert main(["validate", str(_cfault_folder(workspace, other))]) == EXIT_BAD_INPUT
    out = capsys.readouterr().out
    assert "CFault.fmu!modelDescription.xml" in out and "none of the 1 GUIDs" in out


@needs_gcc
def test_a_fixed_step_fmu_flies_when_every_step_is_whole(workspace, capsys):  # noqa: F811
    fixed = changed(
        CFAULT_DESCRIPTION,
        'canHandleVariableCommunicationStepSize="true"',
        'canHandleVariableCommunicationStepSize="false"',
    )
    assert main(workspace.run(_cfault_folder(workspace, fixed), "--stop", "2")) == 0, capsys.readouterr().err
    assert len(data_rows(workspace.out / "results.csv")) == 21


# -- signals and memory ---------------------------------------------------------------------------
def start_run(workspace, tmp, *options: str) -> subprocess.Popen:  # noqa: F811
    command = [sys.executable, "-m", "vtol_cosim.cli", *options]
    return subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "TMPDIR": str(tmp)},
    )


def wait_for_folders(tmp, process, count: int, timeout: float = 60.0) -> None:
    """Until `count` FMU folders are unpacked in `tmp` (the run's FMUs are loaded)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        if len([p for p in tmp.iterdir() if p.name.startswith("vtol_fmu_")]) >= count:
            return
        time.sleep(0.05)
    raise AssertionError(f"{count} FMU folders did not appear in {timeout} s")


LONG = "60"  # [s] a step of this length: without the watchdog the run would not end within the test's wait
SLEEPS = {"x86_64": (35, 230), "aarch64": (101, 115)}.get(
    platform.machine(), ()
)  # nanosleep, clock_nanosleep


def wait_until_asleep(process, timeout: float = 60.0) -> None:
    """Until the run's main thread sleeps in a (clock_)nanosleep twice 0.1 s apart: inside the step
    that does not return, not on a guess of how long the run takes to get there (/proc/PID/syscall)."""
    deadline, seen = time.monotonic() + timeout, 0
    while time.monotonic() < deadline:
        assert process.poll() is None, process.communicate()
        number = Path(f"/proc/{process.pid}/syscall").read_text().split()[0]
        seen = seen + 1 if number.isdigit() and int(number) in SLEEPS else 0
        if seen == 2:
            return
        time.sleep(0.1)
    raise AssertionError(f"the run did not reach the step that does not return in {timeout} s")


@pytest.mark.parametrize(
    "fmu, options, signals, code",
    [
        ("Faulty", ("--set", f"F.sleep={LONG}"), (signal.SIGINT,), 130),
        ("Faulty", ("--set", f"F.sleep={LONG}"), (signal.SIGINT, signal.SIGINT), 130),
        pytest.param("CFault", ("--set", "F.mode=7"), (signal.SIGTERM,), 143, marks=needs_gcc),
    ],
    ids=["python-step-sigint", "python-step-two-ctrl-c", "native-step-sigterm"],
)
def test_a_signal_stops_a_run_inside_a_step_that_does_not_return(
    fmu,
    options,
    signals,
    code,
    workspace,  # noqa: F811
):
    """The step from t = 0.5 s does not return: the signal still ends the run, with the exit code
    of the signal, one line, the six complete rows up to t = 0.5 s, summary.json saying so and
    every temporary folder removed."""
    tmp = workspace.root / "tmp"
    tmp.mkdir()
    folder = workspace.system(changed(BASE_SSD, 'source="Faulty.fmu"', f'source="{fmu}.fmu"'))
    if fmu == "CFault":
        workspace.write(folder / "CFault.fmu", (workspace.fmu_dir / "CFault.fmu").read_bytes())
    argv = workspace.run(folder, "--stop", "10", "--set", "F.t_fail=0.5", *options)
    process = start_run(workspace, tmp, *argv)
    try:
        wait_for_folders(tmp, process, 3)
        wait_until_asleep(process)  # inside the long step at t = 0.5 s
        for number in signals:
            process.send_signal(number)
            time.sleep(0.05)
        _, err = process.communicate(timeout=20)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == code, err
    name = signal.Signals(signals[0]).name
    assert len(err.strip().splitlines()) == 1 and err.startswith(
        f"vtol-cosim: interrupted by {name} at t = 0.5 s"
    )
    frame = pd.read_csv(workspace.out / "results.csv")
    assert list(frame["time"]) == pytest.approx([0, 0.1, 0.2, 0.3, 0.4, 0.5]) and frame.notna().all().all()
    assert json.loads((workspace.out / "summary.json").read_text())["type"] == "Interrupted"
    assert list(tmp.iterdir()) == []


def test_results_that_cannot_fit_in_memory_are_refused_with_the_numbers(
    workspace,  # noqa: F811
    capsys,
    monkeypatch,
):
    monkeypatch.setattr(memory, "available_memory", lambda: 500_000)
    assert main(workspace.run(workspace.system(), "--stop", "1000")) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert "10001 points of 4 values" in err and "the 0.0005 GB available" in err, err
    assert not (workspace.out / "results.csv").exists()


def test_the_memory_estimate_is_what_the_result_holds(workspace):  # noqa: F811
    """results_bytes counts PEAK_COPIES of (points x (1 + columns)) doubles: one copy is the result."""
    from vtol_cosim.api import ScenarioSpec, run_scenario, time_grid
    from vtol_cosim.plan.resolve import make_plan
    from vtol_cosim.ssp.reader import open_system

    folder = workspace.system()
    run = run_scenario(ScenarioSpec(folder, stop_time=5.0))
    with open_system(folder) as system:
        grid, plan = time_grid(system, ScenarioSpec(folder, stop_time=5.0)), make_plan(system, ())
    one_copy = run.result.time.nbytes + run.result.values.nbytes
    assert memory.results_bytes(plan, grid) == memory.PEAK_COPIES * one_copy


def test_a_link_planted_where_the_earlier_run_is_set_aside_is_not_followed(workspace, capsys):  # noqa: F811
    """The earlier run's files wait in DIR/.earlier-run while a run starts: a link planted there
    (to a folder of someone else's) is removed, never written through or emptied."""
    assert main(workspace.run(workspace.system())) == 0, capsys.readouterr().err
    victim = workspace.root / "victim-folder"
    victim.mkdir()
    (victim / "results.csv").write_text("not ours\n")
    (workspace.out / ".earlier-run").symlink_to(victim, target_is_directory=True)
    assert main(workspace.run(workspace.system())) == 0, capsys.readouterr().err
    assert sorted(p.name for p in victim.iterdir()) == ["results.csv"]
    assert (victim / "results.csv").read_text() == "not ours\n"
    assert not (workspace.out / ".earlier-run").exists()
    assert len(data_rows(workspace.out / "results.csv")) == ROWS


def test_a_run_folder_another_run_writes_is_refused_and_its_files_are_kept(workspace, capsys):  # noqa: F811
    """Two runs into one folder at once each removed and replaced the other's files, leaving a mix
    (results.csv of one, plots of the other). The second is refused in one line, before it
    touches anything: the first one's files stay as they are."""
    import fcntl

    assert main(workspace.run(workspace.system())) == 0, capsys.readouterr().err
    before = {p.name: p.read_bytes() for p in workspace.out.iterdir() if p.name != ".run.lock"}
    with open(workspace.out / ".run.lock", "w") as held:
        held.write(f"{os.getpid()}\n")
        held.flush()
        fcntl.flock(held, fcntl.LOCK_EX)
        assert main(workspace.run(workspace.system())) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert err.startswith("vtol-cosim: error: ") and "\n" not in err
    assert (
        f"another run (pid {os.getpid()}) is writing this folder: wait for it to end or use another --out"
        in err
    )
    assert {p.name: p.read_bytes() for p in workspace.out.iterdir() if p.name != ".run.lock"} == before
    assert main(workspace.run(workspace.system())) == 0  # the lock went with the file's closing


@pytest.mark.slow
def test_two_runs_started_together_into_one_folder_leave_one_whole_run(tmp_path):
    """The same through the command line, as a shell's `&` does, with two flights that differ from
    the start (calm air, turbulence): one run writes the folder, the other is refused (exit 2)
    unless it starts after the first has ended; either way summary.json and results.csv are of one
    flight (its peak roll as summary.json gives it is the CSV's)."""
    out = tmp_path / "same"
    commands = [
        [sys.executable, "-m", "vtol_cosim.cli", "run", scenario, "--stop", "20", "--out", str(out)]
        for scenario in ("calm", "simultaneous")
    ]
    processes = [
        subprocess.Popen(c, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for c in commands
    ]
    results = [(p.returncode, err) for p in processes for _, err in [p.communicate(timeout=300)]]
    assert all(code in (0, EXIT_BAD_INPUT) for code, _ in results), results
    assert any(code == 0 for code, _ in results)
    refused = [err for code, err in results if code == EXIT_BAD_INPUT]
    assert all("is writing this folder" in err for err in refused), refused
    summary = json.loads((out / "summary.json").read_text())
    csv = pd.read_csv(out / "results.csv")
    assert len(csv) == 2001
    assert summary["peak_roll"] == pytest.approx(float(np.abs(csv["Plant.phi"]).max()), rel=1e-12)


# -- campaigns ------------------------------------------------------------------------------------
def campaign(out, *options: str) -> list[str]:
    return ["campaign", "calm", "--runs", "1", "--stop", "1", "--workers", "1", "--out", str(out), *options]


def test_a_campaign_folder_another_command_writes_is_refused(tmp_path, capsys):
    import fcntl

    out = tmp_path / "camp"
    out.mkdir()
    with open(out / ".campaign.lock", "w") as held:
        held.write(f"{os.getpid()}\n")
        held.flush()
        fcntl.flock(held, fcntl.LOCK_EX)
        assert main(campaign(out)) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert f"another campaign command (pid {os.getpid()}) is writing this folder" in err
    assert not (out / "runs.parquet").exists()


def test_a_campaign_folder_of_another_scenario_is_refused(tmp_path, capsys):
    out = tmp_path / "camp"
    out.mkdir()
    (out / "campaign.json").write_text(json.dumps({"scenario": "staggered"}))
    assert main(campaign(out)) == EXIT_BAD_INPUT
    assert "holds a campaign of 'staggered', not of 'calm'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "options, words",
    [
        (("--runs", "100000000"), "is 100000000 flights, more than 100000"),
        (("--vary", "Wind.W20=7.72,-1"), "below the minimum"),
        (("--vary", "Wind.W20=1_5"), "ASCII digits"),
        (("--timeout", "0"), "--timeout: must be a positive number"),
    ],
    ids=["too-many-flights", "vary-below-minimum", "vary-underscore", "timeout-zero"],
)
def test_campaign_values_refused_before_any_flight(options, words, tmp_path, capsys):
    assert main(campaign(tmp_path / "camp", *options)) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "camp" / "runs.parquet").exists()


def test_a_flight_over_its_timeout_is_killed_with_a_row_saying_so(tmp_path, capsys, monkeypatch):
    """--timeout 1 on a 300 s flight: killed, row status timeout, exit 1 (it flies again next time),
    its private TMPDIR removed; a link planted at campaign.json is replaced, not followed."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr("tempfile.tempdir", None)
    out = tmp_path / "camp"
    out.mkdir()
    victim = tmp_path / "victim.json"
    victim.write_text(VICTIM)
    (out / "campaign.json").symlink_to(victim)
    argv = [
        "campaign",
        "calm",
        "--runs",
        "1",
        "--stop",
        "300",
        "--workers",
        "1",
        "--out",
        str(out),
        "--timeout",
        "1",
    ]
    assert main(argv) == EXIT_RUN_FAILED
    rows = pd.read_parquet(out / "runs.parquet")
    assert list(rows["status"]) == ["timeout"] and "--timeout of 1 s" in rows["error"].iloc[0]
    assert (
        victim.read_text() == VICTIM and json.loads((out / "campaign.json").read_text())["scenario"] == "calm"
    )
    assert [p for p in tmp.iterdir() if p.name.startswith("vtol_host_")] == []
