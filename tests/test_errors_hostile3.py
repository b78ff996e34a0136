"""Hostile inputs, round three (issue 27): the environment, FMUs that fork or exit, edges of events.

What the one-line refusals of tests/corpus cannot show: a closed stderr, a deleted working
directory, a stdout whose reader has gone, an FMU that forks or ends the process, a release time
one ulp off the grid, and output names that need quoting. Checkpoint files as untrusted input
and the checks of --checkpoint-out: tests/test_checkpoint_hostile.py.
"""

from __future__ import annotations

import subprocess
import sys

import pytest
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_BAD_INPUT

ROWS = 11  # the base system: t = 0, 0.1, ..., 1
COMMAND = f"{sys.executable} -m vtol_cosim.cli"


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
