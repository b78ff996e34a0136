"""The `physical` scenario end to end: the five built FMUs, the SSD's PayloadRelease.com_* connections to
the Plant and the Controller, the stores from their geometry, air-relative drag, the release-aware trim.

Short flights around the first release (the right store at 100 s): with the trim the aircraft flies on
as in the paper's model; with the paper's controller it is lost as the review measured (docs/stores.md,
docs/paper-comparison.md). The per-release figures of summary.json are checked against the recorded
columns they summarise.
"""

from __future__ import annotations

import numpy as np
import pytest
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.plan.checks import Override

RELEASE = 100.0
OMEGAS = tuple(f"Controller.omega{i}" for i in range(1, 5))


@pytest.fixture(scope="module")
def archive(scenario_archive):
    return scenario_archive("physical")


@pytest.fixture(scope="module")
def trimmed(archive):
    return run_scenario(ScenarioSpec(archive, stop_time=RELEASE + 30.0))


def test_vtol_cosim_list_shows_the_physical_scenario(capsys) -> None:
    assert main(["list"]) == 0
    line = next(line for line in capsys.readouterr().out.splitlines() if line.startswith("physical"))
    assert "geometry" in line and "CoM" in line


@pytest.mark.slow
def test_with_the_trim_the_physical_release_is_flown_like_the_papers(trimmed) -> None:
    """Peak roll in the 30 s after the release below 0.05 rad (turbulence gives 0.02), the altitude
    excursion the paper's 0.8 m within 20 %, rotor commands well inside [0, 13] rad/s."""
    (release,) = trimmed.summary.releases
    assert release.stores == ("t_release_right",)
    assert release.peak_roll < 0.05
    assert release.excursion == pytest.approx(0.8, rel=0.2)
    assert release.lowest_altitude > 15.0
    result = trimmed.result
    speeds = np.array([result[name][result.time >= RELEASE - 10.0] for name in OMEGAS])
    assert 7.0 < speeds.min() and speeds.max() < 10.5


@pytest.mark.slow
def test_per_release_figures_are_those_of_the_recorded_columns(trimmed) -> None:
    (release,) = trimmed.summary.releases
    t, result = trimmed.result.time, trimmed.result
    window = t >= RELEASE
    roll = np.abs(result["Plant.phi"][window])
    assert release.peak_roll == roll.max()
    assert release.peak_roll_delay == pytest.approx(t[window][np.argmax(roll)] - RELEASE, abs=1e-9)
    assert release.lowest_altitude == result["Plant.z"][window].min()


def test_without_the_trim_the_physical_release_is_lost(archive) -> None:
    """The paper's controller on the physical aircraft: roll past 0.5 rad about 3.1 s after the release
    (the review: 103.1 s in calm air; the turbulence moves it by hundredths), then the ground."""
    run = run_scenario(
        ScenarioSpec(
            archive, stop_time=RELEASE + 10.0, overrides=(Override("Controller", "com_feedforward", False),)
        )
    )
    (release,) = run.summary.releases
    assert run.summary.outcome == "lost" and release.recovered is False  # its window ends at the loss
    assert release.peak_roll > 0.5
    assert RELEASE + 3.8 < run.summary.loss_time < RELEASE + 4.4  # past the 30 deg tilt_max for 1 s
    assert run.result["Plant.z"].min() < 1e-6
    t, roll = run.result.time, np.abs(run.result["Plant.phi"])
    assert t[np.nonzero((t > RELEASE) & (roll > 0.5))[0][0]] - RELEASE == pytest.approx(3.1, abs=0.3)
