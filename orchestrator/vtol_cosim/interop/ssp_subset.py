"""Static check of an SSD (and its .ssv files) against the SSP subset libcosim reads.

libcosim's parser matches prefixed element names literally and ignores much of SSP 1.0 without a
word (docs/interop.md, section 3, rules 1-17). `libcosim_problems` names every place where an SSD
leaves that subset, before any FMU is needed, so `ssp/` can be kept inside it in CI.
"""

from __future__ import annotations

from pathlib import Path
from urllib.parse import urlparse

from lxml import etree

from vtol_cosim.ssp.xmlsafe import parse_xml_bytes

PREFIXES = {
    "http://ssp-standard.org/SSP1/SystemStructureDescription": "ssd",
    "http://ssp-standard.org/SSP1/SystemStructureCommon": "ssc",
    "http://ssp-standard.org/SSP1/SystemStructureParameterValues": "ssv",
    "http://opensimulationplatform.com/SSP/OSPAnnotations": "osp",
}
NS = {prefix: uri for uri, prefix in PREFIXES.items()}
CONNECTOR_TYPES = ("Real", "Integer", "Boolean", "String")
OSP_STEP = (
    "ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='com.opensimulationplatform']"
    "/osp:Algorithm/osp:FixedStepAlgorithm[@baseStepSize]"
)


def _prefix_problems(root: etree._Element, where: str) -> list[str]:
    problems, reported = [], set()
    for element in root.iter(etree.Element):
        namespace = etree.QName(element).namespace
        wanted = PREFIXES.get(namespace)
        if wanted is not None and element.prefix != wanted and namespace not in reported:
            reported.add(namespace)
            problems.append(
                f"{where}: <{etree.QName(element).localname}> and every element of {namespace} must "
                f"be written with the prefix '{wanted}:' (libcosim matches prefixes literally)"
            )
    for algorithm in root.iterfind(".//osp:Algorithm", NS):
        if "osp" in algorithm.nsmap and algorithm.getparent().nsmap.get("osp") != algorithm.nsmap["osp"]:
            problems.append(f"{where}: declare xmlns:osp above osp:Algorithm, not on it")
    return problems


def ssv_problems(text: bytes, where: str) -> list[str]:
    """Rule 8: only Real, Integer, Boolean and String values (anything else aborts libcosim)."""
    root = parse_xml_bytes(text, where)
    problems = _prefix_problems(root, where)
    for parameter in root.iterfind(".//ssv:Parameter", NS):
        kinds = [etree.QName(child).localname for child in parameter]
        if not kinds or kinds[0] not in CONNECTOR_TYPES:
            problems.append(
                f"{where}: parameter '{parameter.get('name')}' is {kinds[:1] or 'untyped'}; "
                "libcosim reads only Real, Integer, Boolean, String and aborts on anything else"
            )
    return problems


def libcosim_problems(ssd_path: Path) -> list[str]:
    """Every place where `ssd_path` (and the .ssv files it binds) leaves libcosim's SSP subset."""
    where = str(ssd_path)
    root = parse_xml_bytes(ssd_path.read_bytes(), where)
    problems = _prefix_problems(root, where)
    if not root.xpath(OSP_STEP, namespaces=NS):
        problems.append(
            f"{where}: no osp:FixedStepAlgorithm in ssd:DefaultExperiment; libcosim then needs the "
            "step from its caller"
        )
    system = root.find("ssd:System", NS)
    if system is None:
        return problems + [f"{where}: no ssd:System"]
    if system.find("ssd:ParameterBindings", NS) is not None:
        problems.append(
            f"{where}: system-level ssd:ParameterBindings are ignored by libcosim; bind per component"
        )
    connectors: dict[tuple[str, str], etree._Element] = {}
    for element in system.find("ssd:Elements", NS) if system.find("ssd:Elements", NS) is not None else ():
        name = element.get("name")
        if etree.QName(element).localname != "Component" or element.get("source") is None:
            problems.append(
                f"{where}: ssd:Elements may hold only ssd:Component with a source (found "
                f"{etree.QName(element).localname} '{name}')"
            )
            continue
        problems += _component_problems(element, ssd_path, connectors)
    for connection in system.iterfind("ssd:Connections/ssd:Connection", NS):
        problems += _connection_problems(connection, where, connectors)
    return problems


def _component_problems(
    component: etree._Element, ssd_path: Path, connectors: dict[tuple[str, str], etree._Element]
) -> list[str]:
    where, name, source = str(ssd_path), component.get("name"), component.get("source")
    problems = []
    if "\\" in source or not source.endswith(".fmu"):
        problems.append(
            f"{where}: component '{name}': source '{source}' must be a '/'-separated path ending in .fmu"
        )
    for connector in component.iterfind("ssd:Connectors/ssd:Connector", NS):
        connectors[(name, connector.get("name"))] = connector
        types = [etree.QName(child).localname for child in connector]
        if connector.get("kind") is None or not types or types[0] not in CONNECTOR_TYPES:
            problems.append(
                f"{where}: connector '{name}.{connector.get('name')}' needs kind and a type child "
                f"ssc:{'/'.join(CONNECTOR_TYPES)}"
            )
    binding_lists = component.findall("ssd:ParameterBindings", NS)
    bindings = [b for group in binding_lists for b in group.iterfind("ssd:ParameterBinding", NS)]
    if len(binding_lists) > 1 or len(bindings) > 1:
        problems.append(
            f"{where}: component '{name}' has {len(bindings)} parameter bindings; libcosim applies "
            "only the first"
        )
    for binding in bindings:
        if binding.get("prefix") or binding.find("ssd:ParameterMapping", NS) is not None:
            problems.append(
                f"{where}: component '{name}': prefix and ssd:ParameterMapping are ignored by libcosim"
            )
        ssv = binding.get("source")
        if ssv is None:
            inline = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if inline is not None:
                problems += ssv_problems(etree.tostring(inline), f"{where}: inline parameters of '{name}'")
        elif urlparse(ssv).scheme:
            problems.append(
                f"{where}: component '{name}': .ssv source '{ssv}' must be a plain path, not a URI"
            )
        elif (ssd_path.parent / ssv).is_file():
            problems += ssv_problems((ssd_path.parent / ssv).read_bytes(), str(ssd_path.parent / ssv))
        else:
            problems.append(f"{where}: component '{name}': no file {ssd_path.parent / ssv}")
    if component.find("ssd:Annotations/ssc:Annotation/osp:StepSizeHint", NS) is not None:
        problems.append(f"{where}: component '{name}': osp:StepSizeHint makes libcosim step it less often")
    return problems


def _connection_problems(
    connection: etree._Element, where: str, connectors: dict[tuple[str, str], etree._Element]
) -> list[str]:
    ends = [(connection.get(f"{end}Element"), connection.get(f"{end}Connector")) for end in ("start", "end")]
    label = " -> ".join(f"{e}.{c}" for e, c in ends)
    if any(element is None for element, _ in ends):
        return [f"{where}: connection {label}: libcosim needs startElement and endElement"]
    missing = [f"{e}.{c}" for e, c in ends if (e, c) not in connectors]
    if missing:
        return [f"{where}: connection {label}: no connector {', '.join(missing)} declared in the SSD"]
    units = [connectors[end][0].get("unit") if len(connectors[end]) else None for end in ends]
    if None not in units and units[0] != units[1]:
        return [
            f"{where}: connection {label} joins units {units[0]} and {units[1]}; libcosim does not convert"
        ]
    return []
