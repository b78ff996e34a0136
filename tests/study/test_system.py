"""End to end: the five FMUs built from the sources, packed into the scenario archives, flown.

Three full 300 s flights at the SSD's 10 ms step (each some 10-20 s): simultaneous with Jacobi and
with Gauss-Seidel, staggered with Jacobi. They check the study's figures (Figs. 6-7 and the text of
Sec. IV) with wind on, the masses of Table 1, the event-aligned release points, Jacobi against
Gauss-Seidel, and the files a run writes.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.build import fmus as build
from vtol_cosim.cli import main
from vtol_cosim.plan.checks import Override

# The study says "approximately 1.6 m" and "approximately 0.8 m"; one turbulence realisation
# (seed of the Wind FMU's default) moves our peak by a few per cent, so we accept +-20 %.
EXCURSION_TOLERANCE = 0.20
# Jacobi and Gauss-Seidel differ by O(h) in the coupling delay: at h = 10 ms the altitude of the two
# flights stays within 5 cm and the excursions within 5 %.
ALGORITHM_ALTITUDE_TOLERANCE = 0.05
ALGORITHM_EXCURSION_TOLERANCE = 0.05


@pytest.fixture(scope="module")
def archives(scenario_archive) -> dict[str, Path]:
    return {name: scenario_archive(name) for name in build.scenario_names()}


@pytest.fixture(scope="module")
def simultaneous(archives, tmp_path_factory):
    out = tmp_path_factory.mktemp("simultaneous")
    return run_scenario(ScenarioSpec(archives["simultaneous"], out_dir=out))


@pytest.fixture(scope="module")
def simultaneous_gauss_seidel(archives):
    return run_scenario(ScenarioSpec(archives["simultaneous"], algorithm="gauss-seidel"))


@pytest.fixture(scope="module")
def staggered(archives):
    return run_scenario(ScenarioSpec(archives["staggered"]))


@pytest.mark.slow
def test_simultaneous_release_reproduces_the_study(simultaneous):
    summary = simultaneous.summary
    (release,) = summary.releases
    assert release.time == 200.0 and set(release.stores) == {"t_release_right", "t_release_left"}
    assert release.mass_before == pytest.approx(40.47, abs=1e-9)
    assert release.mass_after == pytest.approx(32.47, abs=1e-9)
    assert summary.mass_initial == pytest.approx(40.47, abs=1e-9)
    assert summary.mass_final == pytest.approx(32.47, abs=1e-9)
    assert release.excursion == pytest.approx(1.6, rel=EXCURSION_TOLERANCE)
    assert release.recovered and release.recovery_time >= 20.0


@pytest.mark.slow
def test_staggered_releases_reproduce_the_study(staggered):
    right, left = staggered.summary.releases
    assert (right.time, right.stores, left.time, left.stores) == (
        100.0,
        ("t_release_right",),
        200.0,
        ("t_release_left",),
    )
    assert (right.mass_before, right.mass_after, left.mass_after) == pytest.approx(
        (40.47, 36.47, 32.47), abs=1e-9
    )
    for release in (right, left):
        assert release.excursion == pytest.approx(0.8, rel=EXCURSION_TOLERANCE)
        assert release.recovered and release.recovery_time >= 20.0


@pytest.mark.slow
def test_release_points_lie_exactly_on_the_release_times(simultaneous, staggered):
    """100 s and 200 s are grid points at h = 10 ms; the masses change at exactly those points, and every
    point is n * h from the step counter, bit for bit."""
    for run, times in ((simultaneous, (200.0,)), (staggered, (100.0, 200.0))):
        result = run.result
        assert np.array_equal(result.time, np.arange(len(result.time)) * 0.01)
        mass = result["PayloadRelease.mass"]
        changes = result.time[1:][np.diff(mass) != 0]
        assert tuple(changes) == times


@pytest.mark.slow
def test_jacobi_and_gauss_seidel_agree(simultaneous, simultaneous_gauss_seidel):
    jacobi, gauss_seidel = simultaneous.result, simultaneous_gauss_seidel.result
    assert np.array_equal(jacobi.time, gauss_seidel.time)
    assert np.max(np.abs(jacobi["Plant.z"] - gauss_seidel["Plant.z"])) < ALGORITHM_ALTITUDE_TOLERANCE
    assert simultaneous_gauss_seidel.summary.releases[0].excursion == pytest.approx(
        simultaneous.summary.releases[0].excursion, rel=ALGORITHM_EXCURSION_TOLERANCE
    )


@pytest.mark.slow
def test_the_run_writes_every_output_and_the_plots(simultaneous):
    out = simultaneous.files[0].parent
    csv = pd.read_csv(out / "results.csv")
    assert csv.columns[0] == "time" and len(csv) == simultaneous.report.communication_points
    for column in (
        "Plant.z",
        "Trajectory.z_ref",
        "Controller.omega1",
        "Wind.wind_z",
        "PayloadRelease.Ixy",
        "PayloadRelease.left_attached",
    ):
        assert column in csv.columns
    assert np.array_equal(csv["Plant.z"].to_numpy(), simultaneous.result["Plant.z"])
    for name in (
        "results.mat",
        "summary.json",
        "trajectory_3d.png",
        "altitude.png",
        "attitude.png",
        "wind.png",
        "mass_inertia.png",
    ):
        assert (out / name).stat().st_size > 0, name


def test_the_command_line_runs_an_archive(archives, tmp_path, capsys):
    assert main(["run", str(archives["calm"]), "--out", str(tmp_path), "--stop", "5", "--seed", "3"]) == 0
    assert "points to t = 5 s" in capsys.readouterr().out
    assert pd.read_csv(tmp_path / "results.csv")["time"].iloc[-1] == 5.0


@pytest.mark.slow
def test_excursion_converges_at_first_order(archives):
    """Calm hover, both stores released at 30 s, 60 s flights at h = 20, 10, 5 ms: successive differences of
    the excursion halve with h (zero-order-hold coupling, docs/step-convergence.md); order 1 within 0.2."""
    release = (
        Override("PayloadRelease", "t_release_left", 30.0),
        Override("PayloadRelease", "t_release_right", 30.0),
    )
    excursions = [
        run_scenario(
            ScenarioSpec(archives["calm"], stop_time=60.0, step_size=h, overrides=release, keep_result=False)
        )
        .summary.releases[0]
        .excursion
        for h in (0.02, 0.01, 0.005)
    ]
    order = math.log2((excursions[0] - excursions[1]) / (excursions[1] - excursions[2]))
    assert abs(order - 1.0) < 0.2, excursions
    assert abs(excursions[1] - excursions[2]) < 1e-3 * excursions[2]


def test_a_release_off_the_grid_gets_its_own_point(archives):
    """A release at 30.005 s with h = 10 ms splits the step [30.00, 30.01]: the mass changes at that point."""
    release = tuple(Override("PayloadRelease", p, 30.005) for p in ("t_release_left", "t_release_right"))
    run = run_scenario(ScenarioSpec(archives["calm"], stop_time=31.0, overrides=release))
    time, mass = run.result.time, run.result["PayloadRelease.mass"]
    k = int(np.flatnonzero(time == 30.005)[0])
    assert (time[k - 1], time[k + 1]) == (3000 * 0.01, 3001 * 0.01)
    assert mass[k - 1] == pytest.approx(40.47) and mass[k] == pytest.approx(32.47)
    assert run.summary.releases[0].time == 30.005
