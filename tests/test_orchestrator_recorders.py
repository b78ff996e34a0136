"""Recorders: CSV and .mat hold the same numbers, stamped with the time after each step.

The integrator is fed u = 1 (a gain with k = 0 and offset 1 on the connection) from x0 = 2, so
x(t) = 2 + t exactly: a row stamped with the time before its step would read x = 2 + t + h.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_system
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.outputs.recorders import BLOCK_ROWS, read_mat


def test_csv_mat_and_memory_agree_and_are_stamped_after_the_step(tmp_path, toy_fmu_dir):  # noqa: F811
    folder = write_system(
        tmp_path / "sys",
        [gain(k=0.0), integrator(x0=2.0)],
        [Link("I.x", "G.u"), Link("G.y", "I.u", offset=1.0)],
        stop=25.0,
        step=0.01,
        fmu_dir=toy_fmu_dir,
    )
    run = run_scenario(ScenarioSpec(folder, out_dir=tmp_path / "out", outputs=Outputs(plots=False)))
    assert run.report.communication_points == 2501 > 2 * BLOCK_ROWS  # several blocks streamed
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(csv.columns) == ["time", "G.y", "I.x"]
    assert np.allclose(csv["I.x"], 2.0 + csv["time"], rtol=0, atol=1e-9)
    mat = read_mat(tmp_path / "out" / "results.mat")
    memory = run.result
    # CSV keeps full precision (shortest round-trip decimals), the .mat is binary: all three identical
    assert np.array_equal(csv["time"].to_numpy(), memory.time) and np.array_equal(mat.time, memory.time)
    for column in memory.columns:
        assert np.array_equal(csv[column].to_numpy(), memory[column])
        assert np.array_equal(mat[column], memory[column])
    assert memory.to_pandas().index.name == "time"
