"""`validate` and `run` agree on every SSP 1.0 construct: both exit 0 where it is honoured, both exit
2 (bad input) where it is refused. One case per row of docs/interop.md's SSP 1.0 table (those the
other conformance tests do not already run through both commands)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from .ssp10 import KM, NS, bindings, component, connection, exit_codes, inline, ssv_file, system, write

LINEAR = '<ssc:LinearTransformation factor="2" offset="1"/>'
GI = component("G", "Gain") + component("I", "Integrator")
SUB = (
    '<ssd:Connectors><ssd:Connector name="in" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
    "</ssd:Connectors>"
)


def _case(root: str, units: str = "", files: dict[str, str] | None = None) -> Callable[[Path, Path], Path]:
    return lambda folder, fmu_dir: write(folder, root, fmu_dir, units=units, files=files)


OUT = (
    '<ssd:Connectors><ssd:Connector name="out" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>'
    "</ssd:Connectors>"
)
HONOURED = {
    "a value for a system's input connector": _case(
        system(
            "root",
            system("S", component("G", "Gain"), connection("in", "G.u"), before=SUB),
            before=bindings(inline({"S.in": 2.0})),
        )
    ),
    "root-system binding": _case(system("root", GI, before=bindings(inline({"G.k": 2.0})))),
    "binding with prefix": _case(system("root", GI, before=bindings(inline({"k": 2.0}, ' prefix="G."')))),
    "binding from an .ssv": _case(
        system("root", GI, before=bindings('<ssd:ParameterBinding source="a.ssv"/>')),
        files={"a.ssv": ssv_file({"I.x0": 1.0})},
    ),
    "inline parameter mapping": _case(
        system(
            "root",
            GI,
            before=bindings(
                inline(
                    {"a": 2.0},
                    mapping='<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
                    '<ssm:MappingEntry source="a" target="G.k"/></ssm:ParameterMapping>'
                    "</ssd:ParameterMapping>",
                )
            ),
        )
    ),
    "linear transformation with units": _case(
        system(
            "root",
            component("K", "KilometreIntegrator") + component("A", "Adder"),
            connection("K.x", "A.u", LINEAR),
        ),
        units=KM,
    ),
    "connection written from its input end": _case(system("root", GI, connection("G.u", "I.x"))),
    "nested system": _case(
        system(
            "root",
            component("I", "Integrator")
            + system("S", component("G", "Gain"), connection("in", "G.u"), before=SUB),
            connection("I.x", "S.in"),
        )
    ),
    "component implementation CoSimulation": _case(
        system(
            "root",
            component("G", "Gain").replace(
                'source="Gain.fmu"', 'source="Gain.fmu" implementation="CoSimulation"'
            ),
        )
    ),
    "connector without a type": _case(
        system(
            "root",
            component("I", "Integrator")
            + component("G", "Gain", connectors='<ssd:Connector name="u" kind="input"/>'),
            connection("I.x", "G.u"),
        )
    ),
}
X0 = '<ssd:Connector name="x0" kind="parameter"><ssc:Real unit="m"/></ssd:Connector>'
ROOT_K = (
    '<ssd:Connectors><ssd:Connector name="k" kind="parameter"><ssc:Real/></ssd:Connector></ssd:Connectors>'
)
INNER_SSD = (
    f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} version="1.0" name="inner">'
    + system("Inner", component("G", "Gain"), connection("in", "G.u"), before=SUB)
    + "</ssd:SystemStructureDescription>"
)
HONOURED |= {
    'startElement="" for the system\'s own connector': _case(
        system(
            "root",
            component("I", "Integrator").replace("</ssd:Connectors>", X0 + "</ssd:Connectors>"),
            '<ssd:Connection startElement="" startConnector="k" endElement="I" endConnector="x0"/>',
            before=ROOT_K + bindings(inline({"k": 2.0, "I.x0": 7.0})),
        )
    ),
    'unit=""': _case(
        system("root", GI, connection("I.x", "G.u")).replace('<ssc:Real unit="m"/>', '<ssc:Real unit=""/>')
    ),
    "component that is another SSD": _case(
        system(
            "root",
            component("I", "Integrator")
            + '<ssd:Component name="C" source="inner.ssd" type="application/x-ssp-definition">'
            + f"{SUB}</ssd:Component>",
            connection("I.x", "C.in"),
        ),
        files={"inner.ssd": INNER_SSD},
    ),
}
REFUSED = {
    "binding with a source and inline values": _case(
        system(
            "root",
            GI,
            before=bindings(
                inline({"G.k": 2.0}).replace(
                    "<ssd:ParameterBinding>", '<ssd:ParameterBinding source="a.ssv">'
                )
            ),
        ),
        files={"a.ssv": ssv_file({"G.k": 1.0})},
    ),
    "connection into an FMU's parameter": _case(
        system(
            "root",
            component("G", "Gain")
            + component("I", "Integrator").replace("</ssd:Connectors>", X0 + "</ssd:Connectors>"),
            connection("G.y", "I.x0"),
        )
    ),
    "binding of another type": _case(
        system("root", GI, before=bindings(inline({"G.k": 2.0}, ' type="application/x-cdf"')))
    ),
    "two parameters mapped to one name": _case(
        system(
            "root",
            GI,
            before=bindings(
                inline(
                    {"a": 2.0, "b": 1.0},
                    mapping='<ssd:ParameterMapping><ssm:ParameterMapping version="1.0">'
                    '<ssm:MappingEntry source="a" target="G.k"/><ssm:MappingEntry source="b" target="G.k"/>'
                    "</ssm:ParameterMapping></ssd:ParameterMapping>",
                )
            ),
        )
    ),
    "a value for a system's output connector": _case(
        system(
            "root",
            system("S", component("G", "Gain"), connection("G.y", "out"), before=OUT),
            before=bindings(inline({"S.out": 2.0})),
        )
    ),
    "Boolean mapping transformation on a Real connection": _case(
        system(
            "root",
            GI,
            connection(
                "I.x",
                "G.u",
                '<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
                "</ssc:BooleanMappingTransformation>",
            ),
        )
    ),
    "component implementation ModelExchange, the FMU co-simulation only": _case(
        system(
            "root",
            component("G", "Gain").replace(
                'source="Gain.fmu"', 'source="Gain.fmu" implementation="ModelExchange"'
            ),
        )
    ),
    "component of another type": _case(
        system(
            "root",
            '<ssd:Component name="C" source="other.cdf" type="application/x-cdf"/>',
        )
    ),
    "linear transformation on a unit mismatch": _case(
        system("root", GI, connection("G.y", "I.u", LINEAR) + connection("I.x", "G.u")).replace(
            '<ssc:Real unit="m/s"/></ssd:Connector><ssd:Connector name="x"',
            '<ssc:Real unit="kg"/></ssd:Connector><ssd:Connector name="x"',
        ),
        units='<ssc:Unit name="kg"><ssc:BaseUnit kg="1"/></ssc:Unit>',
    ),
}


@pytest.mark.parametrize("name", sorted(HONOURED))
def test_validate_and_run_both_accept(name, tmp_path, toy_fmu_dir):
    folder = HONOURED[name](tmp_path / "system", toy_fmu_dir)
    assert exit_codes(folder, tmp_path / "out") == (0, 0)


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_validate_and_run_both_refuse(name, tmp_path, toy_fmu_dir, capsys):
    folder = REFUSED[name](tmp_path / "system", toy_fmu_dir)
    assert exit_codes(folder, tmp_path / "out") == (2, 2)
    assert "Traceback" not in capsys.readouterr().err
