"""Every min and max a built FMU declares is what it accepts (FMI 2.0 bounds are inclusive): a
parameter or input at its bound initialises and steps; the nearest value beyond it is refused
(initialisation or the first step fails), each with every other variable at its start value.

"Greater than zero" has no inclusive bound in FMI; it is declared as the smallest positive normal
double (vtol_fmi.variables.POSITIVE), and values between 0 and it, all subnormal, are the one
place where the FMU accepts more than it declares."""

from __future__ import annotations

import math
from collections.abc import Iterator

from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
from vtol_fmi.variables import POSITIVE

FMUS = ("Plant", "Wind", "Controller", "Trajectory", "PayloadRelease")
# Bounds that are necessary, not sufficient: at the bound a condition between parameters refuses
# the start values of the others (the FMUs' descriptions say so). Only "beyond" is checked for them.
BETWEEN_PARAMETERS = {
    "Trajectory.circle_start_time": "after takeoff_duration",
    "PayloadRelease.bare_Ixx": "positive definite with bare_Ixz",
    "PayloadRelease.bare_Iyy": "positive definite with bare_Ixz",
    "PayloadRelease.bare_Izz": "positive definite with bare_Ixz",
    "PayloadRelease.store_Iyy": "no moment above the sum of the other two",
    "PayloadRelease.store_Izz": "no moment above the sum of the other two",
}


def bounded_variables(fmu_path) -> Iterator[tuple[str, str, str, float, float]]:
    """(FMU, variable, type, bound, the nearest value beyond it) for every declared bound."""
    for name in FMUS:
        md = read_model_description(str(fmu_path(name)))
        for v in md.modelVariables:
            if v.causality not in ("parameter", "input") or v.type not in ("Real", "Integer"):
                continue
            for bound, outward in ((v.min, -math.inf), (v.max, math.inf)):
                if bound is None:
                    continue
                bound = float(bound)
                beyond = (
                    bound + math.copysign(1, outward)
                    if v.type == "Integer"
                    else math.nextafter(bound, outward)
                )
                yield name, v.name, v.type, bound, beyond


def accepted(fmu: str, unzipped: str, md, variable: str, value: float) -> bool:
    """Initialise with `variable` = value and take one step: True if every call succeeds."""
    vr = next(v.valueReference for v in md.modelVariables if v.name == variable)
    kind = next(v.type for v in md.modelVariables if v.name == variable)
    slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=fmu, instanceName="bounds")
    slave.instantiate()
    try:
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        if kind == "Integer":
            slave.setInteger([vr], [int(value)])
        else:
            slave.setReal([vr], [value])
        slave.exitInitializationMode()
        slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        return True
    except Exception:  # noqa: BLE001 - any refusal (fmpy raises on a status worse than warning)
        return False
    finally:
        slave.freeInstance()


def test_every_declared_bound_is_what_the_fmu_accepts(fmu_path, unzipped_fmu):
    unzipped = {name: str(unzipped_fmu(name)[1]) for name in FMUS}
    descriptions = {name: read_model_description(str(fmu_path(name))) for name in FMUS}
    wrong = []
    checked = 0
    for fmu, variable, _type, bound, beyond in bounded_variables(fmu_path):
        checked += 1
        joint = f"{fmu}.{variable}" in BETWEEN_PARAMETERS
        if not joint and not accepted(fmu, unzipped[fmu], descriptions[fmu], variable, bound):
            wrong.append(f"{fmu}.{variable}: refuses its declared bound {bound!r}")
        if bound != POSITIVE and accepted(fmu, unzipped[fmu], descriptions[fmu], variable, beyond):
            wrong.append(f"{fmu}.{variable}: accepts {beyond!r}, beyond its declared bound {bound!r}")
    assert checked > 40
    assert wrong == [], "\n".join(wrong)
