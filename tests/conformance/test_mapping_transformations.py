"""SSP 1.0 §4.5.2.2-3: Boolean and Integer mapping transformations on connections ("values not mapped by
a mapping entry are kept unchanged"), with the values the text gives; each case through `validate`
and `run` alike. CToy2 (tests/corpus/cversions.c) has j = i + 1 (Integer) and c = not b (Boolean):
C1 -> C2 shows what the mapping did to the value C2 received."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import fmpy
import pytest
from corpus.cversions import DESCRIPTIONS, HERE
from corpus.toys import HAVE_GCC, build_c_fmu
from vtol_cosim.cli import main
from vtol_cosim.errors import ValidationError

from .ssp10 import bindings, component, connection, exit_codes, final, system, write

CONNECTORS = (
    '<ssd:Connector name="i" kind="input"><ssc:Integer/></ssd:Connector>'
    '<ssd:Connector name="j" kind="output"><ssc:Integer/></ssd:Connector>'
    '<ssd:Connector name="b" kind="input"><ssc:Boolean/></ssd:Connector>'
    '<ssd:Connector name="c" kind="output"><ssc:Boolean/></ssd:Connector>'
    '<ssd:Connector name="x" kind="output"><ssc:Real/></ssd:Connector>'
    '<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>'
)


@pytest.fixture(scope="module")
def ctoy(tmp_path_factory) -> Path:
    if not HAVE_GCC:
        pytest.skip("gcc is needed to build the C toy")
    folder = tmp_path_factory.mktemp("ctoy")
    return build_c_fmu(
        HERE / "cversions.c",
        DESCRIPTIONS[2],
        folder / "CToy2.fmu",
        fmpy.platform,
        ("-DFMI_VERSION=2", "-fvisibility=hidden"),
    )


I_IS_1 = bindings(
    '<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="set"><ssv:Parameters>'
    '<ssv:Parameter name="i"><ssv:Integer value="1"/></ssv:Parameter>'
    "</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>"
)


def with_ctoy(tmp_path: Path, toy_fmu_dir: Path, ctoy: Path, root: str) -> Path:
    """The system `root` of components written as Gain's, each a CToy2 instead."""
    folder = write(tmp_path, root.replace('source="Gain.fmu"', 'source="CToy2.fmu"'), toy_fmu_dir)
    (folder / "CToy2.fmu").write_bytes(ctoy.read_bytes())
    return folder


def chain(tmp_path: Path, toy_fmu_dir: Path, ctoy: Path, wiring: str) -> Path:
    """C1 (i = 1, so j = 2; b = false, so c = true) wired to C2 by `wiring`."""
    first = component("C1", "Gain", I_IS_1, CONNECTORS)
    return with_ctoy(
        tmp_path,
        toy_fmu_dir,
        ctoy,
        system("root", first + component("C2", "Gain", connectors=CONNECTORS), wiring),
    )


def integer_map(*pairs: tuple[int, int]) -> str:
    entries = "".join(f'<ssc:MapEntry source="{s}" target="{t}"/>' for s, t in pairs)
    return f"<ssc:IntegerMappingTransformation>{entries}</ssc:IntegerMappingTransformation>"


BOOLEAN_MAP = (
    '<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
    "</ssc:BooleanMappingTransformation>"
)


@pytest.mark.parametrize(
    "pairs, expected",
    [(((2, 10),), 11.0), (((5, 9),), 3.0), (((2, 4), (4, 2)), 5.0)],
    ids=["mapped", "not in the table: kept", "a swap"],
)
def test_an_integer_mapping_on_a_connection(tmp_path, toy_fmu_dir, ctoy, pairs, expected):
    """C1.j = 2 goes through the table: C2.i = its target (or 2), C2.j = that + 1."""
    folder = chain(tmp_path, toy_fmu_dir, ctoy, connection("C1.j", "C2.i", integer_map(*pairs)))
    assert final(folder, "C2.j") == expected
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


@pytest.mark.parametrize("inner, expected", [(BOOLEAN_MAP, 1.0), ("", 0.0)], ids=["mapped", "plain"])
def test_a_boolean_mapping_on_a_connection(tmp_path, toy_fmu_dir, ctoy, inner, expected):
    """C1.c = true, mapped to false: C2.b = false, so C2.c = true (without the mapping: false)."""
    folder = chain(tmp_path, toy_fmu_dir, ctoy, connection("C1.c", "C2.b", inner))
    assert final(folder, "C2.c") == expected
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_mappings_on_the_way_through_a_nested_system_apply_in_turn(tmp_path, toy_fmu_dir, ctoy):
    """C1.j = 1 (C1.i = 0) -> S.in through {1: 10} -> C2.i through {10: 20}: C2.j = 21."""
    sub_connectors = (
        '<ssd:Connectors><ssd:Connector name="in" kind="input"><ssc:Integer/></ssd:Connector>'
        "</ssd:Connectors>"
    )
    inner = system(
        "S",
        component("C2", "Gain", connectors=CONNECTORS),
        connection("in", "C2.i", integer_map((10, 20))),
        before=sub_connectors,
    )
    first = component("C1", "Gain", connectors=CONNECTORS)
    root = system("root", first + inner, connection("C1.j", "S.in", integer_map((1, 10))))
    folder = with_ctoy(tmp_path, toy_fmu_dir, ctoy, root)
    assert final(folder, "S.C2.j") == 21.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


@pytest.mark.parametrize(
    "wiring, refusal",
    [
        (
            connection("C1.j", "C2.i", BOOLEAN_MAP),
            "ssc:BooleanMappingTransformation on an Integer connection",
        ),
        (
            connection("C1.c", "C2.b", integer_map((1, 0))),
            "ssc:IntegerMappingTransformation on a Boolean connection",
        ),
        (
            connection("C1.x", "C2.u", integer_map((1, 0))),
            "ssc:IntegerMappingTransformation on a Real connection",
        ),
        (
            connection("C1.j", "C2.i", '<ssc:LinearTransformation factor="2"/>'),
            "ssc:LinearTransformation on an Integer connection (Real only)",
        ),
    ],
    ids=["Boolean on Integer", "Integer on Boolean", "Integer on Real", "linear on Integer"],
)
def test_a_transformation_of_another_type_is_refused_by_name(
    tmp_path, toy_fmu_dir, ctoy, wiring, refusal, capsys
):
    folder = chain(tmp_path, toy_fmu_dir, ctoy, wiring)
    with pytest.raises(ValidationError, match=re.escape(refusal)):
        final(folder, "C2.j")
    assert exit_codes(folder, tmp_path / "out") == (2, 2)
    assert refusal in capsys.readouterr().out


@pytest.mark.parametrize(
    "options",
    [(), ("--algorithm", "gauss-seidel"), ("--processes", "2")],
    ids=["jacobi", "gauss-seidel", "two"],
)
def test_run_maps_with_every_algorithm(tmp_path, toy_fmu_dir, ctoy, options):
    """`run` as the user calls it: C2.j = 11 in results.csv, one process or two (the table goes with
    the plan to the worker)."""
    folder = chain(tmp_path, toy_fmu_dir, ctoy, connection("C1.j", "C2.i", integer_map((2, 10))))
    assert main(["run", str(folder), "--out", str(tmp_path / "out"), "--stop", "0.2", *options]) == 0
    with open(tmp_path / "out" / "results.csv", newline="") as file:
        last = list(csv.DictReader(file))[-1]
    assert float(last["C2.j"]) == 11.0


def test_a_value_bound_to_a_system_connector_is_mapped_on_its_way(tmp_path, toy_fmu_dir, ctoy):
    """The root's Integer connector n, bound to 3, feeds C1.i through {3: 7}: C1.j = 8."""
    connectors = (
        '<ssd:Connectors><ssd:Connector name="n" kind="input"><ssc:Integer/></ssd:Connector></ssd:Connectors>'
    )
    binding = I_IS_1.replace('name="i"><ssv:Integer value="1"', 'name="n"><ssv:Integer value="3"')
    root = system(
        "root",
        component("C1", "Gain", connectors=CONNECTORS),
        connection("n", "C1.i", integer_map((3, 7))),
        before=connectors + binding,
    )
    folder = with_ctoy(tmp_path, toy_fmu_dir, ctoy, root)
    assert final(folder, "C1.j") == 8.0
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_a_linear_transformation_inside_a_nested_integer_way_is_refused_by_name(tmp_path, toy_fmu_dir, ctoy):
    """C1.j -> S.in, then S.in -> C2.i with factor 2: Real only (§4.5.2.1), wherever on the way."""
    sub_connectors = (
        '<ssd:Connectors><ssd:Connector name="in" kind="input"><ssc:Integer/></ssd:Connector>'
        "</ssd:Connectors>"
    )
    linear = '<ssc:LinearTransformation factor="2"/>'
    inner = system(
        "S",
        component("C2", "Gain", connectors=CONNECTORS),
        connection("in", "C2.i", linear),
        before=sub_connectors,
    )
    root = system("root", component("C1", "Gain", connectors=CONNECTORS) + inner, connection("C1.j", "S.in"))
    folder = with_ctoy(tmp_path, toy_fmu_dir, ctoy, root)
    with pytest.raises(ValidationError, match=re.escape("ssc:LinearTransformation on an Integer connection")):
        final(folder, "S.C2.j")
    assert exit_codes(folder, tmp_path / "out") == (2, 2)
