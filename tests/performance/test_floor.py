"""The benchmark's physics floor (`benchmarks/floor.py`) flies exactly our Jacobi co-simulation.

The floor is what no co-simulation of our FMUs can beat: the five cores in one Python loop with
nothing else. It is only a fair floor if it is the same computation, so its Plant state is held
bit-identical to our master's Jacobi run of the five built FMUs (tolerance none: same cores, same
inputs, same floating-point operations in the same order; any difference means the floor does
something our FMUs do not). The flight: 3 s from the ground in turbulence, the right store off
the grid at 1.005 s (a split step) and the left one at 2.5 s.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from vtol_cosim.master.execution import Execution, TimeGrid
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

FLOOR_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "floor.py"
OVERRIDES = (
    Override("PayloadRelease", "t_release_right", 1.005),
    Override("PayloadRelease", "t_release_left", 2.5),
)


def _floor_module():
    """benchmarks/floor.py (benchmarks/ is a folder of scripts, not a package)."""
    if "vtol_benchmark_floor" not in sys.modules:
        spec = importlib.util.spec_from_file_location("vtol_benchmark_floor", FLOOR_PATH)
        module = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = module  # dataclasses look their module up there
        spec.loader.exec_module(module)
    return sys.modules["vtol_benchmark_floor"]


@pytest.fixture(scope="module")
def archive(scenario_archive) -> Path:
    return scenario_archive("staggered")


def test_the_floor_is_our_jacobi_flight_bit_for_bit(archive):
    floor = _floor_module()
    grid = TimeGrid(0.0, 3.0, 0.01)
    with open_system(archive) as system:
        plan = make_plan(system, OVERRIDES)
        sink = MemorySink()
        Execution(plan, grid, "jacobi", [sink]).run()
    result = sink.result()
    rows: list[list[float]] = []
    floor.fly(
        floor.core_parameters(plan),
        grid.start,
        floor.communication_points(plan, grid),
        lambda t, state: rows.append([t, *(getattr(state, n) for n in floor.PLANT_OUTPUTS)]),
    )
    table = np.array(rows)
    assert np.array_equal(table[:, 0], result.time) and 1.005 in result.time.tolist()
    for k, name in enumerate(floor.PLANT_OUTPUTS, start=1):
        assert np.array_equal(table[:, k], result[f"Plant.{name}"]), name
    assert result["Plant.z"][-1] > 0.05 and np.ptp(result["Wind.wind_x"]) > 0.1  # it flew, in turbulence


def test_the_floor_takes_every_parameter_from_the_plan(archive):
    """The scenario's bindings and the overrides reach the cores; the rest are the FMU defaults."""
    floor = _floor_module()
    with open_system(archive) as system:
        params = floor.core_parameters(make_plan(system, OVERRIDES + (Override("Wind", "W20", 15.4),)))
    assert (params.stores.t_release_right, params.stores.t_release_left) == (1.005, 2.5)
    assert params.wind.W20 == 15.4 and params.plant.max_substep == 0.01
