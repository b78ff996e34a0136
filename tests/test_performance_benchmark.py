"""The run-time benchmark runs end to end (a 1 s flight, one repeat) and prints what issue 9 asks for.

It measures nothing here (a shared CI machine would make numbers meaningless); it guards the
script: every kind of run in a fresh process, the targets, memory and per-step tables.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "run_time.py"


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("simultaneous")


def test_the_benchmark_prints_every_table(archive, tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            str(SCRIPT),
            "--quick",
            "--stop",
            "1",
            "--archive",
            str(archive),
            "--json",
            str(tmp_path / "run_time.json"),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    text = done.stdout
    for heading in ("## Run time", "## Targets", "## Peak memory", "## Where one step's time goes"):
        assert heading in text
    for label in (
        "ours, results.csv",
        "libcosim numWorkerThreads=0, all outputs",
        "libcosim default pool",
        "floor: the cores",
        "| Plant |",
        "| routing |",
    ):
        assert label in text, label
    assert (tmp_path / "run_time.json").stat().st_size > 1000
