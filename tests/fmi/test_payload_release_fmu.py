"""The built PayloadRelease.fmu through fmpy: the release schedule, Eq. 21 and the computed mode."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

import pytest
import xmlschema
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vtol_cosim.paths import SCHEMA_DIR
from vtol_physics.stores import (
    EQ21_BOTH,
    EQ21_LEFT_ONLY,
    EQ21_NONE,
    PayloadReleaseParameters,
    Stores,
    mirrored,
)

FMU_NAME = "PayloadRelease"  # the FMU of the fixtures `fmu` and `unzipped` (conftest.py)

INERTIA = ["Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"]
REALS = ["mass", *INERTIA, "com_x", "com_y", "com_z"]
BOOLEANS = ["left_attached", "right_attached"]


class Instance:
    """One FMU2Slave instance, parameters set by name before initialisation."""

    def __init__(
        self,
        fmu: Path,
        unzipped: Path,
        parameters: dict[str, Any],
        start_time: float = 0.0,
        logging: bool = False,
    ) -> None:
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(unzipped),
            modelIdentifier="PayloadRelease",
            instanceName="stores",
        )
        self.slave.instantiate(loggingOn=logging)
        self.slave.setupExperiment(startTime=start_time)
        for name, value in parameters.items():
            if isinstance(value, bool):
                self.slave.setBoolean([self.vr[name]], [value])
            else:
                self.slave.setReal([self.vr[name]], [value])
        self.slave.enterInitializationMode()

    def outputs(self) -> tuple[list[float], list[bool]]:
        return (
            self.slave.getReal([self.vr[n] for n in REALS]),
            self.slave.getBoolean([self.vr[n] for n in BOOLEANS]),
        )

    def free(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def test_fmu_validates_with_fmpy_and_the_fmi2_schema(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    schema = xmlschema.XMLSchema(str(SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd"))
    schema.validate(zipfile.ZipFile(fmu).read("modelDescription.xml").decode())


def test_contract_names_units_and_causalities(fmu: Path) -> None:
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    for name in ("t_release_right", "t_release_left"):
        assert (variables[name].causality, variables[name].unit) == ("parameter", "s")
    for name in ("m_uav", "m_missile_left", "m_missile_right"):
        assert (variables[name].causality, variables[name].unit) == ("parameter", "kg")
    assert float(variables["m_uav"].start) == 32.47 and float(variables["m_missile_left"].start) == 4.0
    for name in REALS:
        assert variables[name].causality == "output" and variables[name].unit == (
            "kg" if name == "mass" else "kg.m2" if name in INERTIA else "m"
        )
    for name in BOOLEANS:
        assert (variables[name].causality, variables[name].type, variables[name].variability) == (
            "output",
            "Boolean",
            "discrete",
        )
    assert all(v.description for v in variables.values())


@pytest.mark.parametrize(
    "right, left, phases",
    [
        (
            100.0,
            200.0,
            [
                (0, 40.47, EQ21_BOTH, [True, True]),
                (10000, 36.47, EQ21_LEFT_ONLY, [True, False]),
                (20000, 32.47, EQ21_NONE, [False, False]),
            ],
        ),
        (
            200.0,
            100.0,
            [
                (0, 40.47, EQ21_BOTH, [True, True]),
                (10000, 36.47, mirrored(EQ21_LEFT_ONLY), [False, True]),
                (20000, 32.47, EQ21_NONE, [False, False]),
            ],
        ),
        (200.0, 200.0, [(0, 40.47, EQ21_BOTH, [True, True]), (20000, 32.47, EQ21_NONE, [False, False])]),
    ],
)
def test_schedules_through_fmpy_change_at_the_release_points(
    fmu: Path, unzipped: Path, right: float, left: float, phases: list
) -> None:
    """Steps of 10 ms at t = n h: each phase starts exactly at n = t_release / h, with Table 1's mass and
    Eq. 21's entries (tolerance 0 for the copied table, 1e-12 kg for the summed mass)."""
    run = Instance(fmu, unzipped, {"t_release_right": right, "t_release_left": left})
    run.slave.exitInitializationMode()
    h, seen = 0.01, []
    for n in range(30001):
        reals, booleans = run.outputs()
        if not seen or booleans != seen[-1][3]:
            seen.append((n, reals[0], tuple(reals[1:7]), booleans))
        run.slave.doStep(n * h, h)
    run.free()
    assert [(n, b) for n, _, _, b in seen] == [(n, b) for n, _, _, b in phases]
    for (_, mass, inertia, _), (_, expected_mass, expected_inertia, _) in zip(seen, phases):
        assert mass == pytest.approx(expected_mass, abs=1e-12)
        assert inertia == tuple(expected_inertia)


def test_release_at_the_start_time_shows_already_in_initialisation(fmu: Path, unzipped: Path) -> None:
    run = Instance(fmu, unzipped, {"t_release_left": 5.0, "t_release_right": 400.0}, start_time=5.0)
    during, _ = run.outputs()
    run.slave.exitInitializationMode()
    after, booleans = run.outputs()
    run.free()
    assert during == after
    assert booleans == [False, True] and after[0] == pytest.approx(36.47, abs=1e-12)
    assert tuple(after[1:7]) == mirrored(EQ21_LEFT_ONLY)


def test_computed_mode_through_fmpy_equals_the_core(fmu: Path, unzipped: Path) -> None:
    run = Instance(fmu, unzipped, {"from_geometry": True, "t_release_right": 1.0, "t_release_left": 2.0})
    run.slave.exitInitializationMode()
    core = Stores(PayloadReleaseParameters(from_geometry=True, t_release_right=1.0, t_release_left=2.0))
    for n in range(4):
        reals, booleans = run.outputs()
        phase = core.at(n * 1.0)
        assert reals == [phase.mass, *phase.inertia, phase.com_x, phase.com_y, phase.com_z]
        assert booleans == [phase.left_attached, phase.right_attached]
        run.slave.doStep(n * 1.0, 1.0)
    run.free()


def test_bad_parameter_fails_initialisation(fmu: Path, unzipped: Path, capfd) -> None:
    """m_uav < 0: exitInitializationMode logs an error naming the parameter, the first step is
    discarded, and the instance can still be freed (VtolSlave keeps Python exceptions out of
    pythonfmu, which would answer fmi2Fatal and release the slave's objects twice)."""
    run = Instance(fmu, unzipped, {"m_uav": -1.0}, logging=True)
    run.slave.exitInitializationMode()
    captured = capfd.readouterr()
    assert "m_uav must be > 0" in captured.out + captured.err
    with pytest.raises(FMICallException, match="discard"):
        run.slave.doStep(0.0, 0.01)
    run.free()


def test_release_times_are_tunable_and_the_rest_fixed(fmu: Path) -> None:
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    parameters = {n: v.variability for n, v in variables.items() if v.causality == "parameter"}
    assert {n for n, v in parameters.items() if v == "tunable"} == {"t_release_left", "t_release_right"}
    assert set(parameters.values()) == {"tunable", "fixed"}


def _history(run: Instance, steps: int, set_at: int | None = None, value: float = 0.0) -> list:
    """Outputs after initialisation and after each of `steps` steps of 0.5 s; t_release_left = `value`
    set between steps once `set_at` steps are done."""
    h, seen = 0.5, [run.outputs()]
    for n in range(steps):
        if n == set_at:
            run.slave.setReal([run.vr["t_release_left"]], [value])
        run.slave.doStep(n * h, h)
        seen.append(run.outputs())
    return seen


def test_a_release_time_set_between_steps_acts_as_if_set_from_the_start(fmu: Path, unzipped: Path) -> None:
    """Left release moved from 3 s to 4.5 s at t = 2 s (store attached, new time ahead): every
    output equals the flight with 4.5 s from the start, which differs from the 3 s one."""
    runs = {}
    for name, start_value, set_at in (("tuned", 3.0, 4), ("alone", 4.5, None), ("untouched", 3.0, None)):
        run = Instance(fmu, unzipped, {"t_release_left": start_value, "t_release_right": 100.0})
        run.slave.exitInitializationMode()
        runs[name] = _history(run, 12, set_at, 4.5)
        run.free()
    assert runs["tuned"] == runs["alone"] != runs["untouched"]
    assert [booleans[0] for _, booleans in runs["tuned"]] == [True] * 9 + [False] * 4  # gone at 4.5 s


@pytest.mark.parametrize(
    "start_value, value, words",
    [(1.0, 5.0, "t_release_left = 5 s set at t = 2 s"), (3.0, 2.0, "t_release_left = 2 s set at t = 2 s")],
)
def test_a_release_time_change_that_rewrites_the_past_is_refused(
    fmu: Path, unzipped: Path, capfd, start_value: float, value: float, words: str
) -> None:
    """A store released at 1 s cannot come back; one still attached cannot leave at a time already
    past: the set logs an error and the next step is discarded."""
    run = Instance(fmu, unzipped, {"t_release_left": start_value}, logging=True)
    run.slave.exitInitializationMode()
    for n in range(4):
        run.slave.doStep(n * 0.5, 0.5)
    run.slave.setReal([run.vr["t_release_left"]], [value])
    captured = capfd.readouterr()
    assert (
        words in captured.out + captured.err
        and "would change the flight so far" in captured.out + captured.err
    )
    with pytest.raises(FMICallException, match="discard"):
        run.slave.doStep(2.0, 0.5)
    run.free()


def test_a_fixed_parameter_set_between_steps_is_refused(fmu: Path, unzipped: Path, capfd) -> None:
    """Our master never sets a fixed parameter between steps (Slave.set_value refuses it); another
    master that did gets an error logged and the next step discarded, not a silent change."""
    run = Instance(fmu, unzipped, {}, logging=True)
    run.slave.exitInitializationMode()
    run.slave.doStep(0.0, 0.5)
    run.slave.setReal([run.vr["m_uav"]], [30.0])
    captured = capfd.readouterr()
    assert "m_uav cannot change after initialisation" in captured.out + captured.err
    with pytest.raises(FMICallException, match="discard"):
        run.slave.doStep(0.5, 0.5)
    run.free()
