"""SSP 2.0 files (issue 25): validated against the SSP 2.0 schemas, FMI 3.0 types, arrays, refusals.

The system: A and B are CArray3 (tests/corpus/carray.c: y[2] = K u, K a 2x2 parameter), T is CToy3
(tests/corpus/cversions.c, FMI 3.0: y = k x). The SSD is version 2.0 with FMI 3.0 connector types
(ssc:Float64) and array connectors (ssc:Dimension): A.y -> B.u is one connection of two arrays.
B's K is bound by an SSP 2.0 array value (ssv:Float64, four values, row-major); T's k by an SSP
1.0 .ssv beside the 2.0 SSD (each file is validated by the schema of its own version).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from corpus.carray import build_carray
from corpus.cases import NS
from corpus.cversions import build_ctoy
from corpus.toys import HAVE_GCC
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError

pytestmark = pytest.mark.skipif(not HAVE_GCC, reason="the FMUs are compiled with gcc")

H, STOP = 0.1, 0.5
K_A = np.array([[1.0, 2.0], [3.0, 4.0]])  # CArray3's start value
K_B = np.array([[2.0, 0.0], [0.0, 3.0]])
U = np.array([1.0, 2.0])

A_CONNECTORS = '<ssd:Connector name="y" kind="output"><ssc:Float64/><ssc:Dimension size="2"/></ssd:Connector>'
B_CONNECTORS = '<ssd:Connector name="u" kind="input"><ssc:Float64/><ssc:Dimension/></ssd:Connector>'
B_VALUES = '<ssv:Parameter name="K"><ssv:Float64 value="2 0 0 3"/></ssv:Parameter>'


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("ssp2") / "fmus"
    folder.mkdir()
    build_carray(folder)
    build_ctoy(folder, 3)
    return folder


def ssd(a_connectors: str = A_CONNECTORS, b_connectors: str = B_CONNECTORS, b_values: str = B_VALUES) -> str:
    inline = (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        f'<ssv:ParameterSet version="2.0" name="b"><ssv:Parameters>{b_values}</ssv:Parameters>'
        "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    )
    return (
        f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} version="2.0" name="s2">'
        '<ssd:System name="s2"><ssd:Elements>'
        f'<ssd:Component name="A" source="../fmus/CArray3.fmu">'
        f"<ssd:Connectors>{a_connectors}</ssd:Connectors>"
        "</ssd:Component>"
        f'<ssd:Component name="B" source="../fmus/CArray3.fmu">'
        f"<ssd:Connectors>{b_connectors}</ssd:Connectors>"
        f"{inline}</ssd:Component>"
        '<ssd:Component name="T" source="../fmus/CToy3.fmu"><ssd:ParameterBindings>'
        '<ssd:ParameterBinding source="toy.ssv"/></ssd:ParameterBindings></ssd:Component>'
        "</ssd:Elements><ssd:Connections>"
        '<ssd:Connection startElement="A" startConnector="y" endElement="B" endConnector="u"/>'
        "</ssd:Connections></ssd:System>"
        f'<ssd:DefaultExperiment startTime="0" stopTime="{STOP}"/></ssd:SystemStructureDescription>'
    )


SSV_1 = (
    f'<?xml version="1.0" encoding="UTF-8"?><ssv:ParameterSet {NS} version="1.0" name="toy"><ssv:Parameters>'
    '<ssv:Parameter name="k"><ssv:Real value="3"/></ssv:Parameter>'
    '<ssv:Parameter name="x0"><ssv:Real value="2"/></ssv:Parameter>'
    "</ssv:Parameters></ssv:ParameterSet>"
)


def system(root: Path, fmus: Path, text: str | None = None, ssv: str = SSV_1) -> Path:
    shutil.copytree(fmus, root / "fmus", dirs_exist_ok=True)
    folder = root / "sys"
    folder.mkdir(exist_ok=True)
    (folder / "SystemStructure.ssd").write_text(ssd() if text is None else text)
    (folder / "toy.ssv").write_text(ssv)
    return folder


def run(folder: Path):
    return run_scenario(ScenarioSpec(folder, step_size=H, outputs=Outputs(False, False, False, False)))


def test_an_ssp_2_system_with_fmi_3_types_arrays_and_array_values(tmp_path, fmus):
    """B.u = A.y = K_A u (the whole array connected), B.y = K_B K_A u with B's K from its SSP 2.0
    array value; T's k and x0 from the SSP 1.0 .ssv: T.y = k x0 (its inputs are 0)."""
    frame = run(system(tmp_path, fmus)).result.to_pandas()
    np.testing.assert_array_equal(frame[["A.y[1]", "A.y[2]"]].to_numpy(), np.tile(K_A @ U, (6, 1)))
    np.testing.assert_array_equal(frame[["B.y[1]", "B.y[2]"]].to_numpy(), np.tile(K_B @ K_A @ U, (6, 1)))
    np.testing.assert_array_equal(frame["T.y"].to_numpy(), np.full(6, 6.0))


def test_the_command_line_validates_an_ssp_2_system(tmp_path, fmus, capsys):
    assert main(["validate", str(system(tmp_path, fmus))]) == 0
    assert "0 errors" in capsys.readouterr().out


def test_a_version_neither_ssp_1_nor_2_is_refused_in_one_line(tmp_path, fmus):
    folder = system(tmp_path, fmus, ssd().replace('version="2.0" name="s2"', 'version="3.0" name="s2"'))
    with pytest.raises(ConfigurationError, match=r"version '3.0' is not supported \(SSP 1.0 or 2.0\)"):
        run(folder)


def test_an_ssp_2_construct_in_an_ssp_1_file_is_an_xsd_error(tmp_path, fmus):
    folder = system(tmp_path, fmus, ssd().replace('version="2.0" name="s2"', 'version="1.0" name="s2"'))
    with pytest.raises(ConfigurationError, match=r"Float64.*\(XSD\)"):
        run(folder)


@pytest.mark.parametrize(
    "a_connectors, b_values, message",
    [
        (
            '<ssd:Connector name="y" kind="output"><ssc:Float64/><ssc:Dimension size="3"/></ssd:Connector>',
            B_VALUES,
            r"connector 'y' has dimensions 3, the FMU's variable 2",
        ),
        (
            A_CONNECTORS,
            '<ssv:Parameter name="K"><ssv:Float64 value="2 0 0"/></ssv:Parameter>',
            r"parameter 'K' gives 3 values, but it is an array of 4 elements",
        ),
        (
            '<ssd:Connector name="y" kind="output"><ssc:Binary/></ssd:Connector>',
            B_VALUES,
            r"ssc:Binary: binary data is not supported",
        ),
        (
            '<ssd:Connector name="y" kind="output"><ssc:Clock/></ssd:Connector>',
            B_VALUES,
            r"ssc:Clock: clocks are not supported",
        ),
        (
            A_CONNECTORS,
            '<ssv:Parameter name="K"><ssv:Binary value="00ff"/></ssv:Parameter>',
            r"ssv:Binary: binary data is not supported",
        ),
    ],
    ids=["wrong-size", "too-few-values", "binary-connector", "clock-connector", "binary-value"],
)
def test_what_cannot_be_honoured_is_refused_by_name(tmp_path, fmus, a_connectors, b_values, message):
    folder = system(tmp_path, fmus, ssd(a_connectors=a_connectors, b_values=b_values))
    with pytest.raises(ConfigurationError, match=message):
        run(folder)


def test_a_connector_without_a_type_takes_its_fmu_variables(tmp_path, fmus):
    """SSP 2.0 lets a connector leave its type out: the FMU variable's (here an array's) is taken."""
    typeless = '<ssd:Connector name="u" kind="input"/>'
    frame = run(system(tmp_path, fmus, ssd(b_connectors=typeless))).result.to_pandas()
    np.testing.assert_array_equal(frame[["B.y[1]", "B.y[2]"]].to_numpy(), np.tile(K_B @ K_A @ U, (6, 1)))


def test_scheduled_execution_is_refused_by_name(tmp_path, fmus):
    text = ssd().replace(
        '<ssd:Component name="A"', '<ssd:Component implementation="ScheduledExecution" name="A"'
    )
    with pytest.raises(ConfigurationError, match=r"implementation='ScheduledExecution' is not supported"):
        run(system(tmp_path, fmus, text))


@pytest.mark.parametrize("kind", ["structuralParameter", "constant", "local"])
def test_the_connector_kinds_ssp_2_adds_are_refused_by_name(tmp_path, fmus, kind):
    text = ssd(a_connectors=A_CONNECTORS.replace('kind="output"', f'kind="{kind}"'))
    with pytest.raises(ConfigurationError, match=kind):
        run(system(tmp_path, fmus, text))


def test_a_bound_structural_parameter_sizes_its_arrays(tmp_path, fmus):
    """B's N = 5 (an SSP 2.0 ssv:UInt64, set in configuration mode): z has 5 elements, z[i] = i t."""
    values = B_VALUES + '<ssv:Parameter name="N"><ssv:UInt64 value="5"/></ssv:Parameter>'
    frame = run(system(tmp_path, fmus, ssd(b_values=values))).result.to_pandas().reset_index()
    columns = [f"B.z[{i}]" for i in range(1, 6)]
    assert [c for c in frame.columns if c.startswith("B.z[")] == columns
    assert [c for c in frame.columns if c.startswith("A.z[")] == ["A.z[1]", "A.z[2]", "A.z[3]"]
    np.testing.assert_allclose(
        frame[columns].to_numpy(), np.outer(frame["time"], np.arange(1, 6)), rtol=0, atol=1e-12
    )


SSM = (
    '<?xml version="1.0" encoding="UTF-8"?>'
    '<ssm:ParameterMapping xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
    'version="{version}"><ssm:MappingEntry {entry}/></ssm:ParameterMapping>'
)


def test_parameter_mappings_are_validated_by_their_version(tmp_path):
    """An .ssm is checked against its version's schema."""
    from vtol_cosim.ssp.schema import xsd_errors

    files = {}
    entry = 'source="a" target="b"'
    for name, version, attributes in (
        ("ok2", "2.0", entry),
        ("ok1", "1.0", entry),
        ("bad", "2.0", 'source="a"'),
        ("v3", "3.0", entry),
    ):
        files[name] = tmp_path / f"{name}.ssm"
        files[name].write_text(SSM.format(version=version, entry=attributes))
    assert xsd_errors(files["ok2"]) == [] and xsd_errors(files["ok1"]) == []
    (missing,) = xsd_errors(files["bad"])
    assert missing.endswith("bad.ssm: line 1: ssm:MappingEntry: missing required attribute 'target'")
    (v3,) = xsd_errors(files["v3"])
    assert "version '3.0' is not supported (SSP 1.0 or 2.0)" in v3


SSM_NS = 'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"'


def test_an_ssp_2_parameter_mapping_maps_an_array_value_whole(tmp_path, fmus):
    """SSP 2.0 defines parameter mappings as SSP 1.0 does: B's binding gives `gain` (four values), its
    SSP 2.0 mapping applies it as K, element by element: B.y = K_B K_A u as with K given directly."""
    mapping = (
        f'<ssd:ParameterMapping><ssm:ParameterMapping {SSM_NS} version="2.0">'
        '<ssm:MappingEntry source="gain" target="K"/></ssm:ParameterMapping></ssd:ParameterMapping>'
    )
    text = ssd(b_values=B_VALUES.replace('name="K"', 'name="gain"')).replace(
        "</ssd:ParameterValues></ssd:ParameterBinding>",
        f"</ssd:ParameterValues>{mapping}</ssd:ParameterBinding>",
    )
    folder = system(tmp_path, fmus, text)
    assert main(["validate", str(folder)]) == 0
    frame = run(folder).result.to_pandas()
    np.testing.assert_array_equal(frame[["B.y[1]", "B.y[2]"]].to_numpy(), np.tile(K_B @ K_A @ U, (6, 1)))


def test_an_array_value_bound_at_the_system_level_reaches_its_component(tmp_path, fmus):
    """An SSP 2.0 array value bound to the root system by its hierarchical name (B.K) wins over B's
    own binding (SSP 1.0 §5.2.3: the system level takes precedence): B.y = K_A K_A u."""
    system_binding = (
        "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
        '<ssv:ParameterSet version="2.0" name="root"><ssv:Parameters>'
        '<ssv:Parameter name="B.K"><ssv:Float64 value="1 2 3 4"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    )
    text = ssd().replace(
        '<ssd:System name="s2"><ssd:Elements>', f'<ssd:System name="s2">{system_binding}<ssd:Elements>'
    )
    frame = run(system(tmp_path, fmus, text)).result.to_pandas()
    np.testing.assert_array_equal(frame[["B.y[1]", "B.y[2]"]].to_numpy(), np.tile(K_A @ K_A @ U, (6, 1)))
