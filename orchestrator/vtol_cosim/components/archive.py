"""A swapped system as a self-contained .ssp archive, for a campaign's workers and for other tools.

The archive is the source system's own files (and the FMUs an SSD folder reaches outside itself,
as resources/<Component>.fmu) with the replaced components' entries rewritten
in its SSD: `source` pointing at `resources/<Component>.fmu` (the replacement, whose bytes take the
place of the original FMU), connectors and connections under the replacement's names (connectors
the system does not wire and the replacement lacks are left out), parameter names in its
inline sets and .ssv files renamed likewise, our step-cost figure left out, and a vc:ContractNames
for each output our master records under the contract's name and unit. Units and everything
else stay as they were, so libcosim runs it as it runs ours.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from lxml import etree

from vtol_cosim.components.swap import Replacement, replace_components
from vtol_cosim.outputs.files import atomic_file
from vtol_cosim.ssp.reader import (
    NAMESPACES,
    SSD_NAME,
    VC_ANNOTATION,
    Component,
    System,
    open_system,
    parse_xml,
)

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_VC = f"{{{NAMESPACES['vc']}}}"


def _rename_parameters(root: etree._Element, replacement: Replacement, prefix: str) -> None:
    for parameter in root.iter(f"{{{NAMESPACES['ssv']}}}Parameter"):
        name = parameter.get("name", "")
        if name.startswith(prefix):
            parameter.set("name", prefix + replacement.fmu_name(name[len(prefix) :]))


def _rewrite_component(
    element: etree._Element, replacement: Replacement, swapped: System, ssd_dir: Path, files: dict[str, bytes]
) -> None:
    """Point one ssd:Component at its replacement, under the replacement's names."""
    name = replacement.component
    element.set("source", f"resources/{name}.fmu")
    component = swapped.component(name)
    kept = {c.name for c in component.connectors} if component is not None else set()
    for connector in element.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
        own = replacement.fmu_name(connector.get("name", ""))
        if own in kept:
            connector.set("name", own)
        else:
            connector.getparent().remove(connector)
    for binding in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        if source is None:
            _rename_parameters(binding, replacement, prefix)
            continue
        ssv = parse_xml(ssd_dir / source)
        _rename_parameters(ssv, replacement, prefix)
        files[source] = etree.tostring(ssv, xml_declaration=True, encoding="UTF-8")
    for events in element.iter(f"{_VC}EventTimes"):
        names = (events.get("parameters") or "").split()
        events.set("parameters", " ".join(replacement.fmu_name(n) for n in names))
    for cost in list(element.iter(f"{_VC}StepCost")):
        node = cost  # it goes with the parents it leaves empty (an empty ssd:Annotations is invalid)
        while node.getparent() is not element and len(node.getparent()) == 1:
            node = node.getparent()
        node.getparent().remove(node)
    if component is not None and component.contract_names:
        _annotate_contract_names(element, component)


def _annotate_contract_names(element: etree._Element, component: Component) -> None:
    """vc:ContractNames: the outputs our master records under the contract's names and units (other tools
    ignore it)."""
    annotations = element.find("ssd:Annotations", NAMESPACES)
    if annotations is None:
        annotations = etree.SubElement(element, f"{{{NAMESPACES['ssd']}}}Annotations")
    annotation = etree.SubElement(annotations, f"{{{NAMESPACES['ssc']}}}Annotation", type=VC_ANNOTATION)
    outputs = etree.SubElement(annotation, f"{_VC}ContractNames")  # an ssc:Annotation holds one element
    for record in component.contract_names:
        unit = {"unit": record.unit} if record.unit else {}
        etree.SubElement(outputs, f"{_VC}Name", {"variable": record.variable, "name": record.name} | unit)


def write_swapped_archive(source: Path, replacements: tuple[Replacement, ...], target: Path) -> Path:
    """Write `target` (.ssp): the system at `source` (an archive, folder or .ssd) with `replacements`
    flying, each checked against its contract first (ContractMismatch: nothing written)."""
    with open_system(source) as system:
        swapped = replace_components(system, replacements)
        ssd_dir = system.ssd_path.parent
        root = parse_xml(system.ssd_path)
        by_name = {r.component: r for r in replacements}
        files: dict[str, bytes] = {}
        dropped = set()
        for element in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES):
            name = element.get("name", "")
            replacement = by_name.get(name)
            if replacement is not None:
                dropped.add(element.get("source", ""))
                _rewrite_component(element, replacement, swapped, ssd_dir, files)
                files[f"resources/{name}.fmu"] = replacement.fmu.read_bytes()
                continue
            component = system.component(name)
            if component is not None and ssd_dir.resolve() not in component.fmu_path.resolve().parents:
                element.set("source", f"resources/{name}.fmu")  # an FMU beside an SSD folder goes in too
                files[f"resources/{name}.fmu"] = component.fmu_path.read_bytes()
        for connection in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NAMESPACES):
            for end in ("start", "end"):
                replacement = by_name.get(connection.get(f"{end}Element", ""))
                if replacement is not None:
                    attribute = f"{end}Connector"
                    connection.set(attribute, replacement.fmu_name(connection.get(attribute, "")))
        still_used = {
            e.get("source") for e in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES)
        }
        entries = {SSD_NAME: etree.tostring(root, xml_declaration=True, encoding="UTF-8")}
        for path in sorted(p for p in ssd_dir.rglob("*") if p.is_file()):
            entry = path.relative_to(ssd_dir).as_posix()
            if entry == SSD_NAME or (entry in dropped and entry not in still_used):
                continue
            entries[entry] = files.pop(entry, None) or path.read_bytes()
        entries.update(files)
    target.parent.mkdir(parents=True, exist_ok=True)
    with atomic_file(target) as stream, zipfile.ZipFile(stream, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for entry, data in entries.items():
            info = zipfile.ZipInfo(entry, _ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, data)
    return target
