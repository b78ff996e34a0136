"""The small benchmarks run end to end and print a row for everything they measure.

They measure nothing here (a shared CI machine would make the numbers meaningless); these tests
guard the scripts against the code moving under them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def run(script: str, *args: str) -> str:
    done = subprocess.run(
        [sys.executable, str(BENCHMARKS / script), *args],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_fmu_steps_prints_every_wrapper():
    text = run("fmu_steps.py", "--steps", "200", "--repeat", "1")
    for name in ("Plant", "Controller", "Wind", "Trajectory", "PayloadRelease"):
        assert f"| {name} |" in text, name


def test_bad_input_times_the_whole_corpus():
    from corpus.cases import CASES

    text = run("bad_input.py", "--slowest", "3")
    assert text.startswith(f"{len(CASES)} bad inputs refused")
    assert len(text.splitlines()) == 4


def test_coupling_error_prints_a_row_per_run(tmp_path):
    figure = tmp_path / "curves.png"
    text = run(
        "coupling_error.py",
        "--stop",
        "3",
        "--steps",
        "0.01,0.05",
        "--algorithms",
        "jacobi",
        "--cases",
        "staggered",
        "--figure",
        str(figure),
    )
    assert text.count("| staggered | jacobi |") == 2
    assert figure.stat().st_size > 0


def test_command_time_times_every_command_beside_libcosim():
    text = run("command_time.py", "--repeat", "1", "--stop", "2", "--flights", "2", "--campaign-stop", "2")
    for label in (
        "vtol-cosim run simultaneous --out D (2 s flight)",
        "libcosim, python -c, 2 s flight",
        "vtol-cosim run simultaneous --stop 1 --out D",
        "libcosim, python -c, 1 s flight",
        "vtol-cosim paper --out D (2 s flights)",
        "vtol-cosim validate ssp/staggered.ssp",
        "vtol-cosim --help",
        "vtol-cosim campaign simultaneous --runs 2 --stop 2",
    ):
        assert f"| {label} |" in text, label
    assert "campaign: " in text and "flights/s of 2 s" in text
