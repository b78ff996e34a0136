"""Our FMUs outside our master (issue 6): fmpy's own command line, in a process of its own.

`fmpy simulate` is what a user types first; it instantiates the FMU in a fresh interpreter, so this
also checks that each FMU carries what it imports. The toy FMUs (tests/interop_fmus/) check the
path from wrapper to command line against closed forms; the project's FMUs are checked as they land.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import xmlschema
from fmpy.validation import validate_fmu
from vtol_cosim.paths import SCHEMA_DIR

PROJECT_FMUS = ("Plant", "Wind", "Controller", "Trajectory", "PayloadRelease")
FMPY = [str(Path(sys.executable).with_name("fmpy"))]  # the console script users type


def fmpy_simulate(
    fmu: Path, out: Path, stop: float, interval: float, start_values: dict[str, float] | None = None
):
    """`fmpy simulate` in a new process; returns its CSV as a DataFrame (columns: time, outputs)."""
    command = [
        *FMPY,
        "simulate",
        str(fmu),
        "--stop-time",
        repr(stop),
        "--output-interval",
        repr(interval),
        "--output-file",
        str(out),
    ]
    if start_values:
        command += ["--start-values", *[str(item) for pair in start_values.items() for item in pair]]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, f"fmpy simulate {fmu.name} failed:\n{done.stdout}\n{done.stderr}"
    return pd.read_csv(out)


def fmi_schema() -> xmlschema.XMLSchema:
    return xmlschema.XMLSchema(SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd")


@pytest.mark.parametrize("name", ["InteropOscillator", "InteropGain", "InteropIntegrator"])
def test_toy_fmus_pass_fmpy_validation_and_the_fmi_schema(toys, name):
    """The toys go through the project's modelDescription completion: same checks as real FMUs."""
    assert validate_fmu(str(toys[name])) == []
    import zipfile

    with zipfile.ZipFile(toys[name]) as fmu:
        fmi_schema().validate(fmu.read("modelDescription.xml").decode())


def test_fmpy_cli_oscillator_matches_the_closed_form(toys, tmp_path):
    """x = x0 cos(omega t) at every output point; the FMU steps with its exact solution, so the only
    error is rounding over 200 steps: 1e-12 m."""
    frame = fmpy_simulate(
        toys["InteropOscillator"], tmp_path / "osc.csv", 2.0, 0.01, {"omega": 2.0, "x0": 3.0}
    )
    assert len(frame) == 201
    np.testing.assert_allclose(frame["x"], 3.0 * np.cos(2.0 * frame["time"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(frame["v"], -6.0 * np.sin(2.0 * frame["time"]), rtol=0, atol=1e-12)


def test_fmpy_cli_integrator_and_gain_with_inputs_held(toys, tmp_path):
    """Inputs given as start values stay constant: x = x0 + u t exactly (to rounding, 1e-12 m) and
    y = k u + bias, with the Boolean output following the sign."""
    integ = fmpy_simulate(toys["InteropIntegrator"], tmp_path / "int.csv", 1.0, 0.01, {"x0": 1.5, "u": 2.0})
    np.testing.assert_allclose(integ["x"], 1.5 + 2.0 * integ["time"], rtol=0, atol=1e-12)
    gain = fmpy_simulate(
        toys["InteropGain"], tmp_path / "gain.csv", 0.1, 0.01, {"k": 0.5, "bias": -3, "u": 4.0}
    )
    assert np.all(gain["y"] == -1.0) and not gain["positive"].any()


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_project_fmu_validates_and_simulates_with_the_fmpy_cli(fmu_path, name, tmp_path):
    """Each FMU of fmus/ passes validate_fmu and the XSD, and `fmpy simulate` runs it alone for 2 s in
    a process of its own with every output finite; run twice it gives the same bytes (determinism)."""
    fmu = fmu_path(name)
    assert validate_fmu(str(fmu)) == []
    import zipfile

    with zipfile.ZipFile(fmu) as archive:
        fmi_schema().validate(archive.read("modelDescription.xml").decode())
    first = fmpy_simulate(fmu, tmp_path / "a.csv", 2.0, 0.01)
    fmpy_simulate(fmu, tmp_path / "b.csv", 2.0, 0.01)
    assert len(first) == 201 and first.shape[1] > 1
    assert np.isfinite(first.to_numpy(dtype=float)).all()
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def test_plant_alone_with_rotors_stopped_stays_on_the_ground(fmu_path, tmp_path):
    """Physics through the command line: with omega1..4 = 0 (their start values) gravity holds the
    airframe on the ground, so it neither sinks nor moves (1e-9 m: ground contact is exact)."""
    frame = fmpy_simulate(fmu_path("Plant"), tmp_path / "plant.csv", 2.0, 0.01)
    for column in ("x", "y", "z", "vx", "vy", "vz"):
        assert np.max(np.abs(frame[column] - frame[column].iloc[0])) <= 1e-9, column
    assert math.isclose(frame["z"].iloc[0], 0.0, abs_tol=1e-9)
