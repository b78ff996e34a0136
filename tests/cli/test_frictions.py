"""The frictions issue 26 met on the way, each as the user saw it: the command now says what it did
and points where help is, and its messages are of the case at hand."""

from __future__ import annotations

import errno
import re

import pytest
from vtol_cosim.cli import _os_error_text, main
from vtol_cosim.errors import EXIT_BAD_INPUT, ConfigurationError
from vtol_cosim.master.parallel.partition import resolve_processes


def test_an_unknown_option_points_at_its_commands_help(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["campaign", "simultaneous", "--runs", "1", "--out", "x", "--bogus", "3"])
    assert stop.value.code == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert (
        err
        == "vtol-cosim campaign: error: unrecognized arguments: --bogus 3 (see vtol-cosim campaign --help)"
    )


def test_export_into_a_file_is_one_clear_line(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("mine")
    assert main(["export", str(notes)]) == EXIT_BAD_INPUT
    assert main(["build", "--out", str(notes / "deeper")]) == EXIT_BAD_INPUT
    first, second = capsys.readouterr().err.splitlines()
    assert first == f"vtol-cosim: error: DIR: {notes} is a file: give a folder"
    assert second == f"vtol-cosim: error: --out: {notes} is a file: {notes / 'deeper'} cannot be a folder"
    assert notes.read_text() == "mine"


def test_a_file_system_error_names_its_file_not_its_errno():
    error = NotADirectoryError(errno.ENOTDIR, "Not a directory", "notes.txt/fmus")
    assert _os_error_text(error) == "notes.txt/fmus: Not a directory"


def test_run_writes_only_the_outputs_asked_for(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "calm", "--stop", "1", "--outputs", "summary,csv", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "results.csv",
        "summary.json",
    ]
    assert "wrote 2 files" in capsys.readouterr().out
    assert (
        main(["run", "calm", "--stop", "1", "--outputs", "summary,png", "--out", str(out)]) == EXIT_BAD_INPUT
    )
    assert (
        "--outputs: 'png': give a comma-separated list of csv, mat, summary, plots" in capsys.readouterr().err
    )


def test_list_gives_each_parameter_sets_description_on_its_own_line(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    at = next(k for k, line in enumerate(lines) if line.startswith("physical "))
    assert lines[at].split(None, 1)[1].startswith("PayloadRelease: Staggered flight with the physics")
    assert {line.split(":")[0].strip() for line in lines[at + 1 : at + 3]} == {"Controller", "Plant"}
    assert not any(";" in line for line in lines)


@pytest.mark.parametrize(
    "algorithm, why",
    [
        ("adaptive", "saves and restores every FMU's state"),
        ("gauss-seidel", "steps one FMU after another"),
        ("jacobi with extrapolation", "keeps the inputs' history"),
    ],
)
def test_two_processes_are_refused_with_the_algorithms_own_reason(algorithm, why):
    with pytest.raises(ConfigurationError, match=f"need the jacobi algorithm \\({algorithm} {why}"):
        resolve_processes(2, algorithm, 1000)


def test_checkpoints_say_when_written_and_when_continued(tmp_path, capsys):
    saved = tmp_path / "at1.vck"
    run = ["run", "calm", "--stop", "2", "--outputs", "summary"]
    assert (
        main([*run, "--checkpoint-at", "1", "--checkpoint-out", str(saved), "--out", str(tmp_path / "a")])
        == 0
    )
    assert f"  checkpoint at t = 1 s written to {saved}" in capsys.readouterr().out.splitlines()
    assert main([*run, "--from", str(saved), "--out", str(tmp_path / "b")]) == 0
    assert f"  continued the flight saved in {saved}" in capsys.readouterr().out.splitlines()


def _examples() -> list[str]:
    """The `vtol-cosim ...` example lines of `--help` and of the README."""
    from pathlib import Path

    from vtol_cosim.cli import EPILOG

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    lines = [*EPILOG.splitlines(), *readme.splitlines()]
    commands = [re.split(r"\s{2,}|#", line.strip())[0] for line in lines]  # its comment apart
    return [command for command in commands if command.startswith("vtol-cosim ")]


def test_the_examples_work_from_anywhere():
    """From a wheel there is no `ssp/` folder: an example path is one an earlier example exports."""
    from vtol_cosim.cli import make_parser

    examples = _examples()
    assert len(examples) > 10
    exported = [e.split()[2] for e in examples if e.startswith("vtol-cosim export ")]
    for example in examples:
        words = example.split()[1:]
        for before, word in zip(["", *words], words):
            if word.endswith((".ssp", ".ssd")) and before != "--out":  # what --out names is written
                assert any(word.startswith(folder) for folder in exported), example
        args = make_parser().parse_args(words)
        assert args.command


def test_an_unknown_option_before_the_command_is_the_top_levels(capsys):
    with pytest.raises(SystemExit):
        main(["--bogus", "list"])
    assert capsys.readouterr().err.strip().endswith("(see vtol-cosim --help)")


def test_a_release_not_recovered_in_its_window_is_not_reported_with_a_recovery_time():
    """The issue read "recovery 100.0 s" for a release that never came back into its band."""
    from vtol_cosim.cli import _release_figures
    from vtol_cosim.study.summary import Release

    figures = dict(
        error_before=0.0, noise_before=0.0, peak_roll=0.1, peak_roll_delay=1.0, lowest_altitude=20.0
    )
    stuck = Release(200.0, ("t_release_left",), 40.0, 36.0, 1.5, 3.0, 100.0, False, **figures)
    back = Release(200.0, ("t_release_left",), 40.0, 36.0, 1.5, 3.0, 22.0, True, **figures)
    assert _release_figures(stuck).endswith("not recovered within its 100.0 s window")
    assert _release_figures(back).endswith("recovery 22.0 s")
