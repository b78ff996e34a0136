"""The paper's flight with the FMI 3.0 FMUs (issue 14): `vtol-cosim run ssp/fmi3/simultaneous.ssp`.

The same models behind another FMI version must fly the same flight: every Plant output within
1e-9 (m, m/s, rad, rad/s) of the FMI 2.0 flight at every one of the 30001 points. Both run as a
user runs them, the installed command in a fresh process, with the defaults.
"""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from corpus.cases import run_command
from interop.test_fmpy import PROJECT_FMUS
from vtol_cosim.build.fmus import pack_scenario


@pytest.mark.slow
def test_the_simultaneous_flight_with_fmi3_fmus_is_the_fmi2_flight(fmu3_path, scenario_archive, tmp_path):
    fmu3_dir = [fmu3_path(name) for name in PROJECT_FMUS][0].parent
    archives = {
        "fmi2": scenario_archive("simultaneous"),
        "fmi3": pack_scenario("simultaneous", fmu_dir=fmu3_dir, ssp_dir=tmp_path / "ssp" / "fmi3"),
    }
    flights = {}
    for version, archive in archives.items():
        done = run_command(["run", str(archive), "--out", str(tmp_path / version)], timeout=600)
        assert done.returncode == 0, f"{version}: {done.stderr}"
        flights[version] = pd.read_csv(tmp_path / version / "results.csv")
    fmi2, fmi3 = flights["fmi2"], flights["fmi3"]
    assert list(fmi3.columns) == list(fmi2.columns) and len(fmi3) == len(fmi2) == 30001
    np.testing.assert_array_equal(fmi3["time"], fmi2["time"])
    plant = [column for column in fmi2.columns if column.startswith("Plant.")]
    assert len(plant) == 14
    np.testing.assert_allclose(fmi3[plant].astype(float), fmi2[plant].astype(float), rtol=0, atol=1e-9)
    # and it is the paper's flight: both stores (8 kg) released at 200 s, an excursion of about 1.6 m
    summary = json.loads((tmp_path / "fmi3" / "summary.json").read_text())
    (release,) = summary["releases"]
    assert release["time"] == 200.0 and (release["mass_before"], release["mass_after"]) == (40.47, 32.47)
    assert 1.4 < release["excursion"] < 1.9 and summary["failure"] is None


def test_seed_reaches_the_fmi3_wind_fmu(fmu3_path, tmp_path):
    """`--seed` sets the Wind FMU's seed whatever its FMI 3.0 integer type: the gusts of two seeds
    differ, the same seed twice gives the same bytes."""
    fmu3_dir = [fmu3_path(name) for name in PROJECT_FMUS][0].parent
    archive = pack_scenario("simultaneous", fmu_dir=fmu3_dir, ssp_dir=tmp_path / "ssp" / "fmi3")
    csv = {}
    for label, seed in (("a", 1), ("b", 2), ("c", 1)):
        out = tmp_path / label
        command = ["run", str(archive), "--seed", str(seed), "--stop", "0.5", "--out", str(out)]
        done = run_command(command, timeout=300)
        assert done.returncode == 0, done.stderr
        csv[label] = (out / "results.csv").read_bytes()
    assert csv["a"] == csv["c"] and csv["a"] != csv["b"]
