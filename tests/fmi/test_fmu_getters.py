"""A getter of the wrong type (fmi2GetReal on a Boolean, as CoFmuPy calls it) through fmpy on the
built Plant.fmu: an error logged at that call naming it, NaN for the value, and the instance goes
on as if the call had not been made (FMI 2.0 section 2.1.3 makes it an error of that call; it
changes nothing). The status stays fmi2OK: pythonfmu 0.7 has no way for a getter to return
fmi2Error (docs/interop.md). A set of the wrong type still discards the next step."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from vtol_physics.airframe import AirframeParameters

DEFAULTS = AirframeParameters()
M_LOADED = 40.47


def started(fmu: Path, folder: Path) -> tuple[FMU2Slave, dict[str, int]]:
    md = read_model_description(str(fmu))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=str(folder), modelIdentifier="Plant", instanceName="plant")
    slave.instantiate(loggingOn=True)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    return slave, {v.name: v.valueReference for v in md.modelVariables}


def test_get_real_of_a_boolean_is_an_error_of_that_call_only(unzipped_fmu, capfd):
    slave, vr = started(*unzipped_fmu("Plant"))
    [value] = slave.getReal([vr["on_ground"]])
    log = capfd.readouterr().out
    assert math.isnan(value)
    assert f"[ERROR] a get of Real values: value references [{vr['on_ground']}] are not of type Real" in log
    [on_ground] = slave.getBoolean([vr["on_ground"]])
    assert on_ground  # resting on the gear at the start
    omega, h = 10.0, 0.01
    slave.setReal([vr[f"omega{i}"] for i in range(1, 5)], [omega] * 4)
    slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)  # not discarded
    [z] = slave.getReal([vr["z"]])
    climb = 4 * DEFAULTS.k_lift * omega**2 / M_LOADED - DEFAULTS.g  # 480 N of thrust lift 397 N
    assert z == pytest.approx(0.5 * climb * h * h, rel=1e-6)
    assert "[ERROR]" not in capfd.readouterr().out
    slave.terminate()
    slave.freeInstance()


def test_a_set_of_the_wrong_type_still_discards_the_next_step(unzipped_fmu, capfd):
    slave, vr = started(*unzipped_fmu("Plant"))
    slave.setReal([vr["on_ground"]], [0.0])
    assert "[ERROR] a set of Real values: value references" in capfd.readouterr().out
    with pytest.raises(FMICallException, match="discard"):
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
    slave.freeInstance()
