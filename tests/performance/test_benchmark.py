"""The run-time benchmark runs end to end (a 1 s flight, one repeat) and prints what issue 9 asks for.

It asserts no speed (a shared CI machine would make numbers meaningless); it checks that the
script measures what it says: every kind of run over the same grid, in a fresh process, and
tables made of those measurements.
"""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow  # every test here: not in the default run (pyproject.toml)

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "run_time.py"


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("simultaneous")


def load_script():
    spec = importlib.util.spec_from_file_location("run_time", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_benchmark_flies_every_run_on_one_grid_and_prints_what_it_measured(archive, tmp_path):
    """A 1 s flight at 10 ms: every kind of run (ours, libcosim, the floor) covers the same 101
    communication points; the tables print the measurements of the JSON, and the profile times
    each component's doStep over the 100 steps."""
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
    script = load_script()
    measured = json.loads((tmp_path / "run_time.json").read_text())
    runs = measured["runs"]
    assert set(runs) == set(script.KINDS)
    for kind, (run,) in runs.items():
        assert run["points"] == 101, kind
        assert 0 < run["wall"] and 0 < run["cpu"], kind
        if run["execution"] is not None:
            assert run["execution"] <= run["wall"], kind  # Execution.run is part of the timed call
        assert f"| {script.KINDS[kind]} | {run['wall']:.2f} |" in done.stdout, kind
    for kind, by_stop in measured["memory"].items():
        assert sorted(float(s) for s in by_stop) == [0.33, 1.0], kind
        assert all(m["traced_peak"] > 0 for m in by_stop.values()), kind
    profile = measured["profile_master"]
    assert profile["steps"] == 100
    for component in script.COMPONENTS:
        assert profile["per_step"][f"{component} doStep"] > 0, component
