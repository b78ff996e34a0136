"""The built Controller.fmu through fmpy: contract, no direct feedthrough, and the core's numbers."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import xmlschema
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vtol_cosim.paths import SCHEMA_DIR
from vtol_physics.controller import Controller, ControllerParameters

FMU_NAME = "Controller"  # the FMU of the fixtures `fmu` and `unzipped` (conftest.py)

STATE = ["x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r"]
REFERENCE = ["x_ref", "y_ref", "z_ref", "psi_ref", "vx_ref", "vy_ref", "vz_ref", "r_ref"]
OUTPUTS = [
    "omega1",
    "omega2",
    "omega3",
    "omega4",
    "thrust",
    "torque_x",
    "torque_y",
    "torque_z",
    "phi_setpoint",
    "theta_setpoint",
]
PARAMETER_UNITS = {
    "Kp_t": "N/m",
    "Ki_t": "N/(m.s)",
    "Kd_t": "N.s/m",
    "Kp_r": "1/s2",
    "Ki_r": "1/s3",
    "Kd_r": "1/s",
    "mass_nominal": "kg",
    "omega_min": "rad/s",
    "omega_max": "rad/s",
}


class Inputs:
    """One set of controller inputs by name (state and reference)."""

    def __init__(self, values: np.ndarray) -> None:
        for name, value in zip(STATE + REFERENCE, values.tolist()):
            setattr(self, name, value)


def input_sequence(steps: int) -> np.ndarray:
    """Seeded, smoothly varying inputs around a hover at 10 m (rows: STATE + REFERENCE)."""
    t = np.arange(steps)[:, None] * 0.01
    generator = np.random.default_rng(11)
    amplitude = generator.uniform(0.01, 0.3, len(STATE) + len(REFERENCE))
    frequency = generator.uniform(0.1, 2.0, len(STATE) + len(REFERENCE))
    values = amplitude * np.sin(frequency * t)
    values[:, STATE.index("z")] += 10.0
    values[:, len(STATE) + REFERENCE.index("z_ref")] += 10.2
    values[:, len(STATE) + REFERENCE.index("psi_ref")] += 7.0  # an unwrapped heading
    return values


def open_slave(
    fmu: Path, unzipped: Path, first: np.ndarray, feedforward: bool = False
) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Controller", instanceName="controller"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    if feedforward:
        slave.setBoolean([vr["com_feedforward"]], [True])
    slave.enterInitializationMode()
    slave.setReal([vr[n] for n in STATE + REFERENCE], first.tolist())
    slave.exitInitializationMode()
    return slave, vr


def test_fmu_validates_with_fmpy_and_the_fmi2_schema(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    schema = xmlschema.XMLSchema(str(SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd"))
    schema.validate(zipfile.ZipFile(fmu).read("modelDescription.xml").decode())


def test_contract_names_units_and_the_paper_gains(fmu: Path) -> None:
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    assert all(variables[n].causality == "input" for n in STATE + REFERENCE)
    assert all(variables[n].causality == "output" for n in OUTPUTS)
    for name, unit in PARAMETER_UNITS.items():
        assert (variables[name].causality, variables[name].unit) == ("parameter", unit)
    gains = {n: float(variables[n].start) for n in ("Kp_t", "Ki_t", "Kd_t", "Kp_r", "Ki_r", "Kd_r")}
    assert gains == {"Kp_t": 25.0, "Ki_t": 8.0, "Kd_t": 110.0, "Kp_r": 2.0, "Ki_r": 0.1, "Kd_r": 5.0}
    assert float(variables["mass_nominal"].start) == 40.47
    assert all(v.description and v.unit for v in variables.values() if v.type == "Real")


def test_fmu_reproduces_the_core_and_holds_its_output_over_the_step(fmu: Path, unzipped: Path) -> None:
    """500 steps of seeded inputs: after the step from t the outputs are the core's update(t) for the
    inputs at t, to the last bit; inputs set after a step do not change the outputs until the next step."""
    values = input_sequence(501)
    slave, vr = open_slave(fmu, unzipped, values[0])
    core = Controller(ControllerParameters())
    inputs, outputs = [vr[n] for n in STATE + REFERENCE], [vr[n] for n in OUTPUTS]
    first = core.reset(0.0, Inputs(values[0]), Inputs(values[0]))
    assert slave.getReal(outputs) == list(first)
    for n in range(500):
        slave.setReal(inputs, values[n].tolist())
        slave.doStep(n * 0.01, 0.01)
        expected = core.update(n * 0.01, 0.01, Inputs(values[n]), Inputs(values[n]))
        assert slave.getReal(outputs) == list(expected), n
        slave.setReal(inputs, values[n + 1].tolist())
        assert slave.getReal(outputs) == list(expected), n
    slave.terminate()
    slave.freeInstance()


class Offset:
    """PayloadRelease's CoM outputs by name."""

    def __init__(self, com_x: float, com_y: float) -> None:
        self.com_x, self.com_y = com_x, com_y


def test_release_aware_trim_through_fmpy_equals_the_core(fmu: Path, unzipped: Path) -> None:
    """com_feedforward = true and a CoM offset that steps as the stores go (0, one store, none): every
    output equals the core's to the last bit; the trim is the one the core computes."""
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    assert (variables["com_feedforward"].type, variables["com_feedforward"].start) == ("Boolean", "false")
    assert all((variables[n].causality, variables[n].unit) == ("input", "m") for n in ("com_x", "com_y"))
    values = input_sequence(301)
    slave, vr = open_slave(fmu, unzipped, values[0], feedforward=True)
    core = Controller(ControllerParameters(com_feedforward=True))
    inputs, outputs = [vr[n] for n in STATE + REFERENCE + ["com_x", "com_y"]], [vr[n] for n in OUTPUTS]
    core.reset(0.0, Inputs(values[0]), Inputs(values[0]), Offset(0.0, 0.0))
    for n in range(300):
        offset = (0.0, 0.0) if n < 100 else (0.0117, 0.0786) if n < 200 else (0.0262, 0.0)
        slave.setReal(inputs, values[n].tolist() + list(offset))
        slave.doStep(n * 0.01, 0.01)
        expected = core.update(n * 0.01, 0.01, Inputs(values[n]), Inputs(values[n]), Offset(*offset))
        assert slave.getReal(outputs) == list(expected), n
    slave.terminate()
    slave.freeInstance()
