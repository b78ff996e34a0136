"""The compiled Jacobi loop (master/compiled_loop.py, step_kernel.c) against the Python loop it
replaces: the same recorded bits, the same report and the same failures, on the study's flight
(events off the grid, more points than a recorder block, every output or the summary's columns),
on a chain with a linear transformation and a Boolean connection (its closed form too), and where
an FMU fails, ends the simulation or gives a non-finite output at a given step. Where it cannot fly
(another algorithm, an observer of every point) the Python loop does."""

from __future__ import annotations

from pathlib import Path

import pytest
from corpus.cases import BASE_SSD, changed
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toys import HAVE_GCC
from interop_fmus import toy_ssp
from interop_fmus.fixtures import toys  # noqa: F401 (fixture)
from vtol_cosim.api import ScenarioSpec, checked_plan, open_source
from vtol_cosim.master.compiled_loop import library_path
from vtol_cosim.master.coupling_settings import CouplingSettings
from vtol_cosim.master.execution import Execution
from vtol_cosim.master.extrapolation import ExtrapolationSettings
from vtol_cosim.master.registry import make_algorithm
from vtol_cosim.outputs.recorders import BLOCK_ROWS, MemorySink
from vtol_cosim.plan.checks import Override
from vtol_cosim.study.summary import SUMMARY_COLUMNS

pytestmark = pytest.mark.skipif(
    library_path() is None, reason="the compiled loop was not built (no compiler)"
)


def fly(
    source,
    compiled: bool,
    stop: float,
    algorithm=None,
    record=None,
    overrides=(),
    observer=None,
    progress=None,
):
    """(recorded rows, report, the exception that stopped the run or None) of one run; `algorithm`
    makes the run's algorithm from its grid (default: Jacobi)."""
    source = source if isinstance(source, str) else Path(source)
    spec = ScenarioSpec(source, stop_time=stop, overrides=overrides)
    with open_source(spec.source) as system:
        grid, plan = checked_plan(system, spec)
        sink = MemorySink()
        coupling = "jacobi" if algorithm is None else algorithm(grid)
        execution = Execution(plan, grid, coupling, [sink], progress, recorded=record, compiled=compiled)
        if observer is not None:
            execution.observers.append(observer)
        error = None
        try:
            execution.run()
        except Exception as raised:  # noqa: BLE001 - compared between the two loops
            error = raised
        return sink.rows(), execution.report, error


def same_run(source, stop: float, **options):
    """Fly with both loops; assert the same rows to the bit, report and error; the compiled run's."""
    rows, report, error = fly(source, True, stop, **options)
    python_rows, python_report, python_error = fly(source, False, stop, **options)
    assert report.compiled and not python_report.compiled
    assert rows.shape == python_rows.shape
    assert rows.tobytes() == python_rows.tobytes()
    for name in ("grid_steps", "communication_points", "end_time", "ended", "initialization_iterations"):
        assert getattr(report, name) == getattr(python_report, name), name
    assert (type(error), str(error)) == (type(python_error), str(python_error))
    return rows, report, error


@pytest.mark.parametrize("record", [None, SUMMARY_COLUMNS], ids=["every output", "the summary's columns"])
def test_the_study_flies_bit_for_bit_with_a_release_between_grid_points(record):
    release = Override("PayloadRelease", "t_release_right", 10.005)  # an event between two grid points
    rows, report, error = same_run("staggered", 12.0, record=record, overrides=(release,))
    assert error is None and report.grid_steps == 1200
    assert len(rows) == 1202 > BLOCK_ROWS  # the grid's points, the start and the release
    assert 10.005 in rows[:, 0]


def test_a_linear_transformation_and_a_boolean_connection_fly_bit_for_bit(tmp_path, toys):  # noqa: F811
    archive = toy_ssp.write_ssp(tmp_path / "chain.ssp", toys)
    rows, report, error = same_run(archive, 1.0)
    assert error is None and report.grid_steps == 100
    reference = toy_ssp.chain_reference(100, 0.01)
    columns = {name: k + 1 for k, name in enumerate(report_columns(archive))}
    assert rows[-1, columns["Integrator.x"]] == pytest.approx(reference[-1].integrator_x, rel=1e-12)


def report_columns(archive: Path) -> tuple[str, ...]:
    spec = ScenarioSpec(archive)
    with open_source(spec.source) as system:
        return checked_plan(system, spec)[1].columns


needs_gcc = pytest.mark.skipif(not HAVE_GCC, reason="CFault is compiled with gcc")


@needs_gcc
@pytest.mark.parametrize(
    ("mode", "words"),
    [
        (1, "fmi2DoStep at t = 0.3 s: returned error"),
        (2, "fmi2DoStep at t = 0.3 s: returned discard"),
        (4, "fmi2GetReal at t = 0.4 s: returned error"),
        (5, "output 'y' is nan"),
    ],
    ids=["doStep error", "doStep discard", "getReal error", "NaN output"],
)
def test_a_failing_fmu_stops_both_loops_at_the_same_point_with_the_same_error(mode, words, workspace):  # noqa: F811
    folder = workspace.system(changed(BASE_SSD, 'source="Faulty.fmu"', 'source="CFault.fmu"'))
    workspace.write(folder / "CFault.fmu", (workspace.fmu_dir / "CFault.fmu").read_bytes())
    failing = (Override("F", "mode", mode), Override("F", "t_fail", 0.3))
    rows, report, error = same_run(folder, 1.0, overrides=failing)
    assert error is not None and words in str(error)
    assert list(rows[:, 0]) == pytest.approx([0.0, 0.1, 0.2, 0.3][: len(rows)])


def test_progress_is_reported_at_the_same_points_by_both_loops():
    """Every `steps // 200` grid steps: every 15 in a 30 s flight of 3000 steps."""
    reported: dict[bool, list[float]] = {True: [], False: []}
    for compiled in (True, False):
        _, report, error = fly("simultaneous", compiled, 30.0, progress=reported[compiled].append)
        assert error is None and report.compiled == compiled
    assert reported[True] == reported[False] == pytest.approx([0.15 * k for k in range(1, 201)])


def test_an_observer_of_every_point_is_called_at_every_point_by_the_python_loop():
    seen: list[float] = []
    rows, report, error = fly("simultaneous", True, 0.5, observer=seen.append)
    assert error is None and not report.compiled
    assert seen == list(rows[:, 0])


ALGORITHMS = {
    "gauss-seidel": lambda grid: make_algorithm("gauss-seidel", grid.steps),
    "extrapolated jacobi": lambda grid: make_algorithm(
        "jacobi", grid.steps, coupling=CouplingSettings(ExtrapolationSettings(order=1))
    ),
    "adaptive": lambda grid: make_algorithm(
        "adaptive", grid.steps, coupling=CouplingSettings().for_run("adaptive", grid.step)
    ),
}


@pytest.mark.parametrize("algorithm", ALGORITHMS.values(), ids=ALGORITHMS.keys())
def test_other_algorithms_fly_in_python(algorithm):
    _, report, error = fly("simultaneous", True, 0.2, algorithm=algorithm)
    assert error is None and not report.compiled


def test_a_jacobi_that_steps_its_own_way_flies_its_own_step():
    """A subclass's `step` (here one that counts its calls) is never bypassed by the compiled loop."""
    from vtol_cosim.master.algorithms import Jacobi

    class Counting(Jacobi):
        steps = 0

        def step(self, t: float, h: float) -> None:
            Counting.steps += 1
            super().step(t, h)

    rows, report, error = fly("simultaneous", True, 0.5, algorithm=lambda grid: Counting())
    assert error is None and not report.compiled and Counting.steps == len(rows) - 1 == 50
