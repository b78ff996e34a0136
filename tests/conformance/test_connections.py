"""SSP 1.0 §5.3.2 (Connections) and §4.5.2.1 (LinearTransformation), and nested systems (§5.3),
case by case, with the values the standard's text gives."""

from __future__ import annotations

from pathlib import Path

import pytest
from pythonfmu.builder import FmuBuilder
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError, ValidationError
from vtol_cosim.master.execution import Execution, TimeGrid
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

from .ssp10 import (
    KM,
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

LINEAR = '<ssc:LinearTransformation factor="2" offset="1"/>'
KILOMETRES = component("K", "KilometreIntegrator", bindings(inline({"x0": 20000.0}))) + component(
    "A", "Adder"
)


@pytest.mark.parametrize("suppress, expected", [("", 40001.0), (' suppressUnitConversion="true"', 41.0)])
def test_the_linear_transformation_follows_the_unit_conversion(tmp_path, toy_fmu_dir, suppress, expected):
    """K.x is 20 km; A.u is in m. §4.5.2.1: "conversions based on different units are performed,
    unless prevented by suppressUnitConversion, prior to the application of the linear
    transformation": 2 * 20000 m + 1 = 40001 m; suppressed, "the linear transformation is performed
    instead of any unit conversions" (§5.3.2): 2 * 20 + 1 = 41."""
    root = system("root", KILOMETRES, connection("K.x", "A.u", LINEAR, suppress))
    folder = write(tmp_path, root, toy_fmu_dir, units=KM)
    assert final(folder, "A.y") == expected + 1.0  # the adder gives u + 1


def test_a_connection_written_from_its_input_end(tmp_path, toy_fmu_dir):
    """§5.3.2: "the terms start and end ... do not denote directionality of the data flow. That is
    determined by ... their kind attributes": A.u <- K.x written as start A.u, end K.x."""
    root = system("root", KILOMETRES, connection("A.u", "K.x", LINEAR))
    folder = write(tmp_path, root, toy_fmu_dir, units=KM)
    assert routes(folder) == {"K.x -> A.u": (2000.0, 1.0)}
    assert final(folder, "A.y") == 40002.0


def test_connectors_without_a_type_take_the_fmus(tmp_path, toy_fmu_dir):
    """§5.2.1: of the type elements "Exactly one ... CAN be present": without one, the FMU's type."""
    bare = '<ssd:Connector name="u" kind="input"/><ssd:Connector name="y" kind="output"/>'
    source = component("K", "KilometreIntegrator", bindings(inline({"x0": 3000.0})))
    root = system("root", source + component("A", "Adder", connectors=bare), connection("K.x", "A.u"))
    folder = write(tmp_path, root, toy_fmu_dir, units=KM)
    assert final(folder, "A.y") == 3001.0  # 3 km in m, plus one


INNER_CONNECTORS = (
    '<ssd:Connectors><ssd:Connector name="in" kind="input"><ssc:Real unit="km"/></ssd:Connector>'
    '<ssd:Connector name="out" kind="output"><ssc:Real unit="m"/></ssd:Connector></ssd:Connectors>'
)


def nested(inner_link: str = "") -> str:
    """K (20 km) at the root feeds system S's input `in` (in km), which feeds S.A's u; S's output
    `out` gives S.A's y to the root's adder B."""
    inner = system(
        "S",
        component("A", "Adder"),
        connection("in", "A.u", inner_link) + connection("A.y", "out"),
        before=INNER_CONNECTORS,
    )
    return system(
        "root",
        component("K", "KilometreIntegrator", bindings(inline({"x0": 20000.0})))
        + inner
        + component("B", "Adder"),
        connection("K.x", "S.in") + connection("S.out", "B.u"),
    )


def test_a_nested_system_is_flattened_by_hierarchical_names(tmp_path, toy_fmu_dir):
    """§5.2.3: "the hierarchical names of the variables of those elements are formed by prepending the
    element name and a dot": S's adder is S.A; its results are S.A.y."""
    folder = write(tmp_path, nested(), toy_fmu_dir, units=KM)
    assert routes(folder) == {"K.x -> S.A.u": (1000.0, 0.0), "S.A.y -> B.u": (1.0, 0.0)}
    assert final(folder, "S.A.y") == 20001.0
    assert final(folder, "B.y") == 20002.0


def test_a_transformation_inside_a_nested_system_is_in_its_connectors_units(tmp_path, toy_fmu_dir):
    """Inside S the value arrives in km (S.in's unit) and goes to A.u in m: 20 km -> 20000 m, then
    2 x + 1 (after the conversion, §4.5.2.1) = 40001 m."""
    folder = write(tmp_path, nested(LINEAR), toy_fmu_dir, units=KM)
    assert routes(folder)["K.x -> S.A.u"] == (2000.0, 1.0)
    assert final(folder, "S.A.y") == 40002.0


def test_a_binding_on_a_nested_system_reaches_its_components(tmp_path, toy_fmu_dir):
    inner = system("S", component("G", "Gain"), before=bindings(inline({"G.k": 2.0})))
    root = system("root", inner + component("I", "Integrator"), before=bindings(inline({"I.x0": 1.5})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"S.G.k": 2.0, "I.x0": 1.5}


def test_two_components_of_one_hierarchical_name_are_refused(tmp_path, toy_fmu_dir):
    """§5.2.3 allows punning of variable names; two FMU instances of one name would give one column
    for two FMUs, so the master refuses them by name."""
    root = system("root", system("S", component("G", "Gain")) + component("S.G", "Gain"))
    with pytest.raises(ConfigurationError, match="two components have this hierarchical name"):
        parameters(write(tmp_path, root, toy_fmu_dir))


def test_a_connection_to_a_system_connector_that_does_not_exist_is_refused(tmp_path, toy_fmu_dir):
    root = system("root", component("G", "Gain"), connection("G.y", "nowhere"))
    with pytest.raises(ConfigurationError, match="the system has no connector 'nowhere'"):
        parameters(write(tmp_path, root, toy_fmu_dir))


def test_an_unconnected_system_input_leaves_the_input_unconnected(tmp_path, toy_fmu_dir):
    inner = system("S", component("A", "Adder"), connection("in", "A.u"), before=INNER_CONNECTORS)
    folder = write(tmp_path, system("root", inner), toy_fmu_dir, units=KM)
    assert routes(folder) == {}
    assert final(folder, "S.A.y") == 0.0  # u is never set: the adder never updates y from 0


def test_a_type_mismatch_through_a_system_is_found(tmp_path, toy_fmu_dir):
    inner = system("S", component("A", "Adder"), connection("in", "A.u"), before=INNER_CONNECTORS)
    root = system("root", component("G", "Gain") + inner, connection("G.y", "S.in"))
    with pytest.raises(ValidationError, match="cannot convert"):
        parameters(write(tmp_path, root, toy_fmu_dir, units=KM))


def test_an_override_names_a_nested_component_by_its_hierarchical_name(tmp_path, toy_fmu_dir):
    inner = system("S", component("G", "Gain"), before=bindings(inline({"G.k": 2.0})))
    folder = write(tmp_path, system("root", inner), toy_fmu_dir)
    with open_system(folder) as read:
        plan = make_plan(read, (Override.parse("S.G.k=4"),))
    assert plan.components[0].name == "S.G" and dict(plan.components[0].parameters) == {"k": 4.0}
    assert plan.columns == ("S.G.y",)


def test_a_connection_to_a_nested_systems_undeclared_connector_is_refused(tmp_path, toy_fmu_dir):
    root = system(
        "root", component("G", "Gain") + system("S", component("A", "Adder")), connection("G.y", "S.in")
    )
    with pytest.raises(ConfigurationError, match="'S' has no connector 'in'"):
        parameters(write(tmp_path, root, toy_fmu_dir))


@pytest.fixture(scope="module")
def text_fmu(tmp_path_factory) -> Path:
    """Text.fmu (tests/conformance/toy_text.py): text_out = prefix + text_in, Strings."""
    dest = tmp_path_factory.mktemp("text") / "Text.fmu"
    return Path(FmuBuilder.build_FMU(Path(__file__).parent / "toy_text.py", dest=dest))


TEXT_CONNECTORS = (
    '<ssd:Connector name="text_in" kind="input"><ssc:String/></ssd:Connector>'
    '<ssd:Connector name="text_out" kind="output"><ssc:String/></ssd:Connector>'
)


def strings(values: dict[str, str]) -> str:
    """ssd:ParameterBindings with one inline set of String values."""
    parameters = "".join(
        f'<ssv:Parameter name="{n}"><ssv:String value="{v}"/></ssv:Parameter>' for n, v in values.items()
    )
    return bindings(
        '<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" name="s">'
        f"<ssv:Parameters>{parameters}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"
        "</ssd:ParameterBinding>"
    )


def text_chain(tmp_path: Path, fmu_dir: Path, text_fmu: Path) -> Path:
    """T1 (prefix "a", its own input "hi") feeds T2 (prefix "b"), which feeds T3 (prefix "c")."""
    texts = "".join(
        f'<ssd:Component name="{name}" source="Text.fmu"><ssd:Connectors>{TEXT_CONNECTORS}</ssd:Connectors>'
        f"{strings(values)}</ssd:Component>"
        for name, values in (
            ("T1", {"prefix": "a", "text_in": "hi"}),
            ("T2", {"prefix": "b"}),
            ("T3", {"prefix": "c"}),
        )
    )
    links = connection("T1.text_out", "T2.text_in") + connection("T2.text_out", "T3.text_in")
    folder = write(tmp_path, system("root", texts, links), fmu_dir)
    (folder / "Text.fmu").write_bytes(text_fmu.read_bytes())
    return folder


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_a_string_connection_carries_the_text(tmp_path, toy_fmu_dir, text_fmu, algorithm):
    """T1 gives "ahi" from the end of its initialisation on, T2 "bahi" from its first step on: after
    two steps T2 and T3 have them as inputs, whichever the algorithm."""
    folder = text_chain(tmp_path, toy_fmu_dir, text_fmu)
    with open_system(folder) as read:
        execution = Execution(make_plan(read), TimeGrid(0.0, 0.2, 0.1), algorithm, [MemorySink()])
        execution.run()
    assert list(execution.buffers.inputs["String"]) == ["ahi", "bahi"]
    assert list(execution.buffers.outputs["String"]) == ["ahi", "bahi"]  # the connected outputs only
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


def test_a_string_connection_in_two_processes_is_refused_by_name(tmp_path, toy_fmu_dir, text_fmu, capsys):
    folder = text_chain(tmp_path, toy_fmu_dir, text_fmu)
    code = main(["run", str(folder), "--out", str(tmp_path / "out"), "--processes", "2"])
    assert code == 2 and "String connections need the FMUs in one process" in capsys.readouterr().err


def test_a_string_connection_with_a_checkpoint_is_refused_by_name(tmp_path, toy_fmu_dir, text_fmu, capsys):
    """A checkpoint holds the numeric buffers only: resuming would lose the Strings, so it is refused."""
    folder = text_chain(tmp_path, toy_fmu_dir, text_fmu)
    argv = ["run", str(folder), "--out", str(tmp_path / "out"), "--checkpoint-at", "0.1"]
    code = main([*argv, "--checkpoint-out", str(tmp_path / "c.ckpt"), "--stop", "0.2", "--step", "0.1"])
    assert code == 2 and "a checkpoint holds no String signals" in capsys.readouterr().err
