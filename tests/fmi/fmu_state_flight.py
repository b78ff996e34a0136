"""The five built FMUs coupled as the project's SSD connects them, on fmpy alone (no vtol_cosim master).

Fixed-step Jacobi at 10 ms, every connection a plain copy (the SSD has no transformations). Used
by tests/fmi/test_fmu_state.py to save, restore and serialise the FMU state of a closed-loop flight —
a closed loop amplifies any piece of state an FMU fails to capture — and run as a script to
continue a serialised flight in a fresh process:

    python fmu_state_flight.py FMU_DIR STATE_FILE STEPS_DONE STEPS OUT.npy
"""

from __future__ import annotations

import pickle
import sys
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

COMPONENTS = ("Trajectory", "PayloadRelease", "Wind", "Controller", "Plant")
STEP = 0.01
# The releases early, so that a short flight crosses both latches.
PARAMETERS = {"PayloadRelease": {"t_release_right": 1.0, "t_release_left": 2.0}, "Wind": {"seed": 7}}
RECORDED = (
    "Plant.z",
    "Plant.phi",
    "Plant.theta",
    "Plant.vx",
    "Controller.omega1",
    "Wind.wind_z",
    "PayloadRelease.mass",
)


def project_connections() -> list[tuple[str, str, str, str]]:
    """(start component, start connector, end component, end connector) of ssp/SystemStructure.ssd."""
    from vtol_cosim.paths import SYSTEM_SSD
    from vtol_cosim.ssp.reader import read_ssd

    system = read_ssd(SYSTEM_SSD)
    return [(c.start_element, c.start_connector, c.end_element, c.end_connector) for c in system.connections]


class Flight:
    """One closed-loop flight: `fly(n)` steps n times and returns the RECORDED outputs after each."""

    def __init__(self, fmu_dir: Path, connections: list[tuple[str, str, str, str]]) -> None:
        self.slaves: dict[str, FMU2Slave] = {}
        self.refs: dict[str, dict[str, int]] = {}
        for name in COMPONENTS:
            fmu = fmu_dir / f"{name}.fmu"
            md = read_model_description(str(fmu))
            self.refs[name] = {v.name: v.valueReference for v in md.modelVariables}
            slave = FMU2Slave(
                guid=md.guid, unzipDirectory=extract(str(fmu)), modelIdentifier=name, instanceName=name
            )
            slave.instantiate(loggingOn=True)  # errors reach fmpy's logger, which prints them
            slave.setupExperiment(startTime=0.0)
            for parameter, value in PARAMETERS.get(name, {}).items():
                vr = [self.refs[name][parameter]]
                slave.setInteger(vr, [value]) if isinstance(value, int) else slave.setReal(vr, [value])
            slave.enterInitializationMode()
            slave.exitInitializationMode()
            self.slaves[name] = slave
        self.links = [
            (self.slaves[a], self.refs[a][x], self.slaves[b], self.refs[b][y]) for a, x, b, y in connections
        ]
        self.recorded = [(self.slaves[c], self.refs[c][v]) for c, v in (r.split(".") for r in RECORDED)]
        self.steps_done = 0

    def fly(self, steps: int) -> np.ndarray:
        rows = []
        for _ in range(steps):
            values = [source.getReal([vr])[0] for source, vr, _, _ in self.links]
            for (_, _, target, vr), value in zip(self.links, values):
                target.setReal([vr], [value])
            time = self.steps_done * STEP
            for slave in self.slaves.values():
                slave.doStep(currentCommunicationPoint=time, communicationStepSize=STEP)
            self.steps_done += 1
            rows.append([slave.getReal([vr])[0] for slave, vr in self.recorded])
        return np.array(rows)

    def get_state(self) -> dict[str, object]:
        return {name: slave.getFMUstate() for name, slave in self.slaves.items()}

    def set_state(self, state: dict[str, object], steps_done: int) -> None:
        for name, slave in self.slaves.items():
            slave.setFMUstate(state[name])
        self.steps_done = steps_done

    def serialize(self) -> dict[str, bytes]:
        states = self.get_state()
        data = {name: bytes(self.slaves[name].serializeFMUstate(s)) for name, s in states.items()}
        self.free(states)
        return data

    def deserialize(self, data: dict[str, bytes], steps_done: int) -> None:
        states = {name: self.slaves[name].deSerializeFMUstate(b) for name, b in data.items()}
        self.set_state(states, steps_done)
        self.free(states)

    def free(self, state: dict[str, object]) -> None:
        for name, s in state.items():
            self.slaves[name].freeFMUstate(s)

    def close(self) -> None:
        for slave in self.slaves.values():
            slave.terminate()
            slave.freeInstance()


def _continue_serialised(fmu_dir: str, state_file: str, steps_done: str, steps: str, out: str) -> None:
    flight = Flight(Path(fmu_dir), project_connections())
    flight.deserialize(pickle.loads(Path(state_file).read_bytes()), int(steps_done))
    np.save(out, flight.fly(int(steps)))
    flight.close()


if __name__ == "__main__":
    _continue_serialised(*sys.argv[1:])
