"""SSP 1.0 §5.2.3 (ParameterBindings) and §7 (parameter mappings), case by case, with the values the
standard's text gives. Each test quotes the sentence it checks."""

from __future__ import annotations

from pathlib import Path

import pytest
from vtol_cosim.cli import main
from vtol_cosim.errors import ConfigurationError, ValidationError

from .ssp10 import (
    KM,
    bindings,
    component,
    connection,
    exit_codes,
    inline,
    parameters,
    ssv_file,
    system,
    with_entry,
    without_unit,
    write,
)

GI = component("G", "Gain") + component("I", "Integrator")


def test_a_root_system_binding_applies_by_hierarchical_name(tmp_path, toy_fmu_dir):
    """ "For systems parameter values are applied using the hierarchical names of parameters or other
    variables in the system": `G.k` on the root system is G's k, `I.x0` is I's x0."""
    root = system("root", GI, before=bindings(inline({"G.k": 3.0, "I.x0": 5.0})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"G.k": 3.0, "I.x0": 5.0}


def test_a_root_system_binding_from_an_ssv_file(tmp_path, toy_fmu_dir):
    root = system("root", GI, before=bindings('<ssd:ParameterBinding source="root.ssv"/>'))
    folder = write(tmp_path, root, toy_fmu_dir, files={"root.ssv": ssv_file({"G.k": 2.5})})
    assert parameters(folder) == {"G.k": 2.5}


def test_a_higher_level_wins_over_the_component(tmp_path, toy_fmu_dir):
    """ "bindings at a system level take precedence over bindings at a sub-system or component level"."""
    gain = component("G", "Gain", bindings(inline({"k": 1.0})))
    root = system("root", gain, before=bindings(inline({"G.k": 3.0})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"G.k": 3.0}


def test_a_later_binding_wins_at_the_same_level(tmp_path, toy_fmu_dir):
    """ "parameter values in ParameterBinding sources appearing at a succeeding position in the element
    order taking priority over prior sources at the same hierarchy level"."""
    root = system("root", GI, before=bindings(inline({"G.k": 3.0, "I.x0": 1.0}), inline({"G.k": 5.0})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"G.k": 5.0, "I.x0": 1.0}


def test_nested_levels_apply_outermost_last(tmp_path, toy_fmu_dir):
    """The example of §5.2.3: inside B, C's parameter is `C.P2`; in A it is `B.C.P2`. A's value wins
    over B's, B's over C's own."""
    inner = system(
        "B",
        component("C", "Gain", bindings(inline({"k": 1.0}))) + component("D", "Integrator"),
        before=bindings(inline({"C.k": 2.0, "D.x0": 4.0})),
    )
    root = system("A", inner, before=bindings(inline({"B.C.k": 7.0})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"B.C.k": 7.0, "B.D.x0": 4.0}


def test_the_prefix_is_prepended(tmp_path, toy_fmu_dir):
    """prefix: "the specified prefix is prepended to all names in the parameter source ... by supplying
    the name of the element plus a dot as a prefix on the binding": bare names applied to G."""
    root = system("root", GI, before=bindings(inline({"k": 4.0}, ' prefix="G."')))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"G.k": 4.0}


def test_a_prefixed_name_no_variable_has_is_ignored_with_a_warning(tmp_path, toy_fmu_dir, capsys):
    """On a component, prefix `G.` makes `k` into `G.k`, which G has not: "Otherwise that parameter
    value is ignored" (and the warning says so)."""
    gain = component("G", "Gain", bindings(inline({"k": 4.0}, ' prefix="G."')))
    folder = write(tmp_path, system("root", gain), toy_fmu_dir)
    assert parameters(folder) == {}
    assert main(["validate", str(folder)]) == 0
    assert "G has no such variable 'G.k': the value is ignored (warning)" in capsys.readouterr().out


def test_a_system_value_reaching_no_component_is_ignored_with_a_warning(tmp_path, toy_fmu_dir, capsys):
    root = system("root", GI, before=bindings(inline({"H.k": 4.0})))
    folder = write(tmp_path, root, toy_fmu_dir)
    assert parameters(folder) == {}
    assert main(["validate", str(folder)]) == 0
    assert "'H.k' (line 1): reaches no component: the value is ignored (warning)" in capsys.readouterr().out


def test_a_mapping_applies_only_the_mapped_values_under_their_new_names(tmp_path, toy_fmu_dir):
    """§5.2.3: "only the mapped parameter values are applied, using their mapped-to names"; §4.5.2.1:
    target = factor * source + offset."""
    mapping = (
        '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
        '<ssm:MappingEntry source="gain" target="G.k"><ssc:LinearTransformation factor="2" offset="1"/>'
        "</ssm:MappingEntry></ssm:ParameterMapping></ssd:ParameterMapping>"
    )
    root = system("root", GI, before=bindings(inline({"gain": 3.0, "I.x0": 9.0}, mapping=mapping)))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"G.k": 7.0}


@pytest.mark.parametrize("suppress, expected", [("false", 2 * 2000.0 + 1), ("true", 2 * 2.0 + 1)])
def test_a_mapping_transforms_after_the_unit_conversion(tmp_path, toy_fmu_dir, suppress, expected):
    """§7.1.1: "the specified transformation will be done after any unit conversions have been
    performed on the value" (2 km is 2000 m, then 2 x + 1), unless suppressUnitConversion."""
    ssm = (
        '<?xml version="1.0" encoding="UTF-8"?><ssm:ParameterMapping '
        'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
        'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0">'
        f'<ssm:MappingEntry source="start" target="I.x0" suppressUnitConversion="{suppress}">'
        '<ssc:LinearTransformation factor="2" offset="1"/></ssm:MappingEntry></ssm:ParameterMapping>'
    )
    binding = (
        '<ssd:ParameterBinding source="values.ssv"><ssd:ParameterMapping source="map.ssm"/>'
        "</ssd:ParameterBinding>"
    )
    files = {"values.ssv": ssv_file({"start": 2.0}, units=KM, unit="km"), "map.ssm": ssm}
    folder = write(tmp_path, system("root", GI, before=bindings(binding)), toy_fmu_dir, files=files)
    assert parameters(folder) == {"I.x0": expected}
    assert exit_codes(folder, tmp_path / "out") == (0, 0)  # map.ssm valid against the SSM schema


def test_a_mapping_on_a_component_names_its_variables(tmp_path, toy_fmu_dir):
    mapping = (
        '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
        '<ssm:MappingEntry source="initial" target="x0"/></ssm:ParameterMapping></ssd:ParameterMapping>'
    )
    integrator = component("I", "Integrator", bindings(inline({"initial": 6.0}, mapping=mapping)))
    assert parameters(write(tmp_path, system("root", integrator), toy_fmu_dir)) == {"I.x0": 6.0}


def test_two_entries_mapped_to_one_name_are_refused(tmp_path, toy_fmu_dir):
    """§7.1: "Implementations MUST NOT map multiple parameters to the same name"."""
    mapping = (
        '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
        '<ssm:MappingEntry source="a" target="G.k"/><ssm:MappingEntry source="b" target="G.k"/>'
        "</ssm:ParameterMapping></ssd:ParameterMapping>"
    )
    root = system("root", GI, before=bindings(inline({"a": 1.0, "b": 2.0}, mapping=mapping)))
    with pytest.raises(ConfigurationError, match="MUST NOT map multiple parameters to the same name"):
        parameters(write(tmp_path, root, toy_fmu_dir))


def test_a_binding_of_another_type_is_refused_by_name(tmp_path, toy_fmu_dir):
    """type: "defaults to application/x-ssp-parameter-set ... No further types are currently defined"."""
    root = system("root", GI, before=bindings(inline({"G.k": 1.0}, ' type="application/x-cdf"')))
    with pytest.raises(
        ConfigurationError, match="parameter binding type 'application/x-cdf' is not supported"
    ):
        parameters(write(tmp_path, root, toy_fmu_dir))


def test_source_base_component_reads_the_set_inside_the_fmu(tmp_path, toy_fmu_dir):
    """sourceBase="component": "the URI is resolved against the (resolved) URI of the component source
    ... This allows the specification of parameter sources that reside inside the component"."""
    binding = bindings('<ssd:ParameterBinding source="resources/gain.ssv" sourceBase="component"/>')
    folder = write(tmp_path, system("root", component("G", "Gain", binding)), toy_fmu_dir)
    with_entry(folder / "Gain.fmu", "resources/gain.ssv", ssv_file({"k": 9.0}))
    (folder / "resources").mkdir()
    (folder / "resources" / "gain.ssv").write_text(ssv_file({"k": -9.0}))  # beside the SSD: not this one
    assert parameters(folder) == {"G.k": 9.0}


@pytest.mark.parametrize(
    "unit, units, accepted",
    [("km", KM, False), ("1", '<ssc:Unit name="1"><ssc:BaseUnit/></ssc:Unit>', True)],
)
def test_a_value_with_a_unit_for_a_variable_without_one(tmp_path, toy_fmu_dir, unit, units, accepted):
    """A value in km cannot be given to a variable without a unit (it has no meaning there): refused.
    A value in a plain-number unit (no SI exponents, factor 1, offset 0) is the number itself."""
    gain = component("G", "Gain", bindings(inline({"k": 2.0}, units=units, unit=unit)))
    folder = write(tmp_path, system("root", gain), toy_fmu_dir)
    without_unit(folder / "Gain.fmu", "1/s")
    if accepted:
        assert parameters(folder) == {"G.k": 2.0}
    else:
        with pytest.raises(ValidationError, match="value in 'km' for a variable without a unit"):
            parameters(folder)


def connector_system(kind: str = "parameter", unit: str = "", link: str = "", own: str = "") -> str:
    """System S with connector `k` (of `kind`, in `unit`) wired to its integrator's x0 (or from its
    output x, for an output connector); `own`: S's own bindings."""
    typed = f'<ssc:Real unit="{unit}"/>' if unit else "<ssc:Real/>"
    wire = connection("I.x", "k") if kind == "output" else connection("k", "I.x0", link)
    extra = '<ssd:Connector name="x0" kind="parameter"><ssc:Real unit="m"/></ssd:Connector>'
    integrator = component("I", "Integrator", connectors=None).replace(
        "</ssd:Connectors>", extra + "</ssd:Connectors>"
    )
    before = (
        f'<ssd:Connectors><ssd:Connector name="k" kind="{kind}">{typed}</ssd:Connector></ssd:Connectors>{own}'
    )
    return system("S", integrator, wire, before=before)


def test_a_value_for_a_system_connector_goes_where_it_is_connected(tmp_path, toy_fmu_dir):
    """§5.2.3: "All kinds of system connectors can be parameterized. In case the system level connectors
    are connected to FMU components, the parameterization MUST be compatible with the variable in the
    connected FMU": S.k feeds S.I.x0."""
    root = system("root", connector_system(), before=bindings(inline({"S.k": 2.0})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"S.I.x0": 2.0}


def test_a_value_for_a_system_connector_is_converted_on_its_way(tmp_path, toy_fmu_dir):
    """3 km for S.k (in km) -> I.x0 in m through a connection with factor 2: 3000 m, then x 2."""
    inner = connector_system(unit="km", link='<ssc:LinearTransformation factor="2"/>')
    root = system("root", inner, before=bindings(inline({"S.k": 3.0}, units=KM, unit="km")))
    assert parameters(write(tmp_path, root, toy_fmu_dir, units=KM)) == {"S.I.x0": 6000.0}


def test_the_outer_value_for_a_system_connector_wins(tmp_path, toy_fmu_dir):
    inner = connector_system(own=bindings(inline({"k": 5.0})))
    root = system("root", inner, before=bindings(inline({"S.k": 2.0})))
    assert parameters(write(tmp_path, root, toy_fmu_dir)) == {"S.I.x0": 2.0}
    assert parameters(write(tmp_path / "inner", system("root", inner), toy_fmu_dir)) == {"S.I.x0": 5.0}


def test_a_value_for_a_system_output_connector_is_refused_by_name(tmp_path, toy_fmu_dir):
    root = system("root", connector_system("output"), before=bindings(inline({"S.k": 2.0})))
    with pytest.raises(ValidationError, match="names a system's output connector"):
        parameters(write(tmp_path, root, toy_fmu_dir))


def test_a_value_for_an_unconnected_system_connector_is_ignored_with_a_warning(tmp_path, toy_fmu_dir, capsys):
    inner = system(
        "S",
        component("G", "Gain"),
        before='<ssd:Connectors><ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector>'
        "</ssd:Connectors>",
    )
    folder = write(tmp_path, system("root", inner, before=bindings(inline({"S.k": 2.0}))), toy_fmu_dir)
    assert parameters(folder) == {}
    assert main(["validate", str(folder)]) == 0
    assert "the system connector feeds no FMU: the value is ignored (warning)" in capsys.readouterr().out


def test_validate_checks_only_the_bound_ssv_files_as_run_does(tmp_path, toy_fmu_dir):
    root = system("root", GI, before=bindings('<ssd:ParameterBinding source="root.ssv"/>'))
    files = {"root.ssv": ssv_file({"G.k": 2.5}), "old/unused.ssv": "<ssv:ParameterSet/>"}
    folder = write(tmp_path, root, toy_fmu_dir, files=files)
    assert main(["validate", str(folder)]) == 0
    assert main(["run", str(folder), "--out", str(tmp_path / "out")]) == 0


def test_a_bound_ssv_file_breaking_the_schema_fails_validate_and_run(tmp_path, toy_fmu_dir):
    root = system("root", GI, before=bindings('<ssd:ParameterBinding source="root.ssv"/>'))
    bad = ssv_file({"G.k": 2.5}).replace('version="1.0"', 'version="7.0"')
    folder = write(tmp_path, root, toy_fmu_dir, files={"root.ssv": bad})
    assert main(["validate", str(folder)]) == 2
    assert main(["run", str(folder), "--out", str(tmp_path / "out")]) == 2


def write_for(tmp_path: Path, root: str, fmu_dir: Path) -> Path:  # used by the agreement test
    return write(tmp_path, root, fmu_dir)


def test_a_mapping_entry_with_an_empty_source_maps_nothing(tmp_path, toy_fmu_dir, capsys):
    """OMSimulator writes entries with source="" (the XSD's xs:string allows it): no parameter of the
    set has that name, so the entry maps nothing, with a warning; two such entries may share a target."""
    mapping = (
        '<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
        '<ssm:MappingEntry source="" target="G.k"/><ssm:MappingEntry source="" target="G.k"/>'
        '<ssm:MappingEntry source="a" target="I.x0"/></ssm:ParameterMapping></ssd:ParameterMapping>'
    )
    root = system("root", GI, before=bindings(inline({"a": 2.0}, mapping=mapping)))
    folder = write(tmp_path, root, toy_fmu_dir)
    assert parameters(folder) == {"I.x0": 2.0}
    assert main(["validate", str(folder)]) == 0
    assert (
        "source '' is not in the parameter set: the entry maps nothing (warning)" in capsys.readouterr().out
    )


def test_a_binding_with_a_source_and_inline_values_is_refused_by_name(tmp_path, toy_fmu_dir):
    """§5.2.3: "If the source attribute is missing, the parameter set MUST be provided inline as
    contents of a ParameterValues element, which MUST NOT be present otherwise": which one would
    apply is not said, so neither is guessed."""
    binding = inline({"I.x0": 3.0}).replace("<ssd:ParameterBinding>", '<ssd:ParameterBinding source="a.ssv">')
    root = system("root", component("I", "Integrator"), before=bindings(binding))
    folder = write(tmp_path, root, toy_fmu_dir, files={"a.ssv": ssv_file({"I.x0": 4.0})})
    with pytest.raises(ConfigurationError, match="both a source and inline ssd:ParameterValues"):
        parameters(folder)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)
