"""A swapped system as a self-contained .ssp archive, for a campaign's workers and for other tools.

The archive is the source system's own files (and the FMUs an SSD folder reaches outside itself,
as resources/<Component>.fmu) with the replaced components' entries rewritten in its SSD:
`source` pointing at `resources/<Component>.fmu` (the replacement, whose bytes take the place of
the original FMU), connectors and connections under the replacement's names (connectors the
system does not wire and the replacement lacks are left out), parameter names in its inline sets
and .ssv files renamed likewise, our step-cost figure left out, and a vc:ContractNames
annotation with the contract's names and units our master records and sets its variables by.
libcosim converts no units (docs/interop.md), so where the replacement's units differ from the
contract's its connectors declare its own units, each of its connections carries the whole
conversion as an ssc:LinearTransformation with suppressUnitConversion="true" (SSP 1.0 §5.3.2:
else a reader converts the units in addition to it) and its bound values are written in its
units: our master and libcosim read the same numbers. Everything else stays as it was.
"""

from __future__ import annotations

import zipfile
from collections.abc import Callable
from pathlib import Path

from lxml import etree

from vtol_cosim.components.swap import Replacement, replace_components
from vtol_cosim.outputs.files import atomic_file
from vtol_cosim.plan.checks import connection_map, connection_units, named_conversion, read_fmu_infos
from vtol_cosim.plan.model_description import FmuInfo
from vtol_cosim.plan.units import IDENTITY, Affine
from vtol_cosim.ssp.reader import (
    BASE_UNITS,
    NAMESPACES,
    SSD_NAME,
    VC_ANNOTATION,
    Component,
    System,
    Unit,
    open_system,
    parse_xml,
)

_ZIP_TIME = (1980, 1, 1, 0, 0, 0)
_VC = f"{{{NAMESPACES['vc']}}}"
_SSV = f"{{{NAMESPACES['ssv']}}}"
UnitLookup = Callable[[str], Unit]


def _rename_parameters(
    root: etree._Element, replacement: Replacement, prefix: str, info: FmuInfo, units: UnitLookup
) -> None:
    """Each value for the replacement under its name, a Real one in its FMU's unit (libcosim reads
    values as numbers in the FMU's units)."""
    for parameter in root.iter(f"{_SSV}Parameter"):
        name = parameter.get("name", "")
        if not name.startswith(prefix):
            continue
        own = replacement.fmu_name(name[len(prefix) :])
        parameter.set("name", prefix + own)
        real = parameter.find(f"{_SSV}Real")
        variable = info.variables.get(own)
        if real is None or variable is None or real.get("unit") is None:
            continue
        target = info.unit_of(variable)
        convert = named_conversion(units(real.get("unit", "")), target)
        if convert != IDENTITY and target is not None:
            real.set("value", repr(convert(float(real.get("value", "nan")))))
            real.set("unit", target.name)


def _rewrite_component(
    element: etree._Element,
    replacement: Replacement,
    swapped: System,
    info: FmuInfo,
    ssd_dir: Path,
    files: dict[str, bytes],
) -> set[str]:
    """Point one ssd:Component at its replacement, under the replacement's names, its Real
    connectors in the FMU's own units; the names of the connectors whose unit changed."""
    name = replacement.component
    element.set("source", f"resources/{name}.fmu")
    component = swapped.component(name)
    assert component is not None
    kept = {c.name for c in component.connectors}
    changed = set()
    for connector in element.iterfind("ssd:Connectors/ssd:Connector", NAMESPACES):
        own = replacement.fmu_name(connector.get("name", ""))
        if own not in kept:
            connector.getparent().remove(connector)
            continue
        connector.set("name", own)
        real = connector.find("ssc:Real", NAMESPACES)
        unit = info.unit_of(info.variables[own])
        if real is not None and real.get("unit") != (None if unit is None else unit.name):
            if unit is None:
                del real.attrib["unit"]
            else:
                real.set("unit", unit.name)
            changed.add(own)
    defined = {u.name: u for binding in component.parameter_bindings for u in binding.units}

    def units(unit: str) -> Unit:
        return defined.get(unit) or swapped.unit(unit) or Unit(unit)

    for binding in element.iterfind("ssd:ParameterBindings/ssd:ParameterBinding", NAMESPACES):
        prefix = binding.get("prefix", "")
        source = binding.get("source")
        if source is None:
            _rename_parameters(binding, replacement, prefix, info, units)
            continue
        ssv = parse_xml(ssd_dir / source)
        _rename_parameters(ssv, replacement, prefix, info, units)
        files[source] = etree.tostring(ssv, xml_declaration=True, encoding="UTF-8")
    for events in element.iter(f"{_VC}EventTimes"):
        names = (events.get("parameters") or "").split()
        events.set("parameters", " ".join(replacement.fmu_name(n) for n in names))
    for cost in list(element.iter(f"{_VC}StepCost")):
        node = cost  # it goes with the parents it leaves empty (an empty ssd:Annotations is invalid)
        while node.getparent() is not element and len(node.getparent()) == 1:
            node = node.getparent()
        node.getparent().remove(node)
    if component.contract_names:
        _annotate_contract_names(element, component)
    return changed


def _inverse(affine: Affine) -> Affine:
    return IDENTITY if affine == IDENTITY else Affine(1.0 / affine.factor, -affine.offset / affine.factor)


def _transform(
    connection: etree._Element, swapped: System, infos: dict[str, FmuInfo], replaced: set[str]
) -> None:
    """The connection's whole map as its ssc:LinearTransformation, from the start connector's unit to
    the end connector's (a replaced end's connector is in its FMU's unit now)."""
    ends = [connection.get(a, "") for a in ("startElement", "startConnector", "endElement", "endConnector")]
    read = next(
        c
        for c in swapped.connections
        if [c.start_element, c.start_connector, c.end_element, c.end_connector] == ends
    )
    units = connection_units(swapped, read, infos)
    if units is None:
        return
    start_fmu, start_unit, end_unit, end_fmu = units
    into = IDENTITY if read.start_element in replaced else named_conversion(start_fmu, start_unit)
    out = IDENTITY if read.end_element in replaced else named_conversion(end_unit, end_fmu)
    whole = _inverse(into).then(connection_map(swapped, read, infos)).then(_inverse(out))
    for old in connection.findall("ssc:LinearTransformation", NAMESPACES):
        connection.remove(old)
    connection.set("suppressUnitConversion", "true")  # the whole map is the transformation (SSP 1.0 §5.3.2)
    linear = etree.Element(
        f"{{{NAMESPACES['ssc']}}}LinearTransformation", factor=repr(whole.factor), offset=repr(whole.offset)
    )
    connection.insert(0, linear)


def _annotate_contract_names(element: etree._Element, component: Component) -> None:
    """vc:ContractNames: the contract's names and units of the replacement's variables, which our
    master records and sets them by (other tools ignore it)."""
    annotations = element.find("ssd:Annotations", NAMESPACES)
    if annotations is None:
        annotations = etree.SubElement(element, f"{{{NAMESPACES['ssd']}}}Annotations")
    annotation = etree.SubElement(annotations, f"{{{NAMESPACES['ssc']}}}Annotation", type=VC_ANNOTATION)
    outputs = etree.SubElement(annotation, f"{_VC}ContractNames")  # an ssc:Annotation holds one element
    for record in component.contract_names:
        unit = {"unit": record.unit} if record.unit else {}
        etree.SubElement(outputs, f"{_VC}Name", {"variable": record.variable, "name": record.name} | unit)


def _define_units(root: etree._Element, units: list[Unit]) -> None:
    """ssc:Unit definitions in the SSD's ssd:Units for the units its connectors name now."""
    container = root.find("ssd:Units", NAMESPACES)
    if container is None:
        container = etree.Element(f"{{{NAMESPACES['ssd']}}}Units")
        before = root.find("ssd:Enumerations", NAMESPACES)  # ssd:Units follows them, or ssd:System
        (root.find("ssd:System", NAMESPACES) if before is None else before).addnext(container)
    known = {u.get("name") for u in container.iterfind("ssc:Unit", NAMESPACES)}
    for unit in units:
        if unit.name in known:
            continue
        known.add(unit.name)
        element = etree.SubElement(container, f"{{{NAMESPACES['ssc']}}}Unit", name=unit.name)
        exponents = {b: str(e) for b, e in zip(BASE_UNITS, unit.exponents) if e}
        etree.SubElement(
            element,
            f"{{{NAMESPACES['ssc']}}}BaseUnit",
            exponents | {"factor": repr(unit.factor), "offset": repr(unit.offset)},
        )


def write_swapped_archive(source: Path, replacements: tuple[Replacement, ...], target: Path) -> Path:
    """Write `target` (.ssp): the system at `source` (an archive, folder or .ssd) with `replacements`
    flying, each checked against its contract first (ContractMismatch: nothing written)."""
    with open_system(source) as system:
        swapped = replace_components(system, replacements)
        ssd_dir = system.ssd_path.parent
        root = parse_xml(system.ssd_path)
        by_name = {r.component: r for r in replacements}
        infos, _ = read_fmu_infos(swapped)  # all readable: the swap checked them
        files: dict[str, bytes] = {}
        dropped = set()
        changed: set[tuple[str, str]] = set()
        for element in root.iterfind("ssd:System/ssd:Elements/ssd:Component", NAMESPACES):
            name = element.get("name", "")
            replacement = by_name.get(name)
            if replacement is not None:
                dropped.add(element.get("source", ""))
                own = _rewrite_component(element, replacement, swapped, infos[name], ssd_dir, files)
                changed |= {(name, connector) for connector in own}
                fmu_info = infos[name]
                units = [fmu_info.unit_of(fmu_info.variables[c]) for c in sorted(own)]
                _define_units(root, [u for u in units if u is not None and u.name in fmu_info.units])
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
            if {
                (connection.get(f"{e}Element"), connection.get(f"{e}Connector")) for e in ("start", "end")
            } & changed:
                _transform(connection, swapped, infos, set(by_name))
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
