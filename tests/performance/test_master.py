"""The master's fast paths change nothing: a permuted buffer layout, reading only connected outputs
when nothing records, and memory that does not grow with the flight.

The buffers hold each component's connected outputs first (routing.py), so that a run without
recording reads them with one call; the recorder then gathers the columns back into the plan's
order. The real system happens to connect its outputs in modelDescription order already, so the
first test rewires it: Plant.wind_z comes from Wind.w_gust (output 6) instead of Wind.wind_z
(output 3), which are the same numbers (the vertical turbulence), so the rewired flight must be
bit-identical to the real one, recorded or not. The Wind's buffer slots then hold wind_x, wind_y,
w_gust, wind_z, u_gust, ...: a recorder that did not gather would put wind_z's value in the u_gust
column, which the comparison with the real run catches.
"""

from __future__ import annotations

import dataclasses
import os
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_system
from vtol_cosim.errors import OutputError
from vtol_cosim.master.execution import Execution, TimeGrid
from vtol_cosim.outputs.recorders import CsvSink, MemorySink
from vtol_cosim.plan.resolve import Routes, make_plan
from vtol_cosim.ssp.reader import open_system

GRID = TimeGrid(0.0, 2.0, 0.01)


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("simultaneous")


def _slot(plan, component: str, output: str) -> int:
    k = plan.index(component)
    return plan.output_offsets["Real"][k] + plan.components[k].outputs["Real"].index(output)


def _wind_z_from_w_gust(plan):
    """The plan with Plant.wind_z fed from Wind.w_gust."""
    moved = {_slot(plan, "Wind", "wind_z"): _slot(plan, "Wind", "w_gust")}
    plant = plan.index("Plant")
    routes = list(plan.routes)
    real = routes[plant]["Real"]
    source = np.array([moved.get(int(s), int(s)) for s in real.source], dtype=np.intp)
    routes[plant] = {**routes[plant], "Real": Routes(source, real.target, real.factor, real.offset)}
    return dataclasses.replace(plan, routes=tuple(routes))


def _run(plan, sinks):
    execution = Execution(plan, GRID, "jacobi", sinks)
    execution.run()
    return execution


def test_a_permuted_layout_records_in_plan_order_and_flies_the_same(archive):
    with open_system(archive) as system:
        plan = make_plan(system)
        rewired = _wind_z_from_w_gust(plan)
        reference, recorded = MemorySink(), MemorySink()
        _run(plan, [reference])
        execution = _run(rewired, [recorded])
        unrecorded = _run(rewired, [])
    position = execution.buffers.output_position["Real"]
    first = _slot(plan, "Wind", "wind_x")  # the Wind's first slot
    order = [_slot(plan, "Wind", n) for n in ("wind_x", "wind_y", "w_gust", "wind_z", "u_gust")]
    assert list(position[order]) == [first, first + 1, first + 2, first + 3, first + 4]
    a, b = reference.result(), recorded.result()
    assert b.columns == a.columns and np.array_equal(b.time, a.time)
    assert np.array_equal(b.values, a.values)  # the same flight, every column in its place
    assert np.array_equal(b["Wind.wind_z"], b["Wind.w_gust"])
    assert not np.array_equal(b["Wind.wind_z"], b["Wind.u_gust"])
    # without recording only connected outputs are read: they end where the recorded run ends
    for name in ("Plant.z", "Plant.psi", "Controller.omega3", "Wind.w_gust", "Trajectory.r_ref"):
        component, variable = name.split(".")
        end = unrecorded.buffers.outputs["Real"][position[_slot(plan, component, variable)]]
        assert end == a[name][-1], name


def test_without_recording_unconnected_outputs_are_not_read(archive):
    """Controller.thrust is connected to nothing: it keeps the value read at the start."""
    with open_system(archive) as system:
        plan = make_plan(system)
        execution = _run(plan, [])
    position = execution.buffers.output_position["Real"]
    thrust = execution.buffers.outputs["Real"][position[_slot(plan, "Controller", "thrust")]]
    omega = execution.buffers.outputs["Real"][position[_slot(plan, "Controller", "omega1")]]
    start = MemorySink()
    with open_system(archive) as system:
        Execution(make_plan(system), TimeGrid(0.0, 0.01, 0.01), "jacobi", [start]).run()
    assert thrust == start.result()["Controller.thrust"][0]
    assert omega != start.result()["Controller.omega1"][0]


def _traced_peak(folder: Path, steps: int, tmp_path: Path) -> int:
    with open_system(folder) as system:
        plan = make_plan(system)
        grid = TimeGrid(0.0, steps * 0.01, 0.01)
        tracemalloc.start()
        try:
            Execution(plan, grid, "jacobi", [CsvSink(tmp_path / f"{steps}.csv")]).run()
            return tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()


@pytest.mark.slow
def test_memory_does_not_grow_with_the_flight(tmp_path, toy_fmu_dir):  # noqa: F811
    """Streaming to results.csv, 10x the steps must not raise the traced peak (within 64 kB, the
    noise of one-off caches): nothing in the loop keeps per-step state."""
    folder = write_system(
        tmp_path / "sys",
        [gain(k=-1.0), integrator(x0=1.0)],
        [Link("I.x", "G.u"), Link("G.y", "I.u")],
        fmu_dir=toy_fmu_dir,
    )
    _traced_peak(folder, 100, tmp_path)  # first-use caches (imports, schemas) out of the way
    short, long = _traced_peak(folder, 2000, tmp_path), _traced_peak(folder, 20000, tmp_path)
    assert long - short < 64 * 1024, (short, long)


def _csv_values(path: Path) -> np.ndarray:
    rows = path.read_text().splitlines()[1:]
    return np.array([[float(v) for v in row.split(",")] for row in rows])


def test_results_csv_from_the_writer_process_holds_the_same_doubles(tmp_path):
    """Blocks go to the CSV writer process (short runs are written in-process): either way every
    value reads back as the same double (shortest round-trip decimals), in order, header first."""
    rng = np.random.default_rng(3)
    blocks = [rng.standard_normal((1024, 4)) * 10.0 ** rng.integers(-300, 300, (1024, 4)) for _ in range(2)]
    blocks.append(np.array([[0.0, -0.0, 1.0, np.inf], [np.nan, 5e-324, 1e22, 0.1]]))
    for name, chunks in (("long", blocks), ("short", blocks[2:])):
        sink = CsvSink(tmp_path / f"{name}.csv")
        sink.open(("A.x", "A.y", "B.z"))
        for rows in chunks:
            sink.write(rows)
        sink.close()
        assert (tmp_path / f"{name}.csv").read_text().splitlines()[0] == "time,A.x,A.y,B.z"
        got, expected = _csv_values(tmp_path / f"{name}.csv"), np.vstack(chunks)
        assert np.array_equal(got, expected, equal_nan=True)
        assert np.array_equal(np.signbit(got), np.signbit(expected))


def test_a_failing_csv_writer_is_reported_with_the_file(tmp_path):
    """The writer process writes through the descriptor it inherits: /dev/full behind it makes every
    write fail with ENOSPC, as a full disk does."""
    sink = CsvSink(tmp_path / "results.csv")
    sink.open(("A.x",))
    full = os.open("/dev/full", os.O_WRONLY)
    os.dup2(full, sink._fd)
    os.close(full)
    sink.write(np.zeros((1024, 2)))
    with pytest.raises(OutputError, match="results.csv: the CSV writer failed: cannot write: No space left"):
        sink.close()
