"""The whole system in libcosim, from `simultaneous.ssp` exactly as `vtol-cosim build` packs it (issue 6).

1. libcosim loads the archive unchanged, takes the step of its OSP annotation and runs all five FMUs.
2. The 300 s flight at the same fixed step (10 ms): our orchestrator in Jacobi mode and libcosim
   agree within 1e-3 in every Plant output (m, rad, m/s, rad/s). Both are Jacobi with zero-order hold
   and the same initialisation, so they differ only where floating point does (libcosim's clock is
   integer nanoseconds, ours t0 + n h in floats); 1e-3 is the bound the issue sets, far above that.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

FMUS = ("Plant", "Wind", "Controller", "Trajectory", "PayloadRelease")
PLANT_OUTPUTS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "speed")
STEP, STOP = 0.01, 300.0


@pytest.fixture(scope="module")
def simultaneous(scenario_archive) -> Path:
    """`simultaneous.ssp` packed from freshly built FMUs."""
    return scenario_archive("simultaneous")


def test_libcosim_runs_the_whole_system_from_the_archive_unchanged(simultaneous):
    """Its own step (the OSP annotation), all five components, 2 s: every output finite, the
    airframe lifting off the ground (z > 0 by 2 s: the take-off has begun)."""
    from vtol_cosim.interop import run_with_libcosim

    frame = run_with_libcosim(simultaneous, None, 2.0)
    assert {c.split(".")[0] for c in frame.columns[1:]} == set(FMUS)
    assert np.allclose(np.diff(frame["time"]), STEP, rtol=0, atol=1e-12)
    assert np.isfinite(frame.to_numpy(dtype=float)).all()
    assert frame["Plant.z"].iloc[-1] > 0.0


@pytest.mark.slow
def test_our_jacobi_and_libcosim_fly_the_same_300_s(simultaneous):
    from vtol_cosim.interop import run_with_libcosim
    from vtol_cosim.master.execution import Execution, TimeGrid
    from vtol_cosim.outputs.recorders import MemorySink
    from vtol_cosim.plan.resolve import make_plan
    from vtol_cosim.ssp.reader import open_system

    columns = [f"Plant.{name}" for name in PLANT_OUTPUTS]
    theirs = run_with_libcosim(simultaneous, STEP, STOP, variables=columns)
    with open_system(simultaneous) as system:
        sink = MemorySink()
        Execution(make_plan(system), TimeGrid(0.0, STOP, STEP), "jacobi", [sink]).run()
    ours = sink.result()
    assert len(ours.time) == len(theirs) == round(STOP / STEP) + 1
    np.testing.assert_allclose(ours.time, theirs["time"], rtol=0, atol=1e-9)
    worst = {c: float(np.max(np.abs(ours[c] - theirs[c].to_numpy()))) for c in columns}
    print("largest |ours - libcosim| per Plant output:", worst)
    assert max(worst.values()) <= 1e-3, worst
