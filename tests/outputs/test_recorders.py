"""Recorders: CSV and .mat hold the same numbers, stamped with the time after each step.

The integrator is fed u = 1 (a gain with k = 0 and offset 1 on the connection) from x0 = 2, so
x(t) = 2 + t exactly: a row stamped with the time before its step would read x = 2 + t + h.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from fmus.fixtures import toy_fmu_dir  # noqa: F401 (fixture)
from fmus.systems import Link, gain, integrator, write_decay, write_system
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.outputs.mat_file import read_mat
from vtol_cosim.outputs.recorders import BLOCK_ROWS, CsvSink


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


def test_results_csv_has_the_same_bytes_from_the_writer_process_and_from_the_run(tmp_path, toy_fmu_dir):  # noqa: F811
    """One flight (x' = -x, 2501 rows): its results.csv, streamed by the writer process in full
    blocks, byte for byte what the run writes itself from the same rows handed in short blocks."""
    folder = write_decay(tmp_path / "sys", toy_fmu_dir, stop=25.0, step=0.01)
    run = run_scenario(
        ScenarioSpec(folder, out_dir=tmp_path / "out", outputs=Outputs(plots=False, mat=False))
    )
    rows = np.column_stack([run.result.time, run.result.values])
    assert len(rows) == 2501 and np.allclose(rows[:, 2], np.exp(-rows[:, 0]), rtol=0, atol=0.01)
    here = CsvSink(tmp_path / "here.csv")
    here.open(run.result.columns)
    for start in range(0, len(rows), BLOCK_ROWS - 1):  # shorter than a block: no writer process
        here.write(rows[start : start + BLOCK_ROWS - 1])
    assert here._writer is None
    here.close()
    assert (tmp_path / "out" / "results.csv").read_bytes() == (tmp_path / "here.csv").read_bytes()
