"""The built Trajectory.fmu through fmpy: the reference at each communication point, as the core gives it."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import xmlschema
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vtol_cosim.paths import SCHEMA_DIR
from vtol_physics.trajectory import Trajectory, TrajectoryParameters

FMU_NAME = "Trajectory"  # the FMU of the fixtures `fmu` and `unzipped` (conftest.py)

OUTPUTS = ["x_ref", "y_ref", "z_ref", "psi_ref", "vx_ref", "vy_ref", "vz_ref", "r_ref"]
UNITS = {
    "x_ref": "m",
    "y_ref": "m",
    "z_ref": "m",
    "psi_ref": "rad",
    "vx_ref": "m/s",
    "vy_ref": "m/s",
    "vz_ref": "m/s",
    "r_ref": "rad/s",
}


def run(fmu: Path, unzipped: Path, parameters: dict, start: float, h: float, steps: int) -> np.ndarray:
    """Outputs at t0 (after initialisation) and after each of `steps` steps of h."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Trajectory", instanceName="ref"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=start)
    for name, value in parameters.items():
        (slave.setBoolean if isinstance(value, bool) else slave.setReal)([vr[name]], [value])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    outputs = [vr[n] for n in OUTPUTS]
    rows = [slave.getReal(outputs)]
    for n in range(steps):
        slave.doStep(start + n * h, h)
        rows.append(slave.getReal(outputs))
    slave.terminate()
    slave.freeInstance()
    return np.array(rows)


def test_fmu_validates_with_fmpy_and_the_fmi2_schema(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    schema = xmlschema.XMLSchema(str(SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd"))
    schema.validate(zipfile.ZipFile(fmu).read("modelDescription.xml").decode())


def test_outputs_have_the_contract_names_and_units(fmu: Path) -> None:
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    for name, unit in UNITS.items():
        assert (variables[name].causality, variables[name].unit) == ("output", unit)
    assert all(v.description for v in variables.values())


def test_fmu_gives_the_core_reference_at_each_communication_point(fmu: Path, unzipped: Path) -> None:
    """Through fmpy from t0 = 0 with 0.5 s steps to 300 s, and with a changed shape from t0 = 50 s: the
    output after a step from t is the core's reference at t + h, to the last bit."""
    for parameters, start in (
        ({}, 0.0),
        ({"radius": 12.0, "altitude": 40.0, "heading_along_path": False}, 50.0),
    ):
        rows = run(fmu, unzipped, parameters, start, 0.5, 600 if start == 0.0 else 100)
        core = Trajectory(TrajectoryParameters(**parameters))
        for n, row in enumerate(rows):
            ref = core.at(start + n * 0.5)
            assert row.tolist() == [getattr(ref, name) for name in OUTPUTS], n


def test_outputs_preview_the_parameters_set_so_far_until_initialisation_ends(
    fmu: Path, unzipped: Path
) -> None:
    """CoreSlave's life cycle: each set during initialisation shows the reference at the start time for
    the values set so far; a transiently inconsistent pair (circle before the take-off ends) leaves
    the preview as it was; exit gives the core's reference. Exact: the same core computes all three."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    outputs = [vr[n] for n in OUTPUTS]
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Trajectory", instanceName="ref"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=100.0)
    slave.enterInitializationMode()

    def expected(**changes: float) -> list[float]:
        ref = Trajectory(TrajectoryParameters(**changes)).at(100.0)
        return [getattr(ref, n) for n in OUTPUTS]

    assert slave.getReal(outputs) == expected()
    slave.setReal([vr["radius"]], [50.0])
    assert slave.getReal(outputs) == expected(radius=50.0)
    slave.setReal([vr["takeoff_duration"]], [150.0])  # circle_start_time 180 s still after it
    slave.setReal([vr["circle_start_time"]], [120.0])  # now before the take-off ends: kept as it was
    assert slave.getReal(outputs) == expected(radius=50.0, takeoff_duration=150.0)
    slave.setReal([vr["takeoff_duration"]], [60.0])
    slave.exitInitializationMode()
    assert slave.getReal(outputs) == expected(radius=50.0, takeoff_duration=60.0, circle_start_time=120.0)
    slave.terminate()
    slave.freeInstance()
