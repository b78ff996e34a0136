"""The SSP subset libcosim's parser reads (docs/interop.md lists the rules; each has a case here).

Every case changes one detail of the toy chain's SSD (tests/interop_fmus/toy_ssp.py) and states what
libcosim does with it: runs it as written, refuses it with a message, or - the dangerous kind -
runs it while silently ignoring the detail. The last value of Integrator.x after 5 steps of 10 ms
tells which parameters and couplings were applied.
"""

from __future__ import annotations

import math

import pytest
import xmlschema
from interop_fmus import toy_ssp
from interop_fmus.fixtures import run_python
from vtol_cosim.interop import LibcosimError, run_with_libcosim
from vtol_cosim.interop.ssp_subset import libcosim_problems, ssv_problems
from vtol_cosim.paths import SCENARIO_DIR, SCHEMA_DIR, SYSTEM_SSD

S = toy_ssp.SSD
NS_OSP = ' xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"'
INTEGRATOR_U = '<ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>'
INTEGRATOR_BINDING = '<ssd:ParameterBinding source="resources/integrator.ssv"/>'
TEN = {"resources/integrator2.ssv": toy_ssp.ssv("integrator2", x0=10.0)}


def final_integrator_x(
    x0_integrator: float = toy_ssp.X0_INT,
    factor: float = toy_ssp.FACTOR,
    offset: float = toy_ssp.OFFSET,
    steps: int = 5,
    h: float = 0.01,
) -> float:
    """Integrator.x after `steps` Jacobi steps of the chain, for a given x0 and transformation."""
    gain_y = [toy_ssp.K * offset + toy_ssp.BIAS]
    x_osc = [toy_ssp.X0_OSC * math.cos(toy_ssp.OMEGA * n * h) for n in range(steps)]
    gain_y += [toy_ssp.K * (factor * x + offset) + toy_ssp.BIAS for x in x_osc[:-1]]
    return x0_integrator + h * sum(gain_y)


EXPECTED = final_integrator_x()

# case -> (SSD text, extra archive files, step given to libcosim (None: the SSD's own), Integrator.x)
RUNS = {
    "the chain as written": (S, {}, None, EXPECTED),
    "osp namespace declared on ssc:Annotation": (
        S.replace(NS_OSP, "").replace(
            '<ssc:Annotation type="com.opensimulationplatform">',
            f'<ssc:Annotation type="com.opensimulationplatform"{NS_OSP}>',
        ),
        {},
        None,
        EXPECTED,
    ),
    "numWorkerThreads=0": (
        S.replace('baseStepSize="0.01"', 'baseStepSize="0.01" numWorkerThreads="0"'),
        {},
        None,
        EXPECTED,
    ),
    "no OSP annotation, step from the caller": (S.replace(toy_ssp.OSP_STEP, ""), {}, 0.01, EXPECTED),
    "no DefaultExperiment, step from the caller": (
        S[: S.index("<ssd:DefaultExperiment")] + "</ssd:SystemStructureDescription>\n",
        {},
        0.01,
        EXPECTED,
    ),
    "the caller's step overrides the SSD's (2 steps of 25 ms)": (
        S,
        {},
        0.025,
        toy_ssp.X0_INT
        + 0.025 * (toy_ssp.K * toy_ssp.OFFSET + toy_ssp.BIAS)
        + 0.025 * (toy_ssp.K * (toy_ssp.FACTOR * toy_ssp.X0_OSC + toy_ssp.OFFSET) + toy_ssp.BIAS),
    ),
    "FMU by absolute path": (
        S.replace('source="resources/InteropGain.fmu"', 'source="{toys}/InteropGain.fmu"'),
        {},
        None,
        EXPECTED,
    ),
    "FMU by file:/// URI": (
        S.replace('source="resources/InteropGain.fmu"', 'source="file://{toys}/InteropGain.fmu"'),
        {},
        None,
        EXPECTED,
    ),
    "FMU path with ./": (
        S.replace('source="resources/InteropGain.fmu"', 'source="./resources/InteropGain.fmu"'),
        {},
        None,
        EXPECTED,
    ),
    "other annotations anywhere": (
        S.replace(
            'endConnector="enable"/>',
            'endConnector="enable"><ssd:Annotations><ssc:Annotation type="org.x">'
            "<x/></ssc:Annotation></ssd:Annotations></ssd:Connection>",
        ).replace(
            "</ssd:SystemStructureDescription>",
            '<ssd:Annotations><ssc:Annotation type="org.vtol-cosim"/>'
            "</ssd:Annotations></ssd:SystemStructureDescription>",
        ),
        {},
        None,
        EXPECTED,
    ),
    "empty LinearTransformation = factor 1, offset 0": (
        S.replace(
            f'<ssc:LinearTransformation factor="{toy_ssp.FACTOR}" offset="{toy_ssp.OFFSET}"/>',
            "<ssc:LinearTransformation/>",
        ),
        {},
        None,
        final_integrator_x(factor=1.0, offset=0.0),
    ),
    # silently ignored
    "units: m/s into km/s is NOT converted": (
        S.replace(INTEGRATOR_U, INTEGRATOR_U.replace('unit="m/s"', 'unit="km/s"')).replace(
            "</ssd:System>",
            '</ssd:System>\n  <ssd:Units><ssc:Unit name="m/s"><ssc:BaseUnit m="1" s="-1"/></ssc:Unit>'
            '<ssc:Unit name="km/s"><ssc:BaseUnit m="1" s="-1" factor="1000"/></ssc:Unit></ssd:Units>',
        ),
        {},
        None,
        EXPECTED,
    ),
    "connector type in the SSD is not checked (Real declared for a Boolean)": (
        S.replace(
            '<ssd:Connector name="positive" kind="output"><ssc:Boolean/>',
            '<ssd:Connector name="positive" kind="output"><ssc:Real/>',
        ),
        {},
        None,
        EXPECTED,
    ),
    "only the FIRST ParameterBinding of a component applies": (
        S.replace(
            INTEGRATOR_BINDING,
            INTEGRATOR_BINDING + '<ssd:ParameterBinding source="resources/integrator2.ssv"/>',
        ),
        TEN,
        None,
        EXPECTED,
    ),
    "... so reversing the bindings changes the result": (
        S.replace(
            INTEGRATOR_BINDING,
            '<ssd:ParameterBinding source="resources/integrator2.ssv"/>' + INTEGRATOR_BINDING,
        ),
        TEN,
        None,
        final_integrator_x(10.0),
    ),
    "a misspelled parameter is only a warning": (
        S,
        {"resources/integrator.ssv": toy_ssp.ssv("integrator", x_0=10.0)},
        None,
        final_integrator_x(0.0),
    ),
    "a value for an output is only a warning": (
        S,
        {"resources/integrator.ssv": toy_ssp.ssv("integrator", x=10.0)},
        None,
        final_integrator_x(0.0),
    ),
    "ParameterBinding prefix is ignored": (
        S.replace(INTEGRATOR_BINDING, INTEGRATOR_BINDING.replace("/>", ' prefix="Integrator."/>')),
        {"resources/integrator.ssv": toy_ssp.ssv("integrator", **{"Integrator.x0": 10.0})},
        None,
        final_integrator_x(0.0),
    ),
    "system-level ParameterBindings are ignored, without a warning": (
        S.replace(
            f"<ssd:ParameterBindings>\n          {INTEGRATOR_BINDING}\n        </ssd:ParameterBindings>", ""
        ).replace(
            "<ssd:Elements>",
            '<ssd:ParameterBindings><ssd:ParameterBinding source="resources/sys.ssv"/>'
            "</ssd:ParameterBindings>\n    <ssd:Elements>",
        ),
        {"resources/sys.ssv": toy_ssp.ssv("sys", **{"Integrator.x0": 10.0})},
        None,
        final_integrator_x(0.0),
    ),
}

# case -> (SSD text, extra files, what libcosim says)
REFUSED = {
    "default namespace instead of the ssd: prefix": (
        S.replace("xmlns:ssd=", "xmlns=").replace("ssd:", ""),
        {},
        "No such node (ssd:SystemStructureDescription)",
    ),
    "another prefix for the OSP namespace": (
        S.replace("xmlns:osp=", "xmlns:o=").replace("osp:", "o:"),
        {},
        "No such node (osp:Algorithm)",
    ),
    "osp namespace declared on osp:Algorithm": (
        S.replace(NS_OSP, "").replace("<osp:Algorithm>", f"<osp:Algorithm{NS_OSP}>"),
        {},
        "Unknown algorithm: <xmlattr>",
    ),
    "connector without a type element": (
        S.replace(INTEGRATOR_U, '<ssd:Connector name="u" kind="input"/>'),
        {},
        "A valid connector type was not found",
    ),
    "connector without kind": (
        S.replace(INTEGRATOR_U, '<ssd:Connector name="u"><ssc:Real unit="m/s"/></ssd:Connector>'),
        {},
        "No such node (<xmlattr>.kind)",
    ),
    "connected variable not declared as a connector": (
        S.replace(INTEGRATOR_U, ""),
        {},
        "No connector named: 'u' in Component 'Integrator'",
    ),
    "connection to a system connector (no startElement)": (
        S.replace(
            '<ssd:Connection startElement="Gain" startConnector="y"', '<ssd:Connection startConnector="y"'
        ).replace(
            "<ssd:Elements>",
            '<ssd:Connectors><ssd:Connector name="y" kind="output"><ssc:Real/>'
            "</ssd:Connector></ssd:Connectors>\n    <ssd:Elements>",
        ),
        {},
        "No such node (<xmlattr>.startElement)",
    ),
    "anything but components in ssd:Elements": (
        S.replace(
            "</ssd:Elements>", '<ssd:SignalDictionaryReference name="sd" dictionary="d"/></ssd:Elements>'
        ),
        {},
        "No such node (<xmlattr>.source)",
    ),
    "two sources into one input": (
        S.replace(
            "</ssd:Connections>",
            '<ssd:Connection startElement="Oscillator" startConnector="x" '
            'endElement="Integrator" endConnector="u"/></ssd:Connections>',
        ),
        {},
        "already connected",
    ),
    ".ssv referenced by a URI": (
        S.replace('source="resources/integrator.ssv"', 'source="file:resources/integrator.ssv"'),
        {},
        "does not exists",
    ),
    "FMU path with a backslash": (
        S.replace('source="resources/InteropGain.fmu"', 'source="resources\\InteropGain.fmu"'),
        {},
        "ZIP file error",
    ),
}


def test_the_toy_ssd_is_valid_ssp_1_0():
    """The rules below stay inside the standard: the base SSD and its .ssv validate against the SSP
    1.0 XSDs (the XSD 1.1 form, which checks inline parameter sets too)."""
    schemas = SCHEMA_DIR / "ssp-1.0"
    xmlschema.XMLSchema11(schemas / "SystemStructureDescription11.xsd").validate(S)
    values = xmlschema.XMLSchema11(schemas / "SystemStructureParameterValues.xsd")
    for text in toy_ssp.SSV_FILES.values():
        values.validate(text)


@pytest.mark.parametrize("case", RUNS)
def test_libcosim_runs(case, toys, tmp_path):
    """Integrator.x after 5 steps shows what was applied (1e-12: rounding of five additions)."""
    ssd, extra, step, expected = RUNS[case]
    ssp = toy_ssp.write_ssp(
        tmp_path / "case.ssp", toys, ssd.replace("{toys}", str(toys["InteropGain"].parent)), extra
    )
    frame = run_with_libcosim(ssp, step, 0.05)
    assert math.isclose(frame["Integrator.x"].iloc[-1], expected, abs_tol=1e-12)


@pytest.mark.parametrize("case", REFUSED)
def test_libcosim_refuses(case, toys, tmp_path):
    ssd, extra, message = REFUSED[case]
    ssp = toy_ssp.write_ssp(tmp_path / "case.ssp", toys, ssd, extra)
    with pytest.raises(LibcosimError, match=message.replace("(", r"\(").replace(")", r"\)")):
        run_with_libcosim(ssp, None, 0.05)


def test_unpacked_folder_and_ssd_file_load_too(toys, tmp_path):
    """libcosim takes the archive, its unpacked folder, or the .ssd file itself."""
    folder = toy_ssp.write_ssp(tmp_path / "unpacked", toys, folder=True)
    for path in (folder, folder / "SystemStructure.ssd"):
        assert math.isclose(
            run_with_libcosim(path, None, 0.05)["Integrator.x"].iloc[-1], EXPECTED, abs_tol=1e-12
        )


def test_start_time_comes_from_the_default_experiment(toys, tmp_path):
    """startTime = 5 s: libcosim's clock starts there (the oscillator's own time origin does not move)."""
    ssp = toy_ssp.write_ssp(tmp_path / "late.ssp", toys, S.replace('startTime="0"', 'startTime="5"'))
    frame = run_with_libcosim(ssp, None, 5.05)
    assert frame["time"].iloc[0] == 5.0 and frame["time"].iloc[-1] == 5.05
    assert math.isclose(frame["Integrator.x"].iloc[-1], EXPECTED, abs_tol=1e-12)


def test_an_enumeration_parameter_aborts_the_whole_process(toys, tmp_path):
    """ssv:Enumeration (or any type but Real, Integer, Boolean, String) hits COSIM_PANIC in the SSP
    parser: the interpreter is killed by SIGABRT, no exception reaches Python."""
    ssv = toy_ssp.ssv("integrator", x0=0.25).replace(
        "</ssv:Parameters>",
        '<ssv:Parameter name="x0"><ssv:Enumeration value="a"/></ssv:Parameter></ssv:Parameters>',
    )
    ssp = toy_ssp.write_ssp(tmp_path / "enum.ssp", toys, extra_files={"resources/integrator.ssv": ssv})
    done = run_python(
        f"from libcosimpy.CosimExecution import CosimExecution\nCosimExecution.from_ssp_file({str(ssp)!r})"
    )
    assert done.returncode == -6 and "ssp_parser.cpp" in done.stderr


# cases the static check must flag: everything refused, and every silent trap it can see without FMUs
FLAGGED = {
    **{case: REFUSED[case][:2] for case in REFUSED if case != "two sources into one input"},
    **{
        case: RUNS[case][:2]
        for case in (
            "units: m/s into km/s is NOT converted",
            "only the FIRST ParameterBinding of a component applies",
            "ParameterBinding prefix is ignored",
            "system-level ParameterBindings are ignored, without a warning",
            "no OSP annotation, step from the caller",
        )
    },
}


def test_static_check_passes_the_toy_chain(toys, tmp_path):
    folder = toy_ssp.write_ssp(tmp_path / "chain", toys, folder=True)
    assert libcosim_problems(folder / "SystemStructure.ssd") == []


@pytest.mark.parametrize("case", FLAGGED)
def test_static_check_flags(case, toys, tmp_path):
    """vtol_cosim.interop.ssp_subset finds each of these without running libcosim."""
    ssd, extra = FLAGGED[case]
    folder = toy_ssp.write_ssp(tmp_path / "case", toys, ssd, extra, folder=True)
    assert libcosim_problems(folder / "SystemStructure.ssd") != []


def test_static_check_flags_an_enumeration_value():
    ssv = toy_ssp.ssv("x", a=1.0).replace('<ssv:Real value="1.0"/>', '<ssv:Enumeration value="a"/>')
    assert "aborts" in ssv_problems(ssv.encode(), "x.ssv")[0]


def test_the_projects_ssp_stays_inside_libcosims_subset():
    """ssp/SystemStructure.ssd and every scenario .ssv pass the static check, and no component that a
    scenario binds already has a binding of its own (libcosim would apply only the first)."""
    ssd = SYSTEM_SSD
    problems = libcosim_problems(ssd)
    from lxml import etree

    root = etree.parse(str(ssd)).getroot()
    namespaces = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    for ssv in sorted(SCENARIO_DIR.glob("*/*.ssv")):
        problems += ssv_problems(ssv.read_bytes(), str(ssv))
        component = root.find(f"ssd:System/ssd:Elements/ssd:Component[@name='{ssv.stem}']", namespaces)
        if component is not None and component.find("ssd:ParameterBindings", namespaces) is not None:
            problems.append(
                f"{ssv}: component {ssv.stem} already has a binding; the scenario's would come second"
            )
    assert problems == []
