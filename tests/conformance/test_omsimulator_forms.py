"""The forms OMSimulator's own testsuite systems write (github OpenModelica/OMSimulator,
testsuite/tests/resources: import_export_parameters1-3, acvs_compositeModel), read as SSP 1.0 says.

- `startElement=""` / `endElement=""`: OMSimulator's way of naming the system's own connector.
  §5.3.2: "If the attribute is not present, then the startConnector names a connector on this
  system"; no element can be named "" (a name is required), so "" names the system too.
- `unit=""` on an ssc:Real (or an ssv:Real): no unit. The attribute is optional and names a unit
  of the file's ssd:Units; "" names none, so nothing is converted.
- A parameter bound by name and also fed, through a connection, by a bound system parameter
  connector (§5.3.2.1 allows System parameter -> Element parameter): the connection carries the data,
  so its value wins whatever the bindings' order (OMSimulator's initialisation propagates parameter
  connections after setting the start values: the same answer).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from pythonfmu.builder import FmuBuilder

from .ssp10 import (
    bindings,
    component,
    connection,
    exit_codes,
    final,
    inline,
    parameters,
    routes,
    system,
    write,
)

X0 = '<ssd:Connector name="x0" kind="parameter"><ssc:Real unit="m"/></ssd:Connector>'
INTEGRATOR = component("I", "Integrator").replace("</ssd:Connectors>", X0 + "</ssd:Connectors>")
ROOT_K = (
    '<ssd:Connectors><ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector></ssd:Connectors>'
)
TO_X0 = '<ssd:Connection startElement="" startConnector="k" endElement="I" endConnector="x0"/>'


def wired(binding: str, elements: str = INTEGRATOR) -> str:
    """The root system with parameter connector k wired (startElement="") to I.x0, and `binding`."""
    return system("root", elements, TO_X0, before=ROOT_K + bindings(binding))


def test_an_empty_start_element_names_the_system(tmp_path, toy_fmu_dir):
    folder = write(tmp_path, wired(inline({"k": 2.0})), toy_fmu_dir)
    assert parameters(folder) == {"I.x0": 2.0}
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_an_empty_end_element_names_the_system(tmp_path, toy_fmu_dir):
    """I.x -> the root's output connector y, written endElement="" (before: "unknown component ''")."""
    root = system(
        "root",
        INTEGRATOR,
        '<ssd:Connection startElement="I" startConnector="x" endElement="" endConnector="y"/>',
        before='<ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>'
        "</ssd:Connectors>",
    )
    assert exit_codes(write(tmp_path, root, toy_fmu_dir), tmp_path / "out") == (0, 0)


@pytest.mark.parametrize("values", [{"k": 2.0, "I.x0": 7.0}, {"I.x0": 7.0, "k": 2.0}])
def test_the_connected_system_parameter_wins_over_a_value_by_name(tmp_path, toy_fmu_dir, values):
    """One parameter set gives I.x0 = 7 by name and k = 2, which the connection carries to I.x0:
    2, in either order (OMSimulator's import_export_parameters1 lists them so)."""
    assert parameters(write(tmp_path, wired(inline(values)), toy_fmu_dir)) == {"I.x0": 2.0}


def test_the_connected_system_parameter_wins_over_the_component_binding(tmp_path, toy_fmu_dir):
    own = INTEGRATOR.replace("</ssd:Component>", bindings(inline({"x0": 7.0})) + "</ssd:Component>")
    assert parameters(write(tmp_path, wired(inline({"k": 2.0}), own), toy_fmu_dir)) == {"I.x0": 2.0}


def test_an_empty_connector_unit_is_no_unit(tmp_path, toy_fmu_dir):
    """G.y's connector says unit="" (acvs_compositeModel writes so), I.u's m/s: no conversion (before:
    "unit '' (1) cannot convert to 'm/s'")."""
    gain = component(
        "G",
        "Gain",
        connectors='<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
        '<ssd:Connector name="y" kind="output"><ssc:Real unit=""/></ssd:Connector>',
    )
    root = system(
        "root",
        gain + INTEGRATOR,
        '<ssd:Connection startElement="G" startConnector="y" endElement="I" endConnector="u"/>',
    )
    folder = write(tmp_path, root, toy_fmu_dir)
    assert routes(folder) == {"G.y -> I.u": (1.0, 0.0)}
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_an_empty_value_unit_is_no_unit(tmp_path, toy_fmu_dir):
    """ssv:Real value="3" unit="" for I.x0 (in m): 3, as it is."""
    binding = inline({"I.x0": 3.0}).replace('value="3.0"/>', 'value="3.0" unit=""/>')
    assert parameters(write(tmp_path, system("root", INTEGRATOR, before=bindings(binding)), toy_fmu_dir)) == {
        "I.x0": 3.0
    }


def test_a_connection_into_an_fmu_parameter_is_refused_by_name(tmp_path, toy_fmu_dir, capsys):
    """§5.3.2.1 allows Element calculatedParameter -> Element parameter; the master does not settle
    parameters in the initialisation: refused, naming it, by validate and run alike."""
    root = system(
        "root",
        component("G", "Gain") + INTEGRATOR,
        '<ssd:Connection startElement="G" startConnector="y" endElement="I" endConnector="x0"/>',
    )
    assert exit_codes(write(tmp_path, root, toy_fmu_dir), tmp_path / "out") == (2, 2)
    refusal = "I.x0 is a parameter: a connection into an FMU's parameter is not supported"
    assert refusal in capsys.readouterr().out


@pytest.fixture(scope="module")
def calculated(tmp_path_factory) -> Path:
    """Calculated.fmu (toy_calculated.py): calculatedParameter c = 3 k, y = u."""
    dest = tmp_path_factory.mktemp("calculated")
    return Path(FmuBuilder.build_FMU(Path(__file__).parent / "toy_calculated.py", dest=dest))


def test_a_connection_from_a_calculated_parameter_carries_its_value(tmp_path, toy_fmu_dir, calculated):
    """§5.3.2.1: Element calculatedParameter -> Element input. C1.c = 3 x 5 (k bound to 5) -> C2.u:
    C2.y = 15, and C1.c is recorded as the outputs are."""
    connectors = (
        '<ssd:Connector name="c" kind="calculatedParameter"><ssc:Real/></ssd:Connector>'
        '<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>'
    )
    first = component("C1", "Gain", bindings(inline({"k": 5.0})), connectors)
    root = system("root", first + component("C2", "Gain", connectors=connectors), connection("C1.c", "C2.u"))
    folder = write(tmp_path, root.replace('source="Gain.fmu"', 'source="Calculated.fmu"'), toy_fmu_dir)
    shutil.copy(calculated, folder / "Calculated.fmu")
    assert final(folder, "C2.y") == 15.0
    assert final(folder, "C1.c") == 15.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_one_source_mapped_to_several_targets(tmp_path, toy_fmu_dir):
    """OMSimulator's setMappingSSM1 maps one parameter to three names; §7.1 forbids only "multiple
    parameters to the same name": each target takes the value."""
    mapping = (
        '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
        '<ssm:MappingEntry source="v" target="I.x0"/><ssm:MappingEntry source="v" target="G.k"/>'
        "</ssm:ParameterMapping></ssd:ParameterMapping>"
    )
    root = system(
        "root", component("G", "Gain") + INTEGRATOR, before=bindings(inline({"v": 4.0}, mapping=mapping))
    )
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"I.x0": 4.0, "G.k": 4.0}
