"""The command line: help a newcomer can follow, one-line errors with exit codes, runs of toy systems."""

from __future__ import annotations

import subprocess
import sys

import pandas as pd
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_decay, write_system
from vtol_cosim.cli import EXIT_BAD_INPUT, main


@pytest.fixture()
def toy_system(tmp_path, toy_fmu_dir):  # noqa: F811
    return write_decay(tmp_path / "sys", toy_fmu_dir, stop=2.0, step=0.1)


def test_help_shows_commands_and_examples(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    text = capsys.readouterr().out
    assert exit_.value.code == 0
    for word in (
        "run",
        "paper",
        "validate",
        "list",
        "build",
        "campaign",
        "examples:",
        "vtol-cosim run simultaneous --out",
    ):
        assert word in text
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    assert "--set Component.parameter=value" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["campaign", "--help"])
    assert "--scheduler tcp://HOST:PORT" in capsys.readouterr().out


def test_list_names_the_scenarios(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in ("simultaneous", "staggered", "no-release", "calm"))


def test_run_writes_results_for_a_toy_system(tmp_path, toy_system, capsys):
    assert (
        main(
            [
                "run",
                str(toy_system),
                "--out",
                str(tmp_path / "out"),
                "--stop",
                "1",
                "--step",
                "0.05",
                "--algorithm",
                "gauss-seidel",
                "--set",
                "I.x0=3",
            ]
        )
        == 0
    )
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    assert csv["time"].iloc[-1] == 1.0 and len(csv) == 21
    assert csv["I.x"].iloc[0] == 3.0  # --set reached the FMU
    assert csv["I.x"].iloc[-1] == pytest.approx(3.0 * 0.95**20, rel=1e-12)  # forward Euler, k = -1
    assert (tmp_path / "out" / "results.mat").exists()


@pytest.mark.parametrize(
    "argv, words",
    [
        (["run", "no-such-scenario", "--out", "X"], ["no-such-scenario", "unknown scenario"]),
        (["run", "{sys}", "--out", "X", "--set", "I.x0"], ["--set", "Component.parameter=value"]),
        (["run", "{sys}", "--out", "X", "--set", "I.nothing=1"], ["I.nothing", "parameters: x0"]),
        (["run", "{sys}", "--out", "X", "--set", "I.x00=1"], ["I.x00", "no parameter 'x00' (closest: x0)"]),
        (["run", "no/such.ssp", "--out", "X"], ["no/such.ssp", "looked up from the current folder"]),
        (["run", "{sys}", "--out", "X", "--set", "I.x0=nan"], ["I.x0", "not finite"]),
        (["run", "{sys}", "--out", "X", "--step", "0"], ["--step", "positive"]),
        (["run", "{sys}", "--out", "X", "--stop", "-1"], ["--stop"]),
        (["run", "{sys}", "--out", "X", "--seed", "3"], ["--seed", "seed"]),
    ],
)
def test_bad_input_is_one_line_with_exit_code_2(tmp_path, toy_system, capsys, argv, words):
    argv = [a.replace("{sys}", str(toy_system)).replace("X", str(tmp_path / "o")) for a in argv]
    assert main(argv) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("vtol-cosim: error:")
    assert all(w in err for w in words), err


def test_validate_lists_every_problem_with_its_place(tmp_path, toy_fmu_dir, capsys):  # noqa: F811
    folder = write_system(
        tmp_path,
        [gain(k=1.0, bogus=2.0), integrator("A"), integrator("B")],
        [Link("A.x", "G.u"), Link("G.y", "A.u"), Link("G.y", "Z.u")],
        fmu_dir=toy_fmu_dir,
    )
    assert main(["validate", str(folder)]) == EXIT_BAD_INPUT
    out = capsys.readouterr().out
    assert "'bogus'" in out and "unknown component 'Z'" in out
    assert "B.u" in out and "not connected" in out and "(warning)" in out
    assert "no such variable 'bogus': the value is ignored (warning)" in out  # SSP 1.0 ignores it
    assert "1 error, 2 warnings" in out


def test_the_installed_command_shows_no_traceback_unless_debug(tmp_path):
    command = [
        sys.executable,
        "-m",
        "vtol_cosim.cli",
        "run",
        str(tmp_path / "missing.ssp"),
        "--out",
        str(tmp_path),
    ]
    plain = subprocess.run(command, capture_output=True, text=True, check=False)
    assert plain.returncode == EXIT_BAD_INPUT and "Traceback" not in plain.stderr
    assert "missing.ssp" in plain.stderr
    with_debug = command[:3] + ["--debug"] + command[3:]
    debug = subprocess.run(with_debug, capture_output=True, text=True, check=False)
    assert debug.returncode != 0 and "Traceback" in debug.stderr


def test_summary_json_is_written_only_for_flights(tmp_path, toy_system):
    assert main(["run", str(toy_system), "--out", str(tmp_path / "o")]) == 0
    assert not (tmp_path / "o" / "summary.json").exists()
