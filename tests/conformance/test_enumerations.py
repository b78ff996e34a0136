"""SSP 1.0 enumerations: ssc:Enumeration connectors (§4.5.1.5, through the SSD's ssc:Enumerations,
§4.4.1) and ssv:Enumeration values (§6.2.5: "the actual numeric value this value is mapped to at
run time will depend on the item mapping of the enumeration type of the variables")."""

from __future__ import annotations

from pathlib import Path

import fmpy
import pytest
from corpus.cversions import DESCRIPTIONS, HERE
from corpus.toys import HAVE_GCC, build_c_fmu
from vtol_cosim.errors import ValidationError

from .ssp10 import bindings, component, connection, exit_codes, final, system, write

ITEMS = {"Off": 0, "Low": 1, "High": 2, "Top": 3}
SSD_ENUMERATIONS = (
    '<ssd:Enumerations><ssc:Enumeration name="Mode">'
    + "".join(f'<ssc:Item name="{n}" value="{v}"/>' for n, v in ITEMS.items())
    + "</ssc:Enumeration></ssd:Enumerations>"
)


def enumeration_description(name: str, items: dict[str, int]) -> str:
    """CToy2's description (j = i + 1) with i and j of an Enumeration type `Mode` numbered `items`."""
    text = DESCRIPTIONS[2].replace("CToy2", name)
    type_definitions = (
        '<TypeDefinitions><SimpleType name="Mode"><Enumeration>'
        + "".join(f'<Item name="{n}" value="{v}"/>' for n, v in items.items())
        + "</Enumeration></SimpleType></TypeDefinitions>\n  <ModelVariables>"
    )
    text = text.replace("<ModelVariables>", type_definitions, 1)
    for variable, typed in (
        ("i", '<Enumeration declaredType="Mode" start="0"/>'),
        ("j", '<Enumeration declaredType="Mode"/>'),
    ):
        head = f'<ScalarVariable name="{variable}" '
        start = text.index(head)
        end = text.index("</ScalarVariable>", start)
        body = text[start:end]
        text = text[:start] + body[: body.index(">") + 1] + typed + text[end:]
    return text


@pytest.fixture(scope="module")
def enumeration_fmus(tmp_path_factory) -> Path:
    """EToy.fmu (items as ITEMS) and Shifted.fmu (the same items numbered from 5)."""
    if not HAVE_GCC:
        pytest.skip("gcc is needed to build the C toy")
    folder = tmp_path_factory.mktemp("etoys")
    for name, items in (("EToy", ITEMS), ("Shifted", {n: v + 5 for n, v in ITEMS.items()})):
        build_c_fmu(
            HERE / "cversions.c",
            enumeration_description(name, items),
            folder / f"{name}.fmu",
            fmpy.platform,
            ("-DFMI_VERSION=2", "-fvisibility=hidden"),
        )
    return folder


def etoy(name: str, fmu: str = "EToy", inner: str = "", typed: str = '<ssc:Enumeration name="Mode"/>') -> str:
    return (
        f'<ssd:Component name="{name}" source="{fmu}.fmu"><ssd:Connectors>'
        f'<ssd:Connector name="i" kind="input">{typed}</ssd:Connector>'
        f'<ssd:Connector name="j" kind="output">{typed}</ssd:Connector>'
        f"</ssd:Connectors>{inner}</ssd:Component>"
    )


def enumeration_binding(value: str, variable: str = "i") -> str:
    return bindings(
        '<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="set">'
        "<ssv:Parameters>"
        f'<ssv:Parameter name="{variable}"><ssv:Enumeration value="{value}" name="Mode"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
    )


def folder_with(tmp_path: Path, fmu_dir: Path, etoys: Path, root: str) -> Path:
    folder = write(tmp_path, root.replace("</ssd:System>", "</ssd:System>" + SSD_ENUMERATIONS, 1), fmu_dir)
    for name in ("EToy", "Shifted"):
        (folder / f"{name}.fmu").write_bytes((etoys / f"{name}.fmu").read_bytes())
    return folder


def test_an_enumeration_value_is_the_fmus_number_of_the_item(tmp_path, toy_fmu_dir, enumeration_fmus):
    folder = folder_with(
        tmp_path, toy_fmu_dir, enumeration_fmus, system("root", etoy("E", inner=enumeration_binding("High")))
    )
    assert final(folder, "E.j") == ITEMS["High"] + 1  # j = i + 1 in the FMU's numbers


def test_an_enumeration_value_the_fmu_has_no_item_for_is_refused(tmp_path, toy_fmu_dir, enumeration_fmus):
    folder = folder_with(
        tmp_path, toy_fmu_dir, enumeration_fmus, system("root", etoy("E", inner=enumeration_binding("Max")))
    )
    with pytest.raises(ValidationError, match="'Max' is not an item of the FMU's enumeration"):
        final(folder, "E.j")
    assert exit_codes(folder, tmp_path / "out") == (2, 2)


def test_an_enumeration_value_for_a_real_is_refused(tmp_path, toy_fmu_dir, enumeration_fmus):
    folder = folder_with(
        tmp_path,
        toy_fmu_dir,
        enumeration_fmus,
        system("root", etoy("E", inner=enumeration_binding("High", "k"))),
    )
    with pytest.raises(ValidationError, match="ssv:Enumeration given for a Real variable"):
        final(folder, "E.j")


def test_an_enumeration_connection_carries_the_item(tmp_path, toy_fmu_dir, enumeration_fmus):
    root = system(
        "root", etoy("E1", inner=enumeration_binding("Low")) + etoy("E2"), connection("E1.j", "E2.i")
    )
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    assert final(folder, "E2.j") == ITEMS["Low"] + 2
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_an_enumeration_connection_between_differently_numbered_fmus_carries_the_item(
    tmp_path, toy_fmu_dir, enumeration_fmus
):
    """E1.j = 2 is High in EToy's numbers; Shifted numbers High 7: E2.i = 7, E2.j = 8."""
    root = system(
        "root",
        etoy("E1", inner=enumeration_binding("Low")) + etoy("E2", "Shifted"),
        connection("E1.j", "E2.i"),
    )
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    assert final(folder, "E2.j") == ITEMS["High"] + 5 + 1
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def enumeration_map(source: str, target: str) -> str:
    return (
        f'<ssc:EnumerationMappingTransformation><ssc:MapEntry source="{source}" target="{target}"/>'
        "</ssc:EnumerationMappingTransformation>"
    )


@pytest.mark.parametrize("fmu, expected", [("EToy", ITEMS["Low"] + 1), ("Shifted", ITEMS["Low"] + 5 + 1)])
def test_an_enumeration_mapping_on_a_connection_maps_the_item(
    tmp_path, toy_fmu_dir, enumeration_fmus, fmu, expected
):
    """§4.5.2.4: "a transformation of enumeration values based on a mapping table of their enumeration
    item names": E1.j is High, mapped to Low, which E2 receives by its own number."""
    root = system(
        "root",
        etoy("E1", inner=enumeration_binding("Low")) + etoy("E2", fmu),
        connection("E1.j", "E2.i", enumeration_map("High", "Low")),
    )
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    assert final(folder, "E2.j") == expected
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def integer_map(source: int, target: int) -> str:
    return (
        f'<ssc:IntegerMappingTransformation><ssc:MapEntry source="{source}" target="{target}"/>'
        "</ssc:IntegerMappingTransformation>"
    )


def test_an_integer_mapping_on_an_enumeration_connection_maps_the_numbers(
    tmp_path, toy_fmu_dir, enumeration_fmus
):
    """§4.5.2.3: "valid for connectors of Integer or Enumeration type": E1.j = 2 (High) mapped to 0
    (Off), both FMUs numbering the items alike: E2.i = 0, E2.j = 1."""
    root = system(
        "root",
        etoy("E1", inner=enumeration_binding("Low")) + etoy("E2"),
        connection("E1.j", "E2.i", integer_map(2, 0)),
    )
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    assert final(folder, "E2.j") == ITEMS["Off"] + 1
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


@pytest.mark.parametrize(
    "inner, refusal",
    [
        (enumeration_map("High", "Max"), "item 'Max' is not an item of EToy.fmu's enumeration 'Mode'"),
        (integer_map(2, 1), "ssc:IntegerMappingTransformation on an Enumeration connection between FMUs"),
        (integer_map(2, 9), "9 is not the number of an item of the enumeration"),
    ],
    ids=["to an item the FMU lacks", "Integer mapping, FMUs numbering apart", "Integer mapping to no item"],
)
def test_an_enumeration_mapping_that_does_not_fit_is_refused_by_name(
    tmp_path, toy_fmu_dir, enumeration_fmus, inner, refusal
):
    second = "Shifted" if "between FMUs" in refusal else "EToy"
    root = system("root", etoy("E1") + etoy("E2", second), connection("E1.j", "E2.i", inner))
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    with pytest.raises(ValidationError, match=refusal):
        final(folder, "E2.j")
    assert exit_codes(folder, tmp_path / "out") == (2, 2)


def test_an_enumeration_connector_of_an_undefined_enumeration_is_refused(
    tmp_path, toy_fmu_dir, enumeration_fmus
):
    root = system("root", etoy("E", typed='<ssc:Enumeration name="Gear"/>'))
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    with pytest.raises(
        ValidationError, match="ssc:Enumeration 'Gear' is not one of the SSD's ssd:Enumerations"
    ):
        final(folder, "E.j")


def test_an_integer_connector_on_an_enumeration_is_its_number(tmp_path, toy_fmu_dir, enumeration_fmus):
    """An ssc:Integer connector on an FMU Enumeration carries the item's number (as the master always
    did, and as SSP 2.0 maps FMI 3.0 enumerations)."""
    integer = "<ssc:Integer/>"
    root = system(
        "root",
        etoy("E1", inner=enumeration_binding("Low"), typed=integer) + etoy("E2", typed=integer),
        connection("E1.j", "E2.i"),
    )
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, root)
    assert final(folder, "E2.j") == ITEMS["Low"] + 2


def test_an_enumeration_connector_on_a_real_is_refused(tmp_path, toy_fmu_dir, enumeration_fmus):
    connector = '<ssd:Connector name="u" kind="input"><ssc:Enumeration name="Mode"/></ssd:Connector>'
    gain = component("G", "Gain", connectors=connector)
    folder = folder_with(tmp_path, toy_fmu_dir, enumeration_fmus, system("root", gain))
    with pytest.raises(ValidationError, match="type ssc:Enumeration but the FMU variable is Real"):
        final(folder, "G.y")
