"""The monolithic reference (all five cores as one ODE) and the coupling error against it.

Two independent computations of the same flight — our master stepping the built FMUs, and scipy's
Radau on the cores without any coupling — must approach each other as the communication step
shrinks, at the first order of a zero-order-hold coupling; and the reference must be far more
accurate than the smallest step studied (1 ms gives about 1e-4 m).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.plan.checks import Override
from vtol_cosim.study.coupling_error import StudyCase, coupling_error
from vtol_cosim.study.monolithic import FlightCores, MonolithicSettings, fly_reference

pytestmark = pytest.mark.slow  # every test here: not in the default run (pyproject.toml)

# a short flight with both releases: take-off, right store at 8 s, left at 14 s
CASE = StudyCase("staggered, short", t_release_right=8.0, t_release_left=14.0, stop_time=20.0)


@pytest.fixture(scope="module")
def reference():
    return CASE.reference()


def cosimulate(step: float, algorithm: str = "jacobi"):
    overrides = tuple(Override("PayloadRelease", k, v) for k, v in CASE.overrides().items())
    spec = ScenarioSpec(
        "calm",
        stop_time=CASE.stop_time,
        step_size=step,
        algorithm=algorithm,
        overrides=overrides,
        processes=1,
    )
    return run_scenario(spec).result


def test_reference_is_converged(reference):
    """Tighter tolerances and a ten times faster set-point filter move it by < 1e-6 m: a hundred times
    below the coupling error of the smallest step studied."""
    times = reference.times[::100]
    tight = fly_reference(
        times, CASE.cores(), settings=MonolithicSettings(rtol=1e-12, atol=1e-12, setpoint_filter=1e-5)
    )
    assert np.max(np.abs(tight.outputs["z"] - reference.outputs["z"][::100])) < 1e-6
    assert reference.outputs["z"][-1] > 5.0  # it did take off and climb


def test_reference_releases_change_only_the_mass(reference):
    """Paper mode: symmetric rotors about the CoM, so a release disturbs the altitude, not the attitude."""
    assert np.max(np.abs(reference.outputs["phi"])) < 1e-9
    after = reference.times > CASE.t_release_right
    assert np.max(reference.outputs["z"][after]) > 0.0


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_cosimulation_converges_to_the_reference_at_first_order(reference, algorithm):
    coarse = coupling_error(CASE, cosimulate(0.05, algorithm), reference)
    fine = coupling_error(CASE, cosimulate(0.01, algorithm), reference)
    assert 4.0 < coarse.altitude / fine.altitude < 6.0  # five times the step, five times the error
    assert 4.0 < coarse.excursion / fine.excursion < 6.0
    assert fine.altitude < 0.02


def test_physical_mode_is_refused():
    cores = FlightCores()
    with pytest.raises(ValueError, match="paper mode"):
        fly_reference(np.array([0.0, 1.0]), replace(cores, stores=replace(cores.stores, from_geometry=True)))
