"""Communication points on event times, and time from the integer step counter.

A Step toy switches its output from 0 to 1 at the first point at or after t_event, and an
integrator integrates it, so x(T) = T - t_event exactly if and only if a point lies on t_event.
h = 0.03 s, t_event = 0.1 s: without alignment the switch happens at 0.12 s and x(0.3) = 0.18.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, Toy, integrator, write_system
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master.execution import Execution, TimeGrid, event_points
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

H, T_EVENT, STOP = 0.03, 0.1, 0.3


def step_system(tmp_path, toy_fmu_dir, events: str | None):  # noqa: F811
    step = Toy("S", "Step", (("y", "output", "m/s"),), {"t_event": T_EVENT}, events=events)
    return write_system(
        tmp_path, [step, integrator()], [Link("S.y", "I.u")], stop=STOP, step=H, fmu_dir=toy_fmu_dir
    )


GRID = TimeGrid(0.0, STOP, H)


def run(folder, algorithm="jacobi", grid=GRID):
    with open_system(folder) as system:
        plan = make_plan(system)
        sink = MemorySink()
        report = Execution(plan, grid, algorithm, [sink]).run()
        return plan, report, sink.result()


def test_a_point_lands_exactly_on_the_event(tmp_path, toy_fmu_dir):  # noqa: F811
    plan, report, result = run(step_system(tmp_path, toy_fmu_dir, "t_event"))
    assert [e.time for e in plan.events] == [T_EVENT]
    assert T_EVENT in result.time.tolist()
    assert result["I.x"][-1] == pytest.approx(STOP - T_EVENT, abs=1e-12)
    assert report.grid_steps == 10 and report.communication_points == 12  # t0, 10 grid points, the event


def test_without_the_event_annotation_the_switch_comes_late(tmp_path, toy_fmu_dir):  # noqa: F811
    """The counter-case that shows the alignment matters: x(0.3) = 0.3 - 0.12."""
    _, _, result = run(step_system(tmp_path, toy_fmu_dir, None))
    assert result["I.x"][-1] == pytest.approx(STOP - 0.12, abs=1e-12)


def test_the_grid_after_a_split_step_is_unchanged(tmp_path, toy_fmu_dir):  # noqa: F811
    """Every other point is t0 + n h computed from the counter, bit for bit, not accumulated."""
    _, _, result = run(step_system(tmp_path, toy_fmu_dir, "t_event"))
    grid = [t for t in result.time.tolist() if t != T_EVENT]
    assert grid == [min(n * H, STOP) for n in range(11)]


def test_gauss_seidel_steps_the_source_first_so_the_integrator_sees_the_switch_at_once(tmp_path, toy_fmu_dir):  # noqa: F811
    """S steps to 0.1 and outputs 1; I then integrates 1 over the same split step [0.09, 0.1]: x = 0.21."""
    _, _, result = run(step_system(tmp_path, toy_fmu_dir, "t_event"), "gauss-seidel")
    assert result["I.x"][-1] == pytest.approx(STOP - 0.09, abs=1e-12)


def test_events_on_grid_points_or_outside_the_run_add_no_points(tmp_path, toy_fmu_dir):  # noqa: F811
    with open_system(step_system(tmp_path, toy_fmu_dir, "t_event")) as system:
        plan = make_plan(system)
    assert event_points(plan, TimeGrid(0.0, 1.0, 0.05)) == []  # 0.1 = 2 h
    assert event_points(plan, TimeGrid(0.0, 0.05, 0.03)) == []  # after the stop
    assert event_points(plan, TimeGrid(0.0, 1.0, 0.03)) == [T_EVENT]


def test_last_step_is_shortened_to_end_on_the_stop_time():
    grid = TimeGrid(0.0, 1.0, 0.3)
    assert grid.steps == 4 and [grid.point(n) for n in range(5)] == [0.0, 0.3, 0.6, 0.8999999999999999, 1.0]
    assert np.isclose(TimeGrid(0.0, 300.0, 0.01).point(20000), 200.0, rtol=0, atol=0)


@pytest.mark.parametrize(
    ("times", "what", "message"),
    [
        ((0.0, math.inf, 0.1), "stop", "must be finite, not inf"),
        ((0.0, -1.0, 0.1), "stop", "stop time -1 s must be after the start time 0 s"),
        ((0.0, 1.0, 0.0), "step", "step must be positive, not 0 s"),
        ((0.0, 1.0, 2.0), "step", r"step 2 s is longer than the run \(0 s to 1 s\)"),
        ((0.0, 1e12, 0.1), "steps", r"0 s to 1e\+12 s at a step of 0.1 s is 1e\+13 steps, more than 1e\+08"),
    ],
)
def test_the_one_time_grid_check_refuses_bad_grids_naming_their_place(times, what, message):
    """TimeGrid checks every grid it is made with (run_scenario only tells it where each time came
    from): by default blaming the argument stop or step (too many steps: the step), else the place given."""
    default = "stop" if what == "stop" else "step"
    with pytest.raises(ConfigurationError, match=f"^{default}: {message}$"):
        TimeGrid(*times)
    with pytest.raises(ConfigurationError, match=f"^x.ssd: E: {message}$"):
        TimeGrid(*times, places={what: {"file": "x.ssd", "element": "E"}})
