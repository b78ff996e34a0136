"""FMUs edited from our own: the same binary with a modelDescription whose names or units differ.

pythonfmu's binary moves values by value reference, so renaming a variable in modelDescription.xml
gives a working FMU that calls the variable otherwise; declaring another unit changes what the
master converts. Used to test the swap's contract check and its --replace-map.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

from lxml import etree


def edited_fmu(
    source: Path,
    dest: Path,
    renames: dict[str, str] | None = None,
    units: dict[str, str] | None = None,
    causality: dict[str, str] | None = None,
    unit_definitions: str = "",
    drop: tuple[str, ...] = (),
    types: dict[str, str] | None = None,
    model_exchange: bool = False,
) -> Path:
    """`source` copied to `dest` with its FMI 2.0 modelDescription edited: variables renamed, their
    unit changed, their causality changed, their type changed (`types`: a Real to Integer), `<Unit>`
    elements added, variables dropped (those must be unconnected parameters: ModelStructure indices
    are not rewritten); with `model_exchange`, its interface is model exchange instead."""
    with zipfile.ZipFile(source) as zin:
        root = etree.fromstring(zin.read("modelDescription.xml"))
        if model_exchange:
            interface = root.find("CoSimulation")
            root.replace(
                interface, etree.Element("ModelExchange", modelIdentifier=interface.get("modelIdentifier"))
            )
        for variable in root.iter("ScalarVariable"):
            name = variable.get("name")
            if name in (types or {}):
                variable[0].tag = types[name]
                variable[0].attrib.pop("unit", None)
            if name in (causality or {}):
                variable.set("causality", causality[name])
            if name in (units or {}):
                variable[0].set("unit", units[name])
            if name in (renames or {}):
                variable.set("name", renames[name])
        for name in drop:
            found = root.find(f"ModelVariables/ScalarVariable[@name='{name}']")
            found.getparent().remove(found)
        if unit_definitions:
            definitions = root.find("UnitDefinitions")
            for unit in etree.fromstring(f"<U>{unit_definitions}</U>"):
                definitions.append(unit)
        description = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
        with zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
            for item in zin.infolist():
                data = description if item.filename == "modelDescription.xml" else zin.read(item)
                zout.writestr(item, data)
    return dest
