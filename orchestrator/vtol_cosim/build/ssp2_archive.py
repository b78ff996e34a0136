"""A scenario's SSD and parameter sets as SSP 2.0, for archives of FMI 3.0 FMUs (issue 25).

SSP 2.0 keeps SSP 1.0's namespaces and elements; what changes for our archives: `version="2.0"`
on the SSD and every parameter set, and the types FMI 3.0 gives our variables instead of SSP 1.0's
generic ones: a connector's `ssc:Real` / `ssc:Integer` becomes the FMU variable's own type
(`ssc:Float64`, `ssc:Int32`, ...; its `unit` kept), and so does a value's `ssv:Real` / `ssv:Integer`
(`ssv:Float64`, ...). Boolean and String are the same in both. The types are read from each
component's FMU, so the archive says exactly what the FMU holds. Archives of FMI 2.0 FMUs stay
SSP 1.0 (pack_scenario writes them as before, byte for byte).
"""

from __future__ import annotations

from pathlib import Path

from lxml import etree

from vtol_cosim.plan.model_description import FmuInfo, read_fmu_info
from vtol_cosim.ssp.reader import NAMESPACES, SSD_NAME, parse_xml
from vtol_cosim.ssp.xmlsafe import parse_xml_bytes

SSP_VERSION = "2.0"
_GENERIC = ("Real", "Integer")  # the SSP 1.0 types an FMI 3.0 variable's own type replaces


def all_fmi3(fmus: list[Path]) -> bool:
    """Whether every FMU is an FMI 3.0 one (then the archive is SSP 2.0)."""
    return bool(fmus) and all(read_fmu_info(f).fmi_version == "3.0" for f in fmus)


def _retype(typed: etree._Element, info: FmuInfo, name: str) -> None:
    """Rename `ssc:Real` or `ssv:Integer` ... to the FMU variable's own FMI 3.0 type, if it has one."""
    qname = etree.QName(typed)
    variable = info.variables.get(name)
    if qname.localname in _GENERIC and variable is not None and not variable.dimensions:
        typed.tag = f"{{{qname.namespace}}}{info.native_type(variable)}"


def _parameter_set(root: etree._Element, info: FmuInfo, prefix: str = "") -> None:
    root.set("version", SSP_VERSION)
    for parameter in root.iterfind("ssv:Parameters/ssv:Parameter", NAMESPACES):
        name = parameter.get("name", "").removeprefix(prefix)
        for typed in parameter.findall("ssv:*", NAMESPACES):
            _retype(typed, info, name)


def ssp2_files(ssd: bytes, ssvs: list[Path], fmu_dir: Path) -> tuple[bytes, list[bytes]]:
    """The SSD and the components' .ssv files (each named after its component) as SSP 2.0; the
    components' FMUs are `fmu_dir/<name of the source>`."""
    root = parse_xml_bytes(ssd, SSD_NAME)
    root.set("version", SSP_VERSION)
    fmus = {}
    for component in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES):
        fmus[component.get("name")] = fmu_dir / Path(component.get("source", "")).name
        info = read_fmu_info(fmus[component.get("name")])
        for connector in component.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
            for typed in connector.findall("ssc:*", NAMESPACES):
                _retype(typed, info, connector.get("name", ""))
        for binding in component.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
            for inline in binding.iterfind("ssd:ParameterValues/ssv:ParameterSet", NAMESPACES):
                _parameter_set(inline, info, binding.get("prefix", ""))
    sets = []
    for ssv in ssvs:
        parameter_set = parse_xml(ssv)
        _parameter_set(parameter_set, read_fmu_info(fmus[ssv.stem]))
        sets.append(etree.tostring(parameter_set, xml_declaration=True, encoding="UTF-8"))
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True), sets
