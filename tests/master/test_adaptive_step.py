"""Extrapolated Jacobi and the adaptive step on systems whose answer is known.

The toy loop x' = y, y = k x sampled at the start of each step (the Gain toy publishes the value
for its input at t after the step, as our Controller does): x(t) = exp(k t). Zero-order hold
converges at first order; feeding the gain the state extrapolated 1.5 steps ahead (the middle of
the step in which its output is used) makes the integrator's step the midpoint rule: second order.
The adaptive step must converge as its tolerance falls, land on release times exactly, and roll
a step back so completely that a step taken, rolled back and taken again gives the same bits.
"""

from __future__ import annotations

import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from fmus.build import HERE as TOY_SOURCES
from fmus.build import TOYS
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import write_decay
from pythonfmu.builder import FmuBuilder
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.build.fmus import BUNDLED_PACKAGES
from vtol_cosim.cli import EXIT_BAD_INPUT, main
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.adaptive import AdaptiveJacobi
from vtol_cosim.master.coupling_settings import CouplingSettings, StepControl
from vtol_cosim.master.extrapolation import ExtrapolationSettings, InputExtrapolation
from vtol_cosim.plan.checks import Override
from vtol_cosim.study.coupling_error import REFERENCE_GRID, StudyCase
from vtol_cosim.study.monolithic import fly_reference

K = -1.0


@pytest.fixture(scope="module")
def stateful_toys(tmp_path_factory) -> Path:
    """The Gain and Integrator toys built declaring canGetAndSetFMUstate (their base class has it)."""
    folder = tmp_path_factory.mktemp("stateful_toys")
    for name in ("Gain", "Integrator"):
        FmuBuilder.build_FMU(
            TOY_SOURCES / TOYS[name][0],
            dest=folder / f"{name}.fmu",
            project_files=list(BUNDLED_PACKAGES),
            canGetAndSetFMUstate=True,
        )
    return folder


def loop(folder: Path, fmu_dir: Path) -> Path:
    """x' = K x from x0 = 1 (K = -1), 2 s at a first step of 0.1 s from its DefaultExperiment."""
    return write_decay(folder, fmu_dir, stop=2.0, step=0.1)


def error_against_exp(run) -> float:
    return float(np.max(np.abs(run.result["I.x"] - np.exp(K * run.result.time))))


def lead_on_gain(order: int) -> CouplingSettings:
    return CouplingSettings(ExtrapolationSettings(per_input=(InputExtrapolation("G.u", order, 1.5),)))


def test_extrapolation_lifts_the_sampled_loop_from_first_to_second_order(tmp_path, toy_fmu_dir):  # noqa: F811
    system = loop(tmp_path / "loop", toy_fmu_dir)
    for coupling, ratio in ((CouplingSettings(), 2.0), (lead_on_gain(1), 4.0), (lead_on_gain(2), 4.0)):
        errors = [
            error_against_exp(run_scenario(ScenarioSpec(system, step_size=h, coupling=coupling)))
            for h in (0.02, 0.01)
        ]
        assert errors[0] / errors[1] == pytest.approx(ratio, rel=0.1), (coupling, errors)


def test_order_zero_is_todays_jacobi_bit_for_bit(tmp_path, toy_fmu_dir):  # noqa: F811
    system = loop(tmp_path / "loop", toy_fmu_dir)
    plain = run_scenario(ScenarioSpec(system)).result
    zero = ExtrapolationSettings(order=0, per_input=(InputExtrapolation("G.u", 0),))
    held = run_scenario(ScenarioSpec(system, coupling=CouplingSettings(zero))).result
    assert np.array_equal(plain.values, held.values)


def test_extrapolating_a_constant_input_changes_no_bit_of_a_flight():
    """The extrapolated-Jacobi path itself adds nothing: order 2 on the CoM offset (0 in paper mode)."""
    spec = ScenarioSpec("calm", stop_time=2.0, processes=1)
    coupling = CouplingSettings(ExtrapolationSettings(per_input=(InputExtrapolation("Controller.com_x", 2),)))
    plain = run_scenario(spec).result
    extrapolated = run_scenario(ScenarioSpec("calm", stop_time=2.0, processes=1, coupling=coupling)).result
    assert np.array_equal(plain.values, extrapolated.values)


def adaptive(tolerance: float, **extrapolation) -> CouplingSettings:
    return CouplingSettings(
        ExtrapolationSettings(**extrapolation), StepControl(tolerance, max_step=0.2, min_step=0.001)
    )


def test_the_adaptive_step_converges_as_the_tolerance_falls(tmp_path, stateful_toys):
    """The SSD's DefaultExperiment gives the stop (2 s) and the first step (0.1 s)."""
    system = loop(tmp_path / "loop", stateful_toys)
    runs = [
        run_scenario(ScenarioSpec(system, algorithm="adaptive", coupling=adaptive(tol, order=1, lead=0.75)))
        for tol in (1e-2, 1e-3, 1e-4)
    ]
    errors = [error_against_exp(r) for r in runs]
    points = [r.report.communication_points for r in runs]
    assert all(r.report.end_time == 2.0 for r in runs)
    assert errors[0] > errors[1] > errors[2] and errors[2] < errors[0] / 10, errors
    assert points[0] < points[1] < points[2], points
    steps = np.diff(runs[1].result.time)
    assert steps.max() > 2 * steps.min()  # it does adapt: x decays, the steps grow
    counts = [int(n) for n in re.findall(r"(\d+) accepted", runs[1].report.note)[:1]]
    assert counts == [points[1] - 1]  # its note counts what it flew (every point after the start)
    low, high = map(float, re.search(r"steps ([\d.e-]+) to ([\d.e-]+) ms", runs[1].report.note).groups())
    assert (low, high) == pytest.approx((1e3 * steps.min(), 1e3 * steps.max()), rel=1e-5)


def test_an_adaptive_run_refuses_fmus_without_state(tmp_path, toy_fmu_dir):  # noqa: F811
    system = loop(tmp_path / "loop", toy_fmu_dir)
    with pytest.raises(ConfigurationError, match="Gain.fmu.*canGetAndSetFMUstate"):
        run_scenario(ScenarioSpec(system, algorithm="adaptive"))


RELEASES = {"t_release_right": 1.2345, "t_release_left": 2.0}


def test_the_adaptive_step_lands_on_release_times_exactly():
    overrides = tuple(Override("PayloadRelease", k, v) for k, v in RELEASES.items())
    coupling = CouplingSettings(
        ExtrapolationSettings(1, 0.75), StepControl(1e-3, max_step=0.1, min_step=0.01)
    )
    spec = ScenarioSpec(
        "calm", stop_time=3.0, processes=1, algorithm="adaptive", overrides=overrides, coupling=coupling
    )
    result = run_scenario(spec).result
    for t_release in RELEASES.values():
        k = int(np.flatnonzero(result.time == t_release)[0])
        mass = result["PayloadRelease.mass"]
        assert mass[k - 1] > mass[k]  # the release is seen at its own time, not a step late
    assert np.all(np.diff(result.time) > 0) and result.time[-1] == 3.0


def test_a_step_rolled_back_and_taken_again_gives_the_same_bits(monkeypatch):
    """In turbulence (random streams, filters), every other step is taken, rolled back, taken again."""
    coupling = CouplingSettings(
        ExtrapolationSettings(1, 0.75), StepControl(1e-3, max_step=0.05, min_step=0.01)
    )
    spec = ScenarioSpec("simultaneous", stop_time=1.5, processes=1, algorithm="adaptive", coupling=coupling)
    straight = run_scenario(spec).result
    attempt, calls = AdaptiveJacobi._attempt, []

    def twice(self, t: float, h: float) -> float:
        calls.append(t)
        if len(calls) % 2:
            attempt(self, t, h)
            self._roll_back(t)
        return attempt(self, t, h)

    monkeypatch.setattr(AdaptiveJacobi, "_attempt", twice)
    again = run_scenario(spec).result
    assert len(calls) > 10 and np.any(straight["Wind.wind_x"] != 0.0)
    assert np.array_equal(straight.time, again.time) and np.array_equal(straight.values, again.values)


@pytest.mark.parametrize(
    ("options", "words"),
    [
        (["--extrapolation", "3"], ["--extrapolation", "0, 1 or 2"]),
        (["--extrapolate", "G.u"], ["--extrapolate", "Component.input=ORDER"]),
        (["--extrapolate", "Z.q=1"], ["--extrapolate", "'Z.q'", "not a connected Real input"]),
        (["--extrapolation-lead", "-1"], ["--extrapolation-lead", "0 to 10 steps"]),
        (["--algorithm", "gauss-seidel", "--extrapolation", "1"], ["--algorithm", "jacobi or adaptive"]),
        (["--algorithm", "adaptive"], ["--algorithm", "canGetAndSetFMUstate"]),
        (["--algorithm", "adaptive", "--tolerance", "0"], ["--tolerance", "positive"]),
        (["--algorithm", "adaptive", "--min-step", "0.5", "--max-step", "0.1"], ["--min-step", "above"]),
        (["--tolerance", "1e-3"], ["--tolerance", "adaptive only", "not to jacobi"]),
        (["--algorithm", "gauss-seidel", "--max-step", "0.1"], ["--max-step", "not to gauss-seidel"]),
        (["--min-step", "0.001", "--extrapolation", "1"], ["--min-step", "adaptive only"]),
        (["--extrapolation-lead", "0.75"], ["--extrapolation-lead", "extrapolated inputs only"]),
    ],
)
def test_bad_coupling_options_are_one_line_with_exit_code_2(tmp_path, toy_fmu_dir, capsys, options, words):  # noqa: F811
    system = loop(tmp_path / "loop", toy_fmu_dir)
    assert main(["run", str(system), "--out", str(tmp_path / "o"), *options]) == EXIT_BAD_INPUT
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("vtol-cosim: error:"), err
    assert all(w in err for w in words), err


def test_the_cli_runs_the_adaptive_algorithm(tmp_path, stateful_toys, capsys):
    system = loop(tmp_path / "loop", stateful_toys)
    out = tmp_path / "o"
    assert (
        main(["run", str(system), "--out", str(out), "--algorithm", "adaptive", "--extrapolation", "1"]) == 0
    )
    assert math.isclose(float((out / "results.csv").read_text().splitlines()[-1].split(",")[0]), 2.0)
    assert re.search(r"^  adaptive steps: \d+ accepted, \d+ rejected", capsys.readouterr().out, re.MULTILINE)


@pytest.mark.parametrize(("order", "ratio"), [(0, 2.0), (1, 4.0)])
def test_without_integral_action_order_one_makes_the_flight_second_order(order, ratio):
    """Against the monolithic reference (both with Ki_t = Ki_r = 0): the lead cancels the loop's delay,
    and what is left of the first-order error with the gains is the Controller's rectangle-rule
    integrals (docs/coupling-error.md)."""
    case = StudyCase("short, no integral action", 8.0, 14.0, stop_time=20.0)
    cores = case.cores()
    cores = replace(cores, controller=replace(cores.controller, Ki_t=0.0, Ki_r=0.0))
    reference = fly_reference(np.arange(round(20.0 / REFERENCE_GRID) + 1) * REFERENCE_GRID, cores)
    overrides = [Override("PayloadRelease", k, v) for k, v in case.overrides().items()]
    overrides += [Override("Controller", "Ki_t", 0.0), Override("Controller", "Ki_r", 0.0)]
    coupling = CouplingSettings(ExtrapolationSettings(order=order, lead=0.75))
    errors = []
    for h in (0.02, 0.01):
        spec = ScenarioSpec(
            "calm", stop_time=20.0, step_size=h, overrides=tuple(overrides), coupling=coupling
        )
        result = run_scenario(replace(spec, processes=1)).result
        index = np.round(result.time / REFERENCE_GRID).astype(int)
        errors.append(float(np.max(np.abs(result["Plant.z"] - reference.outputs["z"][index]))))
    assert errors[0] / errors[1] == pytest.approx(ratio, rel=0.05), errors


def test_in_wind_the_gusts_are_named_and_left_out_of_the_estimate_instead_of_crawling():
    """Issue 26: with the default settings in turbulence the gusts miss their prediction by more than
    the tolerance at any step (white noise held over 2 ms: the miss shrinks like sqrt(h)); after
    DISTURBANCE_STEPS forced min steps each is left out of the estimate and named, and the flight
    goes on at longer steps (before: 1 ms every step). In calm air nothing is left out."""
    windy = run_scenario(ScenarioSpec("staggered", stop_time=3.0, processes=1, algorithm="adaptive"))
    note = windy.report.note
    assert "left out of the step's error estimate" in note and "Plant.wind_z" in note, note
    assert windy.report.communication_points < 3.0 / 0.002, note  # a mean step over 2 ms, not 1 ms
    calm = run_scenario(ScenarioSpec("calm", stop_time=3.0, processes=1, algorithm="adaptive"))
    assert "left out" not in calm.report.note and "warning" not in calm.report.note, calm.report.note


def test_a_run_mostly_at_the_min_step_names_the_inputs_that_forced_it():
    """A tolerance no step can meet (order 1, 1e-9): most steps are forced at the min step; the note
    says so and names the inputs that forced them."""
    coupling = CouplingSettings(step_control=StepControl(1e-9, max_step=0.05, min_step=0.01))
    run = run_scenario(
        ScenarioSpec("calm", stop_time=1.0, processes=1, algorithm="adaptive", coupling=coupling)
    )
    note = run.report.note
    assert "warning: most steps" in note and "forced by Controller." in note, note
