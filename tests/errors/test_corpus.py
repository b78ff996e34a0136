"""Every bad input of the corpus ends in one line naming the offending thing, exit code 2, no traceback.

The corpus (tests/corpus/cases.py) changes one thing of a good system per case; the control case
checks that the good system itself runs, so each refusal comes from its change. All cases run
through `cli.main` (fast, in this process); a representative part through the installed command
in a real subprocess, and `--debug` shows the traceback there.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from corpus.cases import BASE_SSD, CASES, SECRET, changed
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT
from vtol_cosim.plan import fmu_contents
from vtol_cosim.ssp import archive

BY_ID = {c.id: c for c in CASES}
SUBPROCESS_CASES = (
    "archive-not-a-zip",
    "archive-dotdot-entry",
    "xml-ssd-entity-bomb",
    "xml-ssv-external-entity",
    "xsd-ssd-unknown-attribute",
    "ssd-two-sources-into-one-input",
    "set-out-of-range",
    "step-not-a-number",
)


def test_the_corpus_is_large_and_its_ids_unique():
    assert len(BY_ID) == len(CASES) >= 90


def test_the_good_system_runs(workspace, capsys):  # noqa: F811
    """The control: the unchanged base system runs to the end (so a case fails by its change)."""
    assert main(workspace.run(workspace.system())) == 0
    assert capsys.readouterr().err == ""
    assert (workspace.out / "results.csv").read_text().count("\n") == 12  # header, t = 0, 0.1, ..., 1


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.id)
def test_bad_input_ends_in_one_line_naming_it(case, workspace, capsys, monkeypatch):  # noqa: F811
    for name, value in case.limits.items():
        monkeypatch.setattr(archive, name, value)
    monkeypatch.setattr(fmu_contents, "_loaded", {})  # as in a fresh process: no earlier run's modules
    argv = case.make(workspace)
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse refusing a value
        code = exit_.code
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert code == case.code, err
    assert len(err.splitlines()) == 1, err
    assert err.startswith(("vtol-cosim: error:", "vtol-cosim run: error:")), err
    assert "Traceback" not in err and SECRET not in captured.out + err
    assert all(w in err for w in case.words), f"{err!r} lacks one of {case.words}"
    assert not (workspace.root.parent / "evil.txt").exists()


@pytest.mark.parametrize("case_id", SUBPROCESS_CASES)
def test_the_installed_command_refuses_bad_input_in_one_line(case_id, workspace):  # noqa: F811
    argv = BY_ID[case_id].make(workspace)
    command = [sys.executable, "-m", "vtol_cosim.cli", *argv]
    plain = subprocess.run(command, capture_output=True, text=True, timeout=60, check=False)
    assert plain.returncode == EXIT_BAD_INPUT, plain.stderr
    assert len(plain.stderr.strip().splitlines()) == 1 and "Traceback" not in plain.stderr
    assert all(w in plain.stderr for w in BY_ID[case_id].words), plain.stderr
    if case_id == "step-not-a-number":
        return  # argparse refuses before --debug could matter
    debug = subprocess.run(
        command[:3] + ["--debug"] + command[3:], capture_output=True, text=True, timeout=60, check=False
    )
    assert debug.returncode != 0 and "Traceback" in debug.stderr


def test_validate_lists_every_problem_of_a_system(workspace, capsys):  # noqa: F811
    """`validate` does not stop at the first problem: three changes, all reported, each with its line."""
    text = changed(BASE_SSD, 'source="Gain.fmu"', 'source="Nothing.fmu"')
    text = changed(text, '<ssd:Integer value="0"/>'.replace("ssd:", "ssv:"), '<ssv:Integer value="9"/>')
    text = changed(text, 'endElement="F" endConnector="u"', 'endElement="F" endConnector="nothing"')
    assert main(["validate", str(workspace.system(text))]) == EXIT_BAD_INPUT
    out = capsys.readouterr().out.splitlines()
    assert any("ssd:Component 'G' (line 5)" in line and "FMU not found" in line for line in out)
    assert any("ssv:Parameter 'mode' (line 24)" in line and "above the maximum 4" in line for line in out)
    assert any("ssd:Connection G.y -> F.nothing" in line and "no connector 'nothing'" in line for line in out)
    assert any("'F.u': input is not connected" in line and line.endswith("(warning)") for line in out)
    assert out[-1].endswith("4 errors, 1 warning")  # the 4th: Faulty.fmu has no variable 'nothing' either


def test_an_unconnected_input_is_a_warning_and_the_run_goes_on(workspace, capsys):  # noqa: F811
    text = changed(
        BASE_SSD, '<ssd:Connection startElement="G" startConnector="y" endElement="F" endConnector="u"/>', ""
    )
    assert main(workspace.run(workspace.system(text))) == 0
    err = capsys.readouterr().err
    assert "1 input not connected" in err and "F.u" in err
