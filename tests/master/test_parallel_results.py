"""Two processes never change results: the short flight of tests/performance/test_results.py, with Jacobi
over two processes, is bit-identical to the reference made in one process, in memory and in
results.csv, for the default share of the components and for another one.

Tolerance: none (as there): each FMU does the same floating-point operations on the same inputs
whichever process runs it, and the routes apply the same factors and offsets.
"""

from __future__ import annotations

import platform

import numpy as np
import pytest
from performance.test_results import OVERRIDES, STOP, archive, reference  # noqa: F401 (fixtures)
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario

SHARES = (None, ("Controller", "Wind", "Trajectory"), ("Plant",))
X86_64_ONLY = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="two processes run on x86-64 only"
)


@X86_64_ONLY
@pytest.mark.parametrize("share", SHARES, ids=["default-share", "controller-wind-trajectory", "plant"])
def test_two_processes_fly_the_reference_bit_for_bit(archive, reference, share, tmp_path):  # noqa: F811
    spec = ScenarioSpec(
        archive,
        out_dir=tmp_path,
        stop_time=STOP,
        overrides=OVERRIDES,
        outputs=Outputs(csv=True, mat=False, summary=False, plots=False),
        processes=2,
        worker_components=share,
    )
    run = run_scenario(spec)
    result, expected = run.result, reference["jacobi_values"]
    assert result.columns == tuple(reference["columns"].tolist())
    assert np.array_equal(result.time, reference["jacobi_time"])
    assert np.array_equal(result.values, expected)
    _header, *rows = (tmp_path / "results.csv").read_text().splitlines()
    csv = np.array([[float(v) for v in row.split(",")] for row in rows])
    assert np.array_equal(csv[:, 0], result.time) and np.array_equal(csv[:, 1:], expected)
    assert run.report.timings.waiting > 0.0  # it did run in two processes


def test_gauss_seidel_with_two_processes_is_refused_in_one_line(archive):  # noqa: F811
    from vtol_cosim.errors import ConfigurationError

    with pytest.raises(ConfigurationError, match=r"^processes: 2 processes need the jacobi algorithm"):
        run_scenario(ScenarioSpec(archive, stop_time=STOP, algorithm="gauss-seidel", processes=2))
