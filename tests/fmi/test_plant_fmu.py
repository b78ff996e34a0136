"""The built Plant.fmu through fmpy, as users will run it.

Physics tolerances as in tests/physics/test_airframe.py (the FMU runs the same core): hover within 1e-8 m over
60 s, vertical acceleration 1e-9 relative (RK4 is exact for constant acceleration).
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import os
import re
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest
import xmlschema
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vtol_cosim.paths import CHECKOUT, SCHEMA_DIR
from vtol_physics.airframe import AirframeParameters

FMU_NAME = "Plant"  # the FMU of the fixtures `fmu` and `unzipped` (conftest.py)

DEFAULTS = AirframeParameters()
M_LOADED, M_EMPTY = 40.47, 32.47
NO_STORES = (8.3268, 1.2168, 9.5178, 0.0, 0.0288, 0.0)
CONTRACT_INPUTS = {
    "omega1",
    "omega2",
    "omega3",
    "omega4",
    "mass",
    "Ixx",
    "Iyy",
    "Izz",
    "Ixy",
    "Ixz",
    "Iyz",
    "wind_x",
    "wind_y",
    "wind_z",
}
CONTRACT_OUTPUTS = {"x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r", "speed"}
ISSUE_PARAMETERS = {
    "k_lift",
    "k_drag",
    "arm_length",
    "g",
    "drag_coeff",
    "area_x",
    "area_y",
    "area_z",
    "x0",
    "y0",
    "z0",
    "phi0",
    "theta0",
    "psi0",
    "vx0",
    "vy0",
    "vz0",
    "p0",
    "q0",
    "r0",
}


@pytest.fixture(scope="module")
def description(fmu: Path):
    return read_model_description(str(fmu))


class PlantRun:
    """One instance of the FMU over FMU2Slave, addressed by variable name."""

    def __init__(self, fmu: Path, unzipped: Path, parameters: dict[str, float], name: str = "plant") -> None:
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Plant", instanceName=name
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        if parameters:
            self.set(**parameters)
        self.slave.exitInitializationMode()
        self.steps = 0

    def set(self, **values: float) -> None:
        self.slave.setReal([self.vr[n] for n in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return self.slave.getReal([self.vr[n] for n in names])

    def step(self, h: float) -> None:
        self.slave.doStep(self.steps * h, h)
        self.steps += 1

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()


def hover_omega(mass: float) -> float:
    return math.sqrt(mass * DEFAULTS.g / (4.0 * DEFAULTS.k_lift))


# -- the modelDescription ------------------------------------------------------------------------
def test_validates_with_fmpy_and_the_fmi2_schema(fmu: Path) -> None:
    assert validate_fmu(str(fmu)) == []
    schema = xmlschema.XMLSchema(str(SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd"))
    with zipfile.ZipFile(fmu) as archive:
        schema.validate(archive.read("modelDescription.xml").decode())


def test_interface_names_of_the_contract(description) -> None:
    by_causality: dict[str, set[str]] = {}
    for v in description.modelVariables:
        by_causality.setdefault(v.causality, set()).add(v.name)
    assert CONTRACT_INPUTS <= by_causality["input"]
    assert CONTRACT_OUTPUTS <= by_causality["output"]
    assert ISSUE_PARAMETERS <= by_causality["parameter"]


def test_every_variable_has_a_description_and_every_real_a_declared_unit(description) -> None:
    declared = {u.name for u in description.unitDefinitions}
    for v in description.modelVariables:
        assert v.description and len(v.description) > 15, v.name
        if v.type == "Real":
            assert v.unit in declared, v.name
        else:
            assert v.type == "Boolean", v.name  # FMI 2.0 gives units to Reals only
    frames = ("inertial", "body", "Euler", "Eq.", "Table", "RK4", "CoM", "ground")
    for v in description.modelVariables:
        if v.causality in ("input", "output"):
            assert any(word in v.description for word in frames), v.name


def test_rotor_numbering_positions_and_spin_are_described(description) -> None:
    text = description.description
    for number, place, spin in (
        (1, "front-right", "counter-clockwise"),
        (2, "front-left", "clockwise"),
        (3, "rear-left", "counter-clockwise"),
        (4, "rear-right", "clockwise"),
    ):
        assert re.search(rf"rotor {number} {place}: azimuth [-+]\d+ deg.*?spins {spin}", text), number
        omega = next(v for v in description.modelVariables if v.name == f"omega{number}")
        assert (
            f"rotor {number} {place}" in omega.description
            and f"spins {spin} seen from above" in omega.description
        )
    assert "k_lift*omega^2" in text and "k_drag*omega^2" in text


def test_parameter_defaults_are_the_core_defaults(description) -> None:
    for v in description.modelVariables:
        if v.causality == "parameter":
            default = getattr(DEFAULTS, v.name)
            start = v.start if v.type == "Real" else v.start == "true"
            assert float(start) == pytest.approx(float(default), rel=1e-15), v.name


# -- physics through FMI --------------------------------------------------------------------------
def test_hover_through_fmi(fmu: Path, unzipped: Path) -> None:
    """60 s at hover speeds from z0 = 10 m: within 1e-8 m, outputs visible during initialisation."""
    run = PlantRun(fmu, unzipped, {"z0": 10.0, "x0": 1.0})
    w = hover_omega(M_LOADED)
    run.set(omega1=w, omega2=w, omega3=w, omega4=w)
    for _ in range(6000):
        run.step(0.01)
    x, y, z, speed, phi, theta = run.get("x", "y", "z", "speed", "phi", "theta")
    run.close()
    assert abs(z - 10.0) < 1e-8 and abs(x - 1.0) < 1e-8 and abs(y) < 1e-8 and speed < 1e-9
    assert max(abs(phi), abs(theta)) < 1e-12


def test_outputs_show_the_initial_state_during_initialisation(fmu: Path, unzipped: Path) -> None:
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(
        guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Plant", instanceName="init"
    )
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.setReal([vr["z0"], vr["psi0"], vr["vx0"]], [12.0, 0.5, 3.0])
    assert slave.getReal([vr["z"], vr["psi"], vr["vx"], vr["speed"]]) == [12.0, 0.5, 3.0, 3.0]
    slave.exitInitializationMode()
    assert slave.getReal([vr["z"], vr["psi"], vr["vx"]]) == [12.0, 0.5, 3.0]
    slave.terminate()
    slave.freeInstance()


@pytest.mark.parametrize("mass", [M_LOADED, M_EMPTY])
def test_vertical_acceleration_through_fmi(fmu: Path, unzipped: Path, mass: float) -> None:
    w = 1.15 * hover_omega(M_LOADED)
    expected = 4 * DEFAULTS.k_lift * w * w / mass - DEFAULTS.g
    run = PlantRun(fmu, unzipped, {})
    run.set(omega1=w, omega2=w, omega3=w, omega4=w, mass=mass)
    for _ in range(200):
        run.step(0.01)
    z, vz = run.get("z", "vz")
    run.close()
    assert z == pytest.approx(0.5 * expected * 2.0**2, rel=1e-9)
    assert vz == pytest.approx(expected * 2.0, rel=1e-9)


def test_mass_step_through_fmi(fmu: Path, unzipped: Path) -> None:
    """Hovering loaded, both stores go at t = 1 s: vz continuous, then a = T/m_new - g."""
    w = hover_omega(M_LOADED)
    run = PlantRun(fmu, unzipped, {"z0": 20.0})
    run.set(omega1=w, omega2=w, omega3=w, omega4=w)
    for _ in range(100):
        run.step(0.01)
    (vz_before,) = run.get("vz")
    run.set(mass=M_EMPTY, Ixx=NO_STORES[0], Iyy=NO_STORES[1], Izz=NO_STORES[2], Ixz=NO_STORES[4])
    run.step(0.01)
    (vz_after,) = run.get("vz")
    run.close()
    expected = 4 * DEFAULTS.k_lift * w * w / M_EMPTY - DEFAULTS.g
    assert vz_before == pytest.approx(0.0, abs=1e-10)
    assert vz_after == pytest.approx(expected * 0.01, rel=1e-9)


def test_two_instances_in_one_process_are_independent(fmu: Path, unzipped: Path) -> None:
    low, high = PlantRun(fmu, unzipped, {}, "low"), PlantRun(fmu, unzipped, {"z0": 5.0}, "high")
    for _ in range(50):
        low.step(0.01)
        high.step(0.01)
    assert low.get("z") == [0.0] and 0.0 < high.get("z")[0] < 5.0
    low.close()
    high.close()


def test_bad_input_stops_the_step(fmu: Path, unzipped: Path) -> None:
    run = PlantRun(fmu, unzipped, {})
    run.set(mass=-1.0)
    with pytest.raises(FMICallException):
        run.step(0.01)


# -- self-contained ------------------------------------------------------------------------------
def test_archive_holds_everything_it_imports_beyond_numpy(fmu: Path) -> None:
    with zipfile.ZipFile(fmu) as archive:
        names = set(archive.namelist())
    for module in (
        "vtol_plant.py",
        "vtol_physics/__init__.py",
        "vtol_physics/airframe.py",
        "vtol_physics/frames.py",
        "vtol_physics/rotors.py",
        "vtol_fmi/__init__.py",
        "vtol_fmi/slave.py",
        "pythonfmu/fmi2slave.py",
        "requirements.txt",
        "slavemodule.txt",
    ):
        assert f"resources/{module}" in names, module
    with zipfile.ZipFile(fmu) as archive:
        assert archive.read("resources/requirements.txt").decode().split() == ["numpy>=1.24"]
        sources = {n: archive.read(n).decode() for n in names if n.endswith(".py")}
    bundled = {n.split("/")[1].removesuffix(".py") for n in names if n.startswith("resources/")}
    stdlib = set(sys.stdlib_module_names)
    for name, text in sources.items():
        if "/pythonfmu/" in name:
            continue  # pythonfmu's own builder tools import more, but the FMU never runs them
        for match in re.finditer(r"^\s*(?:from|import)\s+([A-Za-z_][\w]*)", text, re.MULTILINE):
            top = match.group(1)
            assert top in stdlib or top in bundled or top in ("numpy", "__future__"), (name, top)


def _distribution_closure(name: str, seen: dict[str, importlib.metadata.Distribution]) -> None:
    distribution = importlib.metadata.distribution(name)
    key = distribution.metadata["Name"].lower().replace("_", "-")
    if key in seen:
        return
    seen[key] = distribution
    for requirement in distribution.requires or []:
        if "extra ==" in requirement:
            continue
        _distribution_closure(re.split(r"[\s;<>=!~\[(]", requirement, maxsplit=1)[0], seen)


def _link_closure(folder: Path, roots: tuple[str, ...]) -> list[str]:
    """Symlink the top-level importable entries of `roots` and their dependencies into `folder`."""
    closure: dict[str, importlib.metadata.Distribution] = {}
    for root in roots:
        _distribution_closure(root, closure)
    for distribution in closure.values():
        for file in distribution.files or []:
            top = file.parts[0]
            if top in ("..", "__pycache__") or top.endswith((".dist-info", ".pth", ".egg-info")):
                continue
            link = folder / top
            if not link.exists():
                link.symlink_to(distribution.locate_file(top))
    return sorted(closure)


def test_loads_and_steps_where_only_fmpy_and_numpy_are_installed(fmu: Path, tmp_path: Path) -> None:
    """A `python -S` process whose path is the stdlib plus links to fmpy, numpy and fmpy's own
    dependencies: scipy, pythonfmu and our packages are not importable there, yet the FMU runs
    (its physics imported from its own resources) and climbs at 4 k w^2 / m - g."""
    links = tmp_path / "site"
    links.mkdir()
    distributions = _link_closure(links, ("fmpy", "numpy"))
    assert "scipy" not in distributions and "pythonfmu" not in distributions
    w = 1.15 * hover_omega(M_LOADED)
    script = textwrap.dedent(f"""
        import importlib.util, json, sys
        sys.path.insert(0, {str(links)!r})
        assert not any("site-packages" in p for p in sys.path[1:]), sys.path
        missing = [n for n in ("scipy", "pythonfmu", "vtol_physics", "vtol_fmi", "vtol_cosim")
                   if importlib.util.find_spec(n) is None]
        from fmpy import read_model_description, extract
        from fmpy.fmi2 import FMU2Slave
        fmu = {str(fmu)!r}
        md = read_model_description(fmu)
        vr = {{v.name: v.valueReference for v in md.modelVariables}}
        unzipped = extract(fmu)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="Plant", instanceName="p")
        slave.instantiate(); slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode(); slave.exitInitializationMode()
        slave.setReal([vr["omega%d" % i] for i in range(1, 5)], [{w!r}] * 4)
        for n in range(100):
            slave.doStep(n * 0.01, 0.01)
        z, = slave.getReal([vr["z"]])
        physics = sys.modules["vtol_physics.airframe"].__file__
        slave.terminate(); slave.freeInstance()
        print(json.dumps({{"missing": missing, "z": z, "physics": physics}}))
    """)
    environment = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    result = subprocess.run(
        [sys.executable, "-S", "-c", script],
        check=False,
        cwd=tmp_path,
        env=environment,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["missing"] == ["scipy", "pythonfmu", "vtol_physics", "vtol_fmi", "vtol_cosim"]
    assert report["physics"].endswith("/resources/vtol_physics/airframe.py")
    assert not report["physics"].startswith(str(CHECKOUT))
    expected = 4 * DEFAULTS.k_lift * w * w / M_LOADED - DEFAULTS.g
    assert report["z"] == pytest.approx(0.5 * expected, rel=1e-9)
