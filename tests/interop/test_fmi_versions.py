"""FMI 1.0, 2.0 and 3.0 in one system (issue 14), against fmpy's FMU1Slave, FMU2Slave and FMU3Slave.

CToy (tests/corpus/cversions.c, built with gcc in each version) is x' = u + v, y = k x, j = i + 1,
c = not b. Three of them in a ring, A (FMI 3.0) -> B (FMI 2.0) -> C (FMI 1.0) -> A, carry a Real
(with a linear transformation on A.y -> B.u), an Integer (A's is an Int64) and a Boolean (C's is
a char) each way. A is bound inline (a parameter and the start value of its unconnected input v),
B and C by one .ssv that also holds a name no variable has. B resets k in fmi2SetupExperiment, as
some exporters do: its bound k shows that the values are set after that call. The FMUs live beside
the system's folder, reached by `../fmus/...`. The reference is the same Jacobi loop written out
with fmpy's slaves, in the order of fmpy's own simulate_fmu.
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from corpus.cversions import build_ctoy
from corpus.fixtures import error_fmu_dir, toy_fmu_dir, workspace  # noqa: F401 (fixtures)
from corpus.toy_faulty import DISCARD
from corpus.toys import HAVE_GCC
from fmpy import read_model_description
from fmpy.fmi1 import FMU1Slave
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_RUN_FAILED, ConfigurationError, SimulationEnded
from vtol_cosim.master.routing import SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.plan.checks import check_range
from vtol_cosim.plan.model_description import read_fmu_info
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

pytestmark = pytest.mark.skipif(not HAVE_GCC, reason="CToy is compiled with gcc")
x86_64 = pytest.mark.skipif(
    platform.machine().lower() not in ("x86_64", "amd64"), reason="two processes run on x86-64 only"
)

H, STOP = 0.1, 1.0
VERSION = {"A": 3, "B": 2, "C": 1}
FEED = {"A": "C", "B": "A", "C": "B"}  # each component's inputs u, i, b come from this one
LINEAR = {"B": (0.5, 0.1)}  # A.y -> B.u: factor, offset
VALUES = {"A": {"k": 2.0, "x0": 1.0, "v": 0.25}, "B": {"k": -0.5, "x0": 0.5}, "C": {"k": 1.5, "v": -0.2}}
COLUMNS = [f"{c}.{n}" for c in VERSION for n in ("x", "y", "j", "c")] + ["A.yf"]

NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
)
TYPES = {"u": "Real", "y": "Real", "i": "Integer", "j": "Integer", "b": "Boolean", "c": "Boolean"}


def _connectors() -> str:
    kinds = {"u": "input", "i": "input", "b": "input", "y": "output", "j": "output", "c": "output"}
    return "".join(
        f'<ssd:Connector name="{n}" kind="{k}"><ssc:{TYPES[n]}/></ssd:Connector>' for n, k in kinds.items()
    )


def _inline(values: dict[str, float]) -> str:
    parameters = "".join(
        f'<ssv:Parameter name="{n}"><ssv:Real value="{v!r}"/></ssv:Parameter>' for n, v in values.items()
    )
    return (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        f'<ssv:ParameterSet version="1.0" name="inline"><ssv:Parameters>{parameters}</ssv:Parameters>'
        "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    )


def ssd(extra: dict[str, dict[str, float]] | None = None, in_cm: bool = False) -> str:
    """The ring; `extra` adds inline values per component (after the others: on A's own bindings,
    for B and C at the system's level after shared.ssv, by hierarchical names, SSP 1.0 §5.3.3);
    `in_cm`: A's connector y in cm (A's FMU gives y in m: the master converts, then the
    transformation applies)."""
    extra = extra or {}
    components = []
    for name, version in VERSION.items():
        bindings = ""
        if name == "A":
            bindings = _inline(VALUES[name] | extra.get(name, {}))
        connectors = _connectors()
        if in_cm and name == "A":
            connectors = connectors.replace(
                'kind="output"><ssc:Real/>', 'kind="output"><ssc:Real unit="cm"/>'
            )
        components.append(
            f'<ssd:Component name="{name}" source="../fmus/CToy{version}.fmu">'
            f"<ssd:Connectors>{connectors}</ssd:Connectors>{bindings}</ssd:Component>"
        )
    later = {f"{c}.{n}": v for c in ("B", "C") for n, v in extra.get(c, {}).items()}
    system_bindings = '<ssd:ParameterBindings><ssd:ParameterBinding source="shared.ssv"/>' + (
        _inline(later).removeprefix("<ssd:ParameterBindings>") if later else "</ssd:ParameterBindings>"
    )
    connections = []
    for end, start in FEED.items():
        for output, input_ in (("y", "u"), ("j", "i"), ("c", "b")):
            linear = ""
            if output == "y" and end in LINEAR:
                factor, offset = LINEAR[end]
                linear = f'<ssc:LinearTransformation factor="{factor}" offset="{offset}"/>'
            connections.append(
                f'<ssd:Connection startElement="{start}" startConnector="{output}" endElement="{end}" '
                f'endConnector="{input_}">{linear}</ssd:Connection>'
            )
    units = '<ssd:Units><ssc:Unit name="cm"><ssc:BaseUnit m="1" factor="0.01"/></ssc:Unit></ssd:Units>'
    return (
        '<?xml version="1.0" encoding="UTF-8"?>'
        f'<ssd:SystemStructureDescription {NS} version="1.0" name="ring">'
        f'<ssd:System name="ring">{system_bindings}<ssd:Elements>{"".join(components)}</ssd:Elements>'
        f"<ssd:Connections>{''.join(connections)}</ssd:Connections></ssd:System>{units if in_cm else ''}"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/></ssd:SystemStructureDescription>'
    )


def ssv() -> str:
    """One set for B and C, bound at the system (hierarchical names), and a name no variable has."""
    values = {f"{c}.{n}": v for c in ("B", "C") for n, v in VALUES[c].items()} | {"B.nonsense": 1.0}
    parameters = "".join(
        f'<ssv:Parameter name="{n}"><ssv:Real value="{v!r}"/></ssv:Parameter>' for n, v in values.items()
    )
    return (
        f'<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet {NS} version="1.0" name="shared">'
        f"<ssv:Parameters>{parameters}</ssv:Parameters></ssv:ParameterSet>"
    )


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("ctoys") / "fmus"
    folder.mkdir()
    for version in (1, 2, 3):
        build_ctoy(folder, version)
    return folder


def system(
    root: Path, fmus: Path, extra: dict[str, dict[str, float]] | None = None, in_cm: bool = False
) -> Path:
    """`root/sys` with the SSD and the .ssv; the FMUs in `root/fmus`, beside it."""
    if not (root / "fmus").exists():
        shutil.copytree(fmus, root / "fmus")
    folder = root / "sys"
    folder.mkdir(exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(ssd(extra, in_cm))
    (folder / "shared.ssv").write_text(ssv())
    return folder


# -- the reference: the same Jacobi loop over fmpy's slaves -----------------------------------------
class Reference:
    """One CToy through fmpy's slave of its version, typed get/set by variable name."""

    def __init__(self, fmu: Path, name: str, unzipped: Path) -> None:
        import fmpy

        self.description = read_model_description(str(fmu))
        self.version = VERSION[name]
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.type = {v.name: v.type for v in self.description.modelVariables}
        fmpy.extract(str(fmu), str(unzipped))
        cls = {1: FMU1Slave, 2: FMU2Slave, 3: FMU3Slave}[self.version]
        token = self.description.instantiationToken if self.version == 3 else self.description.guid
        self.fmu = cls(
            guid=token,
            unzipDirectory=str(unzipped),
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=name,
        )

    def _call(self, direction: str, name: str):
        kind = self.type[name]
        if self.version < 3:
            kind = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean"}[kind]
        return getattr(self.fmu, f"{direction}{kind}")

    def get(self, name: str):
        return self._call("get", name)([self.vr[name]])[0]

    def set(self, name: str, value) -> None:
        self._call("set", name)([self.vr[name]], [value])


def fmpy_answers(fmus: Path, tmp: Path, values: dict, steps: int, linear: dict = LINEAR) -> pd.DataFrame:
    """The ring stepped by hand with fmpy: instantiate, (setupExperiment,) set, initialise with the
    outputs routed into the inputs until they settle (as the master does), then Jacobi steps."""
    slaves = {c: Reference(fmus / f"CToy{v}.fmu", c, tmp / c) for c, v in VERSION.items()}

    def outputs() -> dict:
        row = {f"{c}.{n}": s.get(n) for c, s in slaves.items() for n in ("x", "y", "j", "c")}
        return row | {"A.yf": slaves["A"].get("yf")}

    def route(row: dict) -> None:
        for c, slave in slaves.items():
            factor, offset = linear.get(c, (1.0, 0.0))
            slave.set("u", factor * row[f"{FEED[c]}.y"] + offset)
            slave.set("i", int(row[f"{FEED[c]}.j"]))
            slave.set("b", bool(row[f"{FEED[c]}.c"]))

    for c, slave in slaves.items():
        slave.fmu.instantiate()
        if slave.version == 2:
            slave.fmu.setupExperiment(startTime=0.0, stopTime=STOP)
        for n, v in values[c].items():
            slave.set(n, v)
    for slave in slaves.values():
        if slave.version == 1:
            slave.fmu.initialize(tStart=0.0, stopTime=STOP)
        elif slave.version == 2:
            slave.fmu.enterInitializationMode()
        else:
            slave.fmu.enterInitializationMode(startTime=0.0, stopTime=STOP)
    previous = None
    while (row := outputs()) != previous:
        previous = row
        route(row)
    for slave in slaves.values():
        if slave.version > 1:
            slave.fmu.exitInitializationMode()
    rows = [{"time": 0.0} | outputs()]
    for n in range(steps):
        route(rows[-1])
        for slave in slaves.values():
            slave.fmu.doStep(currentCommunicationPoint=n * H, communicationStepSize=H)
        rows.append({"time": (n + 1) * H} | outputs())
    for slave in slaves.values():
        slave.fmu.terminate()
        slave.fmu.freeInstance()
    return pd.DataFrame(rows).astype(float)


def ours(folder: Path, **options) -> pd.DataFrame:
    spec = ScenarioSpec(folder, step_size=H, outputs=Outputs(False, False, False, False), **options)
    return run_scenario(spec).result.to_pandas().reset_index().astype(float)


@pytest.mark.parametrize("in_cm", [False, True], ids=["same-units", "A.y-in-cm"])
def test_a_system_mixing_fmi_1_2_and_3_equals_fmpy(tmp_path, fmus, in_cm):
    """With A's connector y in cm, B.u = 0.5 (100 A.y) + 0.1: units convert before the transformation."""
    folder = system(tmp_path, fmus, in_cm=in_cm)
    linear = {"B": (50.0, 0.1)} if in_cm else LINEAR
    theirs = fmpy_answers(fmus, tmp_path, VALUES, round(STOP / H), linear)
    mine = ours(folder)
    assert len(mine) == len(theirs) == 11
    np.testing.assert_allclose(mine["time"], theirs["time"], rtol=0, atol=1e-12)
    for column in COLUMNS:
        np.testing.assert_allclose(mine[column], theirs[column], rtol=0, atol=1e-12, err_msg=column)
    # the bindings reached the FMUs: B's k survived its reset in setupExperiment, A's input start v
    assert mine["B.y"].iloc[0] == pytest.approx(-0.5 * 0.5)
    assert mine["A.x"].iloc[1] > 1.0 + 0.25 * H - 1e-12  # v adds to A's rate from the start
    assert mine["A.yf"].iloc[-1] == pytest.approx(mine["A.y"].iloc[-1], rel=1e-7)  # through a Float32


@x86_64
def test_two_processes_step_the_mixed_system_as_one_does(tmp_path, fmus):
    folder = system(tmp_path, fmus)
    one = ours(folder, processes=1)
    two = ours(folder, processes=2, worker_components=("B", "C"))
    pd.testing.assert_frame_equal(one, two)


def test_a_name_no_variable_has_is_ignored_with_a_warning_that_validate_lists(tmp_path, fmus, capsys):
    folder = system(tmp_path, fmus)
    assert main(["validate", str(folder)]) == 0
    out = capsys.readouterr().out
    assert "B has no such variable 'nonsense': the value is ignored (warning)" in out
    assert "shared.ssv" in out and "0 errors" in out
    code = main(["run", str(folder), "--out", str(tmp_path / "out"), "--set", "B.nonsense=1"])
    assert code == 2 and "B has no parameter 'nonsense'" in capsys.readouterr().err  # --set stays strict


@x86_64
@pytest.mark.parametrize(
    "component, call", [("A", "fmi3DoStep"), ("B", "fmi2DoStep")], ids=["fmi3-terminate", "fmi2-terminated"]
)
def test_an_fmu_ending_the_simulation_ends_the_run_with_its_results(tmp_path, fmus, capsys, component, call):
    """t_end = 0.35 s: the step from 0.3 s to 0.4 s completes, then the FMU ends the simulation."""
    folder = system(tmp_path, fmus, {component: {"t_end": 0.35}})
    full = ours(system(tmp_path / "full", fmus))
    out = tmp_path / "out"
    assert main(["run", str(folder), "--out", str(out), "--step", str(H), "--processes", "1"]) == 0
    err = capsys.readouterr().err
    how = "terminateSimulation" if component == "A" else "fmi2Discard with fmi2Terminated"
    note = (
        f"note: {component} (CToy{VERSION[component]}.fmu) ended the simulation at t = 0.4 s ({call}: {how})"
    )
    assert note in err and "error" not in err
    written = pd.read_csv(out / "results.csv")
    assert list(written["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4], abs=1e-12)
    for column in COLUMNS:  # every result up to the end, as the full run has it
        np.testing.assert_allclose(written[column], full[column][:5], rtol=0, atol=1e-12, err_msg=column)
    two = out.parent / "two"
    argv = [
        "run",
        str(folder),
        "--out",
        str(two),
        "--step",
        str(H),
        "--processes",
        "2",
        "--worker-components",
    ]
    assert main([*argv, component]) == 0
    assert (two / "results.csv").read_bytes() == (out / "results.csv").read_bytes()


@pytest.mark.parametrize("version", [3, 2, 1])
def test_an_fmu_of_each_version_calling_exit_fails_the_run_with_its_results(tmp_path, fmus, version):
    """CToy of FMI `version` calls exit(version) in its step from 0.3 s (CTOY_EXIT): the run ends
    with exit 1 and the line, the rows up to 0.3 s and summary.json written, whatever the status."""
    folder, out = system(tmp_path, fmus), tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "vtol_cosim.cli", "run", str(folder), "--out", str(out), "--step", str(H)],
        env={**os.environ, "CTOY_EXIT": f"{version}:0.3"},
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    line = f"exit({version}) called by an FMU's native code after t = 0.3 s: refused"
    assert done.returncode == EXIT_RUN_FAILED and done.stderr.count("\n") == 1 and line in done.stderr
    assert list(pd.read_csv(out / "results.csv")["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-12)
    assert line in json.loads((out / "summary.json").read_text())["failure"]


def test_a_parameter_bound_in_the_ssd_survives_an_fmu_resetting_it_in_setup_experiment(tmp_path, fmus):
    """CToy2 sets k = 0 in fmi2SetupExperiment: bound before that call, k would be lost (y = 0)."""
    folder = system(tmp_path, fmus, {"B": {"k": 3.0}})
    mine = ours(folder)
    assert mine["B.y"].iloc[0] == pytest.approx(3.0 * 0.5, abs=1e-15)
    assert np.allclose(mine["B.y"], 3.0 * mine["B.x"], rtol=0, atol=1e-12)


@pytest.mark.parametrize("version", [1, 2, 3])
def test_each_model_description_is_checked_against_its_own_fmi_xsd(tmp_path, fmus, version):
    import zipfile

    source = fmus / f"CToy{version}.fmu"
    assert read_fmu_info(source).fmi_version == f"{version}.0"
    broken = tmp_path / f"CToy{version}.fmu"
    shutil.copy2(source, broken)
    assert read_fmu_info(broken).fmi_version == f"{version}.0"  # read once, remembered
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                data = data.replace(b'name="u"', b'name="u" bogus="1"', 1)
            zout.writestr(item, data)
    with pytest.raises(ConfigurationError, match=rf"bogus.*\(FMI {version}\.0 XSD\)"):  # changed: read again
        read_fmu_info(broken)


@x86_64
def test_a_pythonfmu_step_returning_false_ends_the_run_in_one_process_or_two(workspace, capsys):  # noqa: F811
    """pythonfmu turns do_step's False into fmi2Discard with fmi2Terminated: the FMU ends the
    simulation within the step from 0.3 s, so the run keeps the points up to 0.3 s and succeeds."""
    folder = workspace.system()
    outputs = []
    for processes in ("1", "2"):
        argv = workspace.run(folder, "--set", f"F.mode={DISCARD}", "--set", "F.t_fail=0.3")
        assert main([*argv, "--processes", processes, "--worker-components", "F"]) == 0
        assert "note: F (Faulty.fmu) ended the simulation at t = 0.3 s (fmi2DoStep" in capsys.readouterr().err
        outputs.append((workspace.out / "results.csv").read_bytes())
        written = pd.read_csv(workspace.out / "results.csv")
        assert list(written["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3], abs=1e-12)
    assert outputs[0] == outputs[1]


@pytest.mark.parametrize("component", ["A", "B", "C"])
def test_between_steps_only_inputs_and_tunable_parameters_can_be_set(tmp_path, fmus, component):
    """k is fixed: before initialisation only. t_end is tunable in FMI 2.0 and 3.0 (FMI 1.0 has no
    tunable parameters). v is an input: it changes the next step's rate."""
    folder = system(tmp_path, fmus)
    with open_system(folder) as ring:
        plan = make_plan(ring)
    k, buffers = plan.index(component), SignalBuffers(plan)
    with Slave(plan.components[k], k, buffers) as slave:
        slave.instantiate()
        slave.setup_experiment(0.0, STOP)
        slave.set_parameters()
        slave.set_value("k", 4.0)  # a fixed parameter, before initialisation: allowed
        slave.enter_initialization_mode(0.0)
        slave.exit_initialization_mode(0.0)
        slave.do_step(0.0, H)
        with pytest.raises(ConfigurationError, match=rf"{component}\.k is a fixed parameter: .* before init"):
            slave.set_value("k", 5.0, H)
        if VERSION[component] > 1:
            slave.set_value("t_end", 0.15, H)
            with pytest.raises(SimulationEnded):
                slave.do_step(H, H)
        else:
            with pytest.raises(ConfigurationError, match="C.t_end is a fixed parameter"):
                slave.set_value("t_end", 0.15, H)
            slave.set_value("v", 10.0, H)
            slave.do_step(H, H)
            slave.get_all_outputs(2 * H)
            reals = buffers.outputs["Real"]
            x = next(p for p in range(len(reals)) if buffers.output_name("Real", p) == "C.x")
            assert reals[x] == pytest.approx(H * VALUES["C"]["v"] + H * 10.0, abs=1e-15)  # u stays 0


def test_a_value_outside_an_fmi3_integer_type_is_refused(fmus):
    info = read_fmu_info(fmus / "CToy3.fmu")
    assert check_range(info, "i", 2**31 - 1) is None  # Int32
    info.variables["i"].type = "Int8"  # as an FMU declaring an Int8 input would
    assert check_range(info, "i", 127) is None
    assert check_range(info, "i", 128) == "value 128 does not fit the FMU's Int8"


TOOL = b'<Model entryPoint="fmu://m" manualStart="false" type="application/x-tool"/></CoSimulation_Tool>'


@pytest.mark.parametrize(
    "version, replacements, message",
    [
        (
            2,
            [(b'fmiVersion="2.0"', b'fmiVersion="4.0"')],
            "fmiVersion '4.0' is not supported (FMI 1.0, 2.0 or 3.0)",
        ),
        (1, [(b"<Implementation>", b"<!--"), (b"</Implementation>", b"-->")], "not a co-simulation FMU"),
        (
            1,
            [(b"<CoSimulation_StandAlone>", b"<CoSimulation_Tool>"), (b"</CoSimulation_StandAlone>", TOOL)],
            "co-simulation through a tool is not supported",
        ),
    ],
    ids=["fmi-4", "fmi-1-model-exchange", "fmi-1-tool"],
)
def test_what_is_not_a_supported_co_simulation_fmu_is_refused(tmp_path, fmus, version, replacements, message):
    import zipfile

    doctored = tmp_path / f"CToy{version}.fmu"
    with zipfile.ZipFile(fmus / doctored.name) as zin, zipfile.ZipFile(doctored, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                for old, new in replacements:
                    assert old in data
                    data = data.replace(old, new)
            zout.writestr(item, data)
    with pytest.raises(ConfigurationError, match=re.escape(message)):
        read_fmu_info(doctored)


def test_gauss_seidel_ends_where_jacobi_does_with_its_own_results(tmp_path, fmus):
    """B ends the simulation after completing the step to 0.4 s; the FMUs after it in Gauss-Seidel
    order complete that step too, and the results equal the full Gauss-Seidel run's up to there."""
    ended = ours(system(tmp_path, fmus, {"B": {"t_end": 0.35}}), algorithm="gauss-seidel")
    full = ours(system(tmp_path / "full", fmus), algorithm="gauss-seidel")
    assert list(ended["time"]) == pytest.approx([0.0, 0.1, 0.2, 0.3, 0.4], abs=1e-12)
    pd.testing.assert_frame_equal(ended[COLUMNS], full[COLUMNS].iloc[:5])
    assert not full[COLUMNS].iloc[:5].equals(ours(system(tmp_path / "jacobi", fmus))[COLUMNS].iloc[:5])
