"""FMU state of the five built FMUs through fmpy: get/set/free and serialise/deserialise.

A closed-loop flight (fmu_state_flight.py: the five FMUs as the SSD couples them, fmpy only)
crosses both store releases with Dryden turbulence on: restoring a state saved before them and
flying again must give the same bits, in the same process and, from serialised bytes, in a fresh
one. Anything an FMU leaves out of its state (an integrator, a filter, a generator, a latch) makes
the second flight differ.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from vtol_fmi import VERSION, fmu_state

from fmi.fmu_state_flight import COMPONENTS, Flight, project_connections

SAVE_STEPS, MORE_STEPS = 50, 250  # save at 0.5 s, then fly to 3 s: both releases (1 s, 2 s) inside

HERE = Path(__file__).parent


@pytest.fixture(scope="module")
def built_fmus(fmu_path) -> Path:
    return [fmu_path(name) for name in COMPONENTS][0].parent


@pytest.fixture(scope="module")
def connections() -> list[tuple[str, str, str, str]]:
    return project_connections()


@pytest.fixture()
def flight(built_fmus: Path, connections):
    flight = Flight(built_fmus, connections)
    yield flight
    flight.close()


@pytest.fixture(scope="module")
def uninterrupted(built_fmus: Path, connections) -> np.ndarray:
    flight = Flight(built_fmus, connections)
    try:
        return flight.fly(SAVE_STEPS + MORE_STEPS)
    finally:
        flight.close()


def test_model_descriptions_declare_state(built_fmus: Path) -> None:
    for name in COMPONENTS:
        cs = read_model_description(str(built_fmus / f"{name}.fmu")).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate, name


def test_the_flight_exercises_every_state(uninterrupted: np.ndarray) -> None:
    """Both releases happen, the wind moves, the aircraft climbs: the state test below has teeth."""
    mass = uninterrupted[:, 6]
    assert sorted(set(np.round(mass, 6))) == [32.47, 36.47, 40.47]
    assert np.ptp(uninterrupted[:, 5]) > 0.01  # Wind.wind_z varies
    assert np.ptp(uninterrupted[:, 0]) > 0.01  # Plant.z moves


def test_restored_state_flies_the_same_bits(flight: Flight, uninterrupted: np.ndarray) -> None:
    flight.fly(SAVE_STEPS)
    saved = flight.get_state()
    first = flight.fly(MORE_STEPS)
    flight.set_state(saved, SAVE_STEPS)
    second = flight.fly(MORE_STEPS)
    flight.set_state(saved, SAVE_STEPS)  # a state can be set again after use
    third = flight.fly(MORE_STEPS)
    flight.free(saved)
    assert np.array_equal(first, uninterrupted[SAVE_STEPS:])
    assert np.array_equal(second, first)
    assert np.array_equal(third, first)


def test_a_state_is_a_snapshot_not_a_view(flight: Flight) -> None:
    """Stepping after getFMUstate does not change the saved state."""
    flight.fly(SAVE_STEPS)
    saved = flight.serialize()
    flight.fly(10)
    state = flight.get_state()
    flight.set_state(state, SAVE_STEPS + 10)
    flight.free(state)
    flight.deserialize(saved, SAVE_STEPS)
    assert flight.serialize() == saved


def test_serialised_bytes_are_deterministic(built_fmus: Path, connections) -> None:
    data = []
    for _ in range(2):
        flight = Flight(built_fmus, connections)
        flight.fly(SAVE_STEPS)
        data.append(flight.serialize())
        flight.close()
    assert data[0] == data[1]


def test_serialised_state_continues_in_a_fresh_process(
    flight: Flight, built_fmus: Path, uninterrupted: np.ndarray, tmp_path: Path
) -> None:
    flight.fly(SAVE_STEPS)
    state_file, out = tmp_path / "state.pickle", tmp_path / "rest.npy"
    state_file.write_bytes(pickle.dumps(flight.serialize()))
    subprocess.run(
        [
            sys.executable,
            str(HERE / "fmu_state_flight.py"),
            str(built_fmus),
            str(state_file),
            str(SAVE_STEPS),
            str(MORE_STEPS),
            str(out),
        ],
        check=True,
        cwd=HERE,
    )
    assert np.array_equal(np.load(out), uninterrupted[SAVE_STEPS:])


@pytest.mark.parametrize("corrupt", ["truncated", "other FMU", "not ours"])
def test_unusable_bytes_are_an_error_naming_why(flight: Flight, corrupt: str, capfd) -> None:
    """pythonfmu gives no way to fail the deserialise call itself: the error is logged at setFMUstate
    and the next step is discarded, so no master flies on from a state that is not there."""
    flight.fly(2)
    data = flight.serialize()
    plant = flight.slaves["Plant"]
    bad = {"truncated": data["Plant"][:40], "other FMU": data["Wind"], "not ours": pickle.dumps({"x": 1.0})}[
        corrupt
    ]
    state = plant.deSerializeFMUstate(bad)
    plant.setFMUstate(state)
    plant.freeFMUstate(state)
    with pytest.raises(FMICallException, match="discard"):
        plant.doStep(currentCommunicationPoint=0.02, communicationStepSize=0.01)
    why = {
        "truncated": "not readable",
        "other FMU": "state is of Wind, not Plant",
        "not ours": "not one of vtol-cosim's",
    }[corrupt]
    assert why in capfd.readouterr().out


def test_from_bytes_says_why() -> None:
    good = fmu_state.to_bytes("Plant", VERSION, {"z": 1.0})
    assert fmu_state.from_bytes("Plant", VERSION, good) == {"z": 1.0}
    assert "of Plant, not Wind" in fmu_state.from_bytes("Wind", VERSION, good).reason
    assert (
        "from vtol_fmi 0.0.0"
        in fmu_state.from_bytes("Plant", VERSION, fmu_state.to_bytes("Plant", "0.0.0", {})).reason
    )
    assert "not readable" in fmu_state.from_bytes("Plant", VERSION, good[:-3]).reason


def test_bytes_cannot_run_code(tmp_path: Path) -> None:
    """A pickle that would call a function on loading is refused before anything runs."""
    marker = tmp_path / "ran"

    class Exploit:
        def __reduce__(self):
            return (Path.touch, (marker,))

    data = pickle.dumps((fmu_state.STATE_FORMAT, "Plant", VERSION, {"z": Exploit()}))
    result = fmu_state.from_bytes("Plant", VERSION, data)
    assert isinstance(result, fmu_state.InvalidState) and "not allowed" in result.reason
    assert not marker.exists()
