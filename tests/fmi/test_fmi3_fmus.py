"""The FMI 3.0 versions of the five FMUs (issue 14), against the FMI 2.0 ones as the reference.

Both are made from the same `<Name>Model` (variables and behaviour), so fmpy must read the same
interface from both modelDescriptions and, given the same parameters and inputs, FMU3Slave must
return the same outputs as FMU2Slave, bit for bit. Each FMI 3.0 FMU also passes fmpy's validation,
the FMI 3.0 XSD that fmpy ships, and `fmpy simulate` in a process of its own.
"""

from __future__ import annotations

import ast
import math
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from xml.etree import ElementTree

import fmpy
import pytest
import xmlschema
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from interop.test_fmpy import PROJECT_FMUS, fmpy_simulate

FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean"}


def fmi3_schema() -> xmlschema.XMLSchema:
    return xmlschema.XMLSchema(Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3ModelDescription.xsd")


class Instance:
    """One co-simulation instance over fmpy's FMU2Slave or FMU3Slave, addressed by variable name."""

    def __init__(
        self,
        fmu: Path,
        unzipped: Path,
        parameters: dict[str, object],
        start_time: float = 0.0,
        log: list[str] | None = None,
    ) -> None:
        """Instantiated, parametrised and initialised at `start_time`; FMI 3.0 messages go to `log`."""
        md = read_model_description(str(fmu))
        self.fmi3 = md.fmiVersion == "3.0"
        self.variables = {v.name: v for v in md.modelVariables}
        self.outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        cls = FMU3Slave if self.fmi3 else FMU2Slave
        self.slave = cls(
            guid=md.guid,
            unzipDirectory=str(unzipped),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=fmu.stem,
        )
        if self.fmi3:
            self.slave.instantiate(
                logMessage=None
                if log is None
                else (lambda _env, _status, _category, message: log.append(message.decode()))
            )
        else:
            self.slave.instantiate()
        self.initialise(parameters, start_time)

    def initialise(self, parameters: dict[str, object], start_time: float = 0.0) -> None:
        """From the state after instantiation (or a reset): set `parameters`, initialise at `start_time`."""
        if self.fmi3:
            self.set(parameters)
            self.slave.enterInitializationMode(startTime=start_time)
        else:
            self.slave.setupExperiment(startTime=start_time)
            self.set(parameters)
            self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def _accessor(self, verb: str, name: str):
        """The slave's call for a variable's type: getReal or getFloat64, setInteger or setInt32..."""
        return getattr(self.slave, verb + self.variables[name].type)

    def set(self, values: dict[str, object]) -> None:
        for name, value in values.items():
            self._accessor("set", name)([self.variables[name].valueReference], [value])

    def get(self, names: list[str]) -> list[object]:
        return [self._accessor("get", name)([self.variables[name].valueReference])[0] for name in names]

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def _wave(mean: float, amplitude: float, omega: float, phase: float = 0.0) -> Callable[[float], float]:
    return lambda t: mean + amplitude * math.sin(omega * t + phase)


_PLANT_WAVES = {f"omega{i}": _wave(9.3, 0.05, 3.0, i) for i in range(1, 5)}
_PLANT_WAVES |= {
    "wind_x": _wave(0.0, 2.0, 1.0),
    "wind_y": _wave(0.5, 1.0, 2.0),
    "wind_z": _wave(0.0, 0.3, 5.0),
}
_CONTROLLER_WAVES = {
    name: _wave(0.0, 0.2, 1.0 + 0.1 * i, i)
    for i, name in enumerate(("x", "y", "vx", "vy", "phi", "theta", "psi", "p", "q", "r"))
}
_CONTROLLER_WAVES |= {
    "z": _wave(1.0, 0.5, 0.7),
    "vz": _wave(0.0, 0.3, 0.7),
    "z_ref": _wave(2.0, 1.0, 0.2),
    "x_ref": _wave(0.0, 1.0, 0.3),
    "psi_ref": _wave(0.0, 0.5, 0.4),
}
_WIND_WAVES = {"altitude": _wave(30.0, 25.0, 1.0), "airspeed": _wave(5.0, 4.0, 0.5)}

# name: (parameters other than the defaults, inputs at each communication point, step size, steps)
CASES: dict[str, tuple[dict[str, object], dict[str, Callable[[float], float]], float, int]] = {
    "Plant": ({"wind_drag_relative": True, "max_substep": 0.0025}, _PLANT_WAVES, 0.01, 300),
    "Wind": ({"seed": 7, "mean_wind": True, "W20": 15.4}, _WIND_WAVES, 0.01, 300),
    "Controller": ({"Kp_t": 30.0}, _CONTROLLER_WAVES, 0.01, 300),
    "Trajectory": ({"radius": 15.0, "heading_along_path": True}, {}, 0.5, 600),
    "PayloadRelease": ({"t_release_right": 1.0, "t_release_left": 2.0, "from_geometry": True}, {}, 0.01, 300),
}


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_validates_with_fmpy_and_the_fmi3_schema(fmu3_path, name):
    fmu = fmu3_path(name)
    assert validate_fmu(str(fmu)) == []
    with zipfile.ZipFile(fmu) as archive:
        fmi3_schema().validate(archive.read("modelDescription.xml").decode())


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_carries_everything_it_imports_beyond_numpy(fmu3_path, name):
    """A host needs a Python with numpy and nothing else: every import in the FMU's own modules, and
    at module level in the pythonfmu and pythonfmu3 it carries (their builder tools import more
    inside functions the FMU never calls), names the standard library, numpy or a carried module."""
    with zipfile.ZipFile(fmu3_path(name)) as fmu:
        assert fmu.read("resources/requirements.txt").decode().split() == ["numpy>=1.24"]
        modules = {
            n.split("/", 1)[1]: fmu.read(n)
            for n in fmu.namelist()
            if n.startswith("resources/") and n.endswith(".py")
        }
    carried = {path.split("/")[0].removesuffix(".py") for path in modules}
    assert {"vtol_fmi3", "vtol_fmi", "vtol_fmus", "vtol_physics", "pythonfmu", "pythonfmu3"} < carried
    allowed = set(sys.stdlib_module_names) | carried | {"numpy"}
    for path, text in modules.items():
        tree = ast.parse(text)
        library = path.split("/")[0] in ("pythonfmu", "pythonfmu3")
        for node in tree.body if library else ast.walk(tree):
            if isinstance(node, ast.Import):
                tops = {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                tops = {node.module.split(".")[0]}
            else:
                continue
            assert tops <= allowed, (path, tops - allowed)


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_declares_the_fmi2_interface(fmu_path, fmu3_path, name):
    """Every FMI 2.0 variable, with the same value reference, causality, variability, description,
    unit, start, min and max and its FMI 3.0 type; only `time` (independent, seconds) is added. The
    same unit definitions, the same outputs without direct feedthrough, the same initial unknowns."""
    md2, md3 = (read_model_description(str(f(name))) for f in (fmu_path, fmu3_path))
    assert md3.fmiVersion == "3.0" and md3.coSimulation.modelIdentifier == name
    assert md3.description == md2.description
    variables3 = {v.name: v for v in md3.modelVariables}
    for v2 in md2.modelVariables:
        v3 = variables3.pop(v2.name)
        assert v3.type == FMI3_TYPE[v2.type], v2.name
        for attribute in ("valueReference", "causality", "variability", "description", "unit", "min", "max"):
            assert getattr(v3, attribute) == getattr(v2, attribute), (v2.name, attribute)
        assert _value(v3.start) == _value(v2.start), v2.name
    time = variables3.pop("time")
    assert (time.causality, time.variability, time.unit, time.start) == (
        "independent",
        "continuous",
        "s",
        None,
    )
    assert variables3 == {}
    units2, units3 = ({u.name: _exponents(u.baseUnit) for u in md.unitDefinitions} for md in (md2, md3))
    assert units3 == units2 | {
        "s": _exponents(next(u.baseUnit for u in md3.unitDefinitions if u.name == "s"))
    }
    assert units3["s"] == {"s": 1}
    assert [o.variable.name for o in md3.outputs] == [o.variable.name for o in md2.outputs]
    assert all(o.dependencies == [] for o in md3.outputs)
    assert [u.variable.name for u in md3.initialUnknowns] == [u.variable.name for u in md2.initialUnknowns]


def _exponents(base_unit) -> dict[str, float]:
    """A BaseUnit as its non-zero exponents (factor and offset when not 1 and 0)."""
    exponents = {k: getattr(base_unit, k) for k in ("kg", "m", "s", "A", "K", "mol", "cd", "rad")}
    extra = {"factor": base_unit.factor} if base_unit.factor != 1 else {}
    extra |= {"offset": base_unit.offset} if base_unit.offset != 0 else {}
    return {k: e for k, e in exponents.items() if e} | extra


def _value(start: str | None) -> object:
    """A start attribute as a value: FMI 2.0 and 3.0 may spell a number or a Boolean differently."""
    if start is None or start in ("true", "false"):
        return start
    return float(start)


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_same_inputs_give_the_fmi2_outputs_bit_for_bit(unzipped_fmu, name):
    """FMU3Slave and FMU2Slave side by side, the same parameters and, at every communication point,
    the same inputs: every output equal at every point, including the start; and the outputs move
    (the comparison is not of constants)."""
    parameters, waves, h, steps = CASES[name]
    fmu2, fmu3 = (Instance(*unzipped_fmu(name, version), parameters) for version in (2, 3))
    outputs = fmu2.outputs
    first = fmu2.get(outputs)
    assert fmu3.get(outputs) == first
    for n in range(steps):
        t = n * h
        inputs = {input_name: wave(t) for input_name, wave in waves.items()}
        for instance in (fmu2, fmu3):
            instance.set(inputs)
            instance.slave.doStep(t, h)
        assert fmu3.get(outputs) == fmu2.get(outputs), f"{name} at t = {t + h:.2f} s"
    moved = [o for o, a, b in zip(outputs, first, fmu2.get(outputs)) if a != b]
    assert len(moved) >= 3, moved
    assert fmu3.get(["time"]) == [steps * h]
    fmu2.close()
    fmu3.close()


def fly(instance: Instance, name: str) -> list[list[object]]:
    """The outputs after each step of `CASES[name]`'s inputs, from t = 0."""
    _, waves, h, steps = CASES[name]
    trace = []
    for n in range(steps):
        instance.set({input_name: wave(n * h) for input_name, wave in waves.items()})
        instance.slave.doStep(n * h, h)
        trace.append(instance.get(instance.outputs))
    return trace


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_reset_returns_the_instance_to_the_state_after_instantiation(unzipped_fmu, name, fmi_version):
    """fmi2Reset / fmi3Reset (FMI 2.0 4.2.1, FMI 3.0 2.3.4: the FMU is reset to the state after
    instantiation, every variable at its start value): an instance flown with the case's
    parameters, reset, then initialised with nothing set, flies the defaults' flight of a fresh
    instance bit for bit."""
    parameters = CASES[name][0]
    fresh = Instance(*unzipped_fmu(name, fmi_version), {})
    defaults = fly(fresh, name)
    fresh.close()
    used = Instance(*unzipped_fmu(name, fmi_version), parameters)
    assert fly(used, name) != defaults  # the parameters change the flight
    used.slave.reset()
    used.initialise({})
    assert fly(used, name) == defaults
    used.close()


def test_fmu_state_restores_and_deserialises_to_the_same_flight(unzipped_fmu):
    """FMI 3.0 GetFMUState/SetFMUState and the serialised bytes: turbulence stepped from a saved
    state repeats itself bit for bit (the state holds the filters, the time and the noise interval)."""
    wind = Instance(*unzipped_fmu("Wind", 3), {"seed": 3})
    outputs = wind.outputs

    def fly(start: int) -> list[list[object]]:
        trace = []
        for n in range(start, start + 50):
            wind.set({"altitude": 10.0 + 0.1 * n, "airspeed": 3.0})
            wind.slave.doStep(n * 0.01, 0.01)
            trace.append(wind.get(outputs))
        return trace

    fly(0)
    state = wind.slave.getFMUState()
    serialised = wind.slave.serializeFMUState(state)
    reference = fly(50)
    wind.slave.setFMUState(state)
    assert fly(50) == reference
    wind.slave.setFMUState(wind.slave.deserializeFMUState(serialised))
    assert fly(50) == reference
    wind.slave.freeFMUState(state)
    wind.close()


def test_a_core_built_for_t0_refuses_a_later_start_and_says_why(unzipped_fmu):
    """pythonfmu3 0.3.4 does not pass the start time to Python: Trajectory (whose initial outputs
    depend on it) refuses a first step at 1 s with a logged error; Plant, which does not depend on
    it, steps from 1 s like its FMI 2.0 twin."""
    log: list[str] = []
    trajectory = Instance(*unzipped_fmu("Trajectory", 3), {}, start_time=1.0, log=log)
    with pytest.raises(FMICallException):
        trajectory.slave.doStep(1.0, 0.01)
    assert any("starts at t = 0 s only" in line and "not at 1 s" in line for line in log), log
    trajectory.close()
    fmu2, fmu3 = (Instance(*unzipped_fmu("Plant", version), {}, start_time=1.0) for version in (2, 3))
    for instance in (fmu2, fmu3):
        instance.set({f"omega{i}": 9.5 for i in range(1, 5)})
        instance.slave.doStep(1.0, 0.01)
    assert fmu3.get(fmu3.outputs) == fmu2.get(fmu2.outputs)
    assert fmu3.get(["time"]) == [1.01]
    fmu2.close()
    fmu3.close()


@pytest.mark.parametrize("name", PROJECT_FMUS)
def test_fmpy_simulate_runs_it_as_it_runs_the_fmi2_fmu(fmu_path, fmu3_path, name, tmp_path):
    """`fmpy simulate` in a process of its own, 2 s at 10 ms with the default inputs: the FMI 3.0
    FMU's results are the FMI 2.0 FMU's, value for value, and finite."""
    frame3 = fmpy_simulate(fmu3_path(name), tmp_path / "fmi3.csv", 2.0, 0.01)
    frame2 = fmpy_simulate(fmu_path(name), tmp_path / "fmi2.csv", 2.0, 0.01)
    assert len(frame3) == 201 and list(frame3.columns) == list(frame2.columns)
    assert frame3.equals(frame2)


def test_build_fmi_version_3_writes_self_contained_fmi3_archives(tmp_path, monkeypatch, capsys):
    """`vtol-cosim build --fmi-version 3` builds the five FMI 3.0 FMUs and packs every scenario with
    them (SSD, FMUs and .ssv in one archive); without the option it builds FMI 2.0, and a version
    other than 2 or 3 is bad input (exit 2, one line)."""
    from vtol_cosim.build import fmus as build
    from vtol_cosim.cli import EXIT_BAD_INPUT, main

    asked: list[int] = []

    def output_dirs(fmi_version: int, root: Path | None = None) -> tuple[Path, Path]:
        assert root is None  # no --out: the default place
        asked.append(fmi_version)
        return tmp_path / f"fmus{fmi_version}", tmp_path / f"ssp{fmi_version}"

    monkeypatch.setattr(build, "output_dirs", output_dirs)
    assert main(["build", "--fmi-version", "3"]) == 0
    assert asked == [3]
    assert sorted(p.stem for p in (tmp_path / "fmus3").glob("*.fmu")) == sorted(PROJECT_FMUS)
    archives = sorted((tmp_path / "ssp3").glob("*.ssp"))
    assert [a.stem for a in archives] == build.scenario_names()
    with zipfile.ZipFile(tmp_path / "ssp3" / "simultaneous.ssp") as archive:
        names = archive.namelist()
        assert "SystemStructure.ssd" in names and "resources/PayloadRelease.ssv" in names
        for name in PROJECT_FMUS:
            with zipfile.ZipFile(archive.open(f"resources/{name}.fmu")) as fmu:
                assert ElementTree.fromstring(fmu.read("modelDescription.xml")).get("fmiVersion") == "3.0"
    monkeypatch.setattr(build, "build_all", lambda *args, **kwargs: [])
    monkeypatch.setattr(build, "pack_all", lambda *args, **kwargs: [])
    assert main(["build"]) == 0 and asked == [3, 2]
    capsys.readouterr()
    with pytest.raises(SystemExit) as exit_:
        main(["build", "--fmi-version", "4"])
    assert exit_.value.code == EXIT_BAD_INPUT
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_the_fmi3_wind_flies_one_gust_history_at_any_step(unzipped_fmu):
    """As the FMI 2.0 Wind (test_wind_fmu.py): steps of 10 ms, of 20 ms, and 10 ms continued at
    20 ms from a serialised FMI 3.0 state give the same gusts at the common times (1e-12 m/s)."""

    def fly(*legs: tuple[float, int]) -> dict[float, list[object]]:
        wind = Instance(*unzipped_fmu("Wind", 3), {"seed": 5})
        out, start = {}, 0.0
        for step, count in legs:
            state = wind.slave.serializeFMUState(wind.slave.getFMUState())
            wind.slave.setFMUState(wind.slave.deserializeFMUState(state))
            for n in range(count):
                wind.set({"altitude": 4.0, "airspeed": 2.0})
                wind.slave.doStep(start + n * step, start + (n + 1) * step - (start + n * step))
                out[round(start + (n + 1) * step, 9)] = wind.get(["wind_x", "wind_y", "wind_z"])
            start += count * step
        wind.close()
        return out

    reference = fly((0.01, 400))
    for other in (fly((0.02, 200)), fly((0.01, 100), (0.02, 150))):
        common = set(reference) & set(other)
        assert len(common) >= 150
        assert max(abs(a - b) for t in common for a, b in zip(reference[t], other[t])) < 1e-12
