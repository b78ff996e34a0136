"""The small benchmarks run end to end and print a row for everything they measure.

They measure nothing here (a shared CI machine would make the numbers meaningless); these tests
guard the scripts against the code moving under them.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"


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


def table_rows(text: str) -> dict[str, list[str]]:
    """The cells of each markdown table row after the first column, by that first cell."""
    rows = [line.strip("|").split("|") for line in text.splitlines() if line.startswith("| ")]
    return {cells[0].strip(): [c.strip() for c in cells[1:]] for cells in rows}


def test_fmu_steps_times_every_wrapper_against_its_target():
    """A row per wrapper with a positive cost, and `met` saying whether that cost is within the target."""
    rows = table_rows(run("fmu_steps.py", "--steps", "200", "--repeat", "1"))
    for name in ("Plant", "Controller", "Wind", "Trajectory", "PayloadRelease"):
        cost, target, met = rows[name]
        assert float(cost) > 0, name
        assert met == ("yes" if float(cost) <= float(target) else "no"), name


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


@pytest.mark.slow
def test_command_time_times_every_command_beside_libcosim():
    """Every command timed (a positive median within its range), each ratio the quotient of the
    medians it relates, and the campaign's rate that of its median."""
    text = run("command_time.py", "--repeat", "1", "--stop", "2", "--flights", "2", "--campaign-stop", "2")
    rows = table_rows(text)
    medians = {}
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
        median, low, high = (
            float(x) for x in rows[label][0].replace("[", " ").replace("-", " ").strip("]").split()
        )
        assert 0 < low <= median <= high, label
        medians[label] = median
    ours = medians["vtol-cosim run simultaneous --out D (2 s flight)"]
    libcosim = medians["libcosim, python -c, 2 s flight"]
    printed = 0.005  # the medians, the ratio and the rate are printed to 2 decimals
    ratio = float(rows["vtol-cosim run simultaneous --out D (2 s flight)"][2])
    assert abs(ratio - ours / libcosim) <= printed + ours / libcosim * (printed / ours + printed / libcosim)
    campaign = medians["vtol-cosim campaign simultaneous --runs 2 --stop 2"]
    rate = float(text.split("campaign: ", 1)[1].split()[0])
    assert abs(rate - 2 / campaign) <= printed + 2 * printed / campaign**2


def test_adaptive_step_prints_every_flight_and_the_verdict():
    text = run(
        "adaptive_step.py", "--stop", "4", "--jacobi-steps", "", "--steps", "0.02", "--tolerances", "1e-3"
    )
    for label in (
        "| jacobi |",
        "| jacobi, order 1 |",
        "| jacobi, order 1, one Plant sub-step |",
        "| jacobi, order 2 |",
        "| adaptive, order 1 (tol 0.001) |",
    ):
        assert label in text, label
    assert "of the baseline's wall time" in text or "no flight reached" in text


def test_the_studies_fly_in_wind():
    """--wind: the coupling-error study against the monolithic reference flown in the 1 ms flight's
    recorded gusts, and the adaptive step's measurement against 1 ms Jacobi, with its verdict."""
    text = run("coupling_error.py", "--wind", "--stop", "2", "--steps", "0.01", "--algorithms", "jacobi",
               "--cases", "staggered", "--rtol", "1e-8")  # fmt: skip
    assert text.count("| staggered | jacobi | 10 |") == 1
    text = run("adaptive_step.py", "--wind", "--stop", "2", "--tolerances", "")
    assert "| jacobi | - | 201 | 200 |" in text and "| adaptive | default |" in text
    assert "of the baseline's steps, worst excursion error" in text or "excursion" in text


@pytest.mark.slow
def test_campaign_throughput_flies_ours_on_dask_and_the_libcosim_pool_side_by_side():
    """A row per contender, each median inside its range, and the ratios those of the medians."""
    text = run("campaign_throughput.py", "--versus", "--stop", "2", "--flights", "2", "--repeat", "2")
    names = ("ours, 2 local workers", "ours, Dask on 127.0.0.1", "ours, Dask as the recipe", "libcosim pool")
    assert text.count("  round ") == 2 * len(names)
    medians = {}
    for name in names:
        (line,) = [line for line in text.splitlines() if line.startswith(name) and "round" not in line]
        wall = line[44:].split()[:2]
        low, high = (float(x) for x in wall[1].strip("[]").split("-"))
        medians[name] = float(wall[0])
        assert 0 < low <= medians[name] <= high
    local, dask, recipe, pool = medians.values()
    ratio = float(text.split("ours local / libcosim pool, flights/s (medians): ")[1].split()[0])
    assert ratio == pytest.approx(pool / local, abs=0.01 + 0.01 * ratio)
    on_dask = text.split("Dask / local, wall (medians): ")[1].split()
    assert float(on_dask[0].rstrip(";")) == pytest.approx(dask / local, abs=0.02)
    assert on_dask[1:4] == ["as", "the", "recipe:"]
    assert float(on_dask[4]) == pytest.approx(recipe / local, abs=0.02)


@pytest.mark.slow
def test_campaign_throughput_scale_reports_the_runners_and_flight_processes_memory():
    text = run("campaign_throughput.py", "--scale", "--flights", "3", "--stop", "1")
    assert "    3 flights" in text and "runner peak RSS" in text and "flight processes so far" in text
    assert "3 rows (3 ok)" in text
