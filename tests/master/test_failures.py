"""Failures during a run: named precisely, results kept up to them, every FMU instance freed."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pandas as pd
import pytest
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, Toy, gain, integrator, write_system
from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.errors import InitializationError, StepFailure
from vtol_cosim.master.execution import MAX_INITIALIZATION_ITERATIONS


def leftovers(prefix: str) -> set[Path]:
    return set(Path(tempfile.gettempdir()).glob(f"vtol_{prefix}_*"))


def test_a_non_finite_output_stops_the_run_with_component_variable_and_time(tmp_path, toy_fmu_dir):  # noqa: F811
    """x_{n+1} = x_n + h k x_n with k = 1e200 overflows on the second step: the gain's y is inf at 0.2 s."""
    folder = write_system(
        tmp_path / "sys",
        [gain("Boom", k=1e200), integrator(x0=1.0)],
        [Link("I.x", "Boom.u"), Link("Boom.y", "I.u")],
        fmu_dir=toy_fmu_dir,
    )
    before = leftovers("Boom") | leftovers("I")
    with pytest.raises(StepFailure) as error:
        run_scenario(ScenarioSpec(folder, out_dir=tmp_path / "out"))
    assert (error.value.component, error.value.time) == ("Boom", 0.2)
    assert str(error.value) == "Boom: fmi2GetReal at t = 0.2 s: output 'y' is inf"
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(csv["time"]) == [0.0, 0.1]  # every point before the failure
    assert json.loads((tmp_path / "out" / "summary.json").read_text())["failure"] == str(error.value)
    assert leftovers("Boom") | leftovers("I") == before  # unpacked FMUs removed, instances freed


def test_initial_values_that_never_settle_are_reported(tmp_path, toy_fmu_dir):  # noqa: F811
    """Two adders y = u + 1 in a loop grow by 1 per sweep: the settling loop gives up after its bound."""
    adders = [Toy(n, "Adder", (("u", "input", "m"), ("y", "output", "m"))) for n in ("A", "B")]
    folder = write_system(tmp_path, adders, [Link("A.y", "B.u"), Link("B.y", "A.u")], fmu_dir=toy_fmu_dir)
    with pytest.raises(
        InitializationError, match=f"did not settle in {MAX_INITIALIZATION_ITERATIONS}"
    ) as error:
        run_scenario(ScenarioSpec(folder))
    assert "A.y" in str(error.value) and "B.y" in str(error.value)
