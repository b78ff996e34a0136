"""SSP 1.0 systems for the conformance tests, written as the standard's text describes them.

`write` puts an SSD (the system's XML given as text, in the usual namespaces) and any other files
into a folder beside copies of the toy FMUs; `parameters` is what the run plan sets on each FMU,
`routes` the affine map of each flattened connection, `final` the recorded value of a column.
"""

from __future__ import annotations

import shutil
import zipfile
from pathlib import Path

from vtol_cosim.cli import main
from vtol_cosim.master.execution import Execution, TimeGrid
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.checks import connection_map
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.ssp.reader import open_system

NS = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"'
)
TOYS = ("Gain", "Integrator", "Adder", "KilometreIntegrator")
KM = '<ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit>'
CONNECTORS = {
    "Gain": '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
    '<ssd:Connector name="y" kind="output"><ssc:Real unit="m/s"/></ssd:Connector>',
    "Integrator": '<ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>'
    '<ssd:Connector name="x" kind="output"><ssc:Real unit="m"/></ssd:Connector>',
    "Adder": '<ssd:Connector name="u" kind="input"><ssc:Real unit="m"/></ssd:Connector>'
    '<ssd:Connector name="y" kind="output"><ssc:Real unit="m"/></ssd:Connector>',
    "KilometreIntegrator": '<ssd:Connector name="u" kind="input"><ssc:Real unit="m/s"/></ssd:Connector>'
    '<ssd:Connector name="x" kind="output"><ssc:Real unit="km"/></ssd:Connector>',
}


def component(name: str, toy: str, inner: str = "", connectors: str | None = None) -> str:
    """An ssd:Component of a toy FMU with its usual connectors; `inner` (bindings) after them."""
    given = CONNECTORS[toy] if connectors is None else connectors
    return (
        f'<ssd:Component name="{name}" source="{toy}.fmu"><ssd:Connectors>{given}</ssd:Connectors>'
        f"{inner}</ssd:Component>"
    )


def parameter_set(values: dict[str, float], units: str = "", unit: str | None = None) -> str:
    """An ssv:ParameterSet of Real values (each in `unit` when given)."""
    with_unit = f' unit="{unit}"' if unit else ""
    parameters = "".join(
        f'<ssv:Parameter name="{n}"><ssv:Real value="{v!r}"{with_unit}/></ssv:Parameter>'
        for n, v in values.items()
    )
    units_element = f"<ssv:Units>{units}</ssv:Units>" if units else ""
    return (
        f'<ssv:ParameterSet version="1.0" name="set"><ssv:Parameters>{parameters}</ssv:Parameters>'
        f"{units_element}</ssv:ParameterSet>"
    )


def ssv_file(values: dict[str, float], units: str = "", unit: str | None = None) -> str:
    return '<?xml version="1.0" encoding="UTF-8"?>' + parameter_set(values, units, unit).replace(
        "<ssv:ParameterSet ", f"<ssv:ParameterSet {NS} ", 1
    )


def inline(values: dict[str, float], attributes: str = "", mapping: str = "", **options) -> str:
    """One ssd:ParameterBinding with its values inline (and an optional ssd:ParameterMapping)."""
    return (
        f"<ssd:ParameterBinding{attributes}><ssd:ParameterValues>{parameter_set(values, **options)}"
        f"</ssd:ParameterValues>{mapping}</ssd:ParameterBinding>"
    )


def bindings(*binding: str) -> str:
    return f"<ssd:ParameterBindings>{''.join(binding)}</ssd:ParameterBindings>"


def connection(start: str, end: str, inner: str = "", attributes: str = "") -> str:
    """An ssd:Connection `Element.connector` -> `Element.connector` (a bare name: the system's own)."""
    ends = []
    for role, text in (("start", start), ("end", end)):
        element, _, connector = text.rpartition(".")
        ends.append((f'{role}Element="{element}" ' if element else "") + f'{role}Connector="{connector}"')
    return f"<ssd:Connection {' '.join(ends)}{attributes}>{inner}</ssd:Connection>"


def system(name: str, elements: str, connections: str = "", before: str = "") -> str:
    """An ssd:System; `before`: its connectors and bindings (they come before the elements)."""
    wired = f"<ssd:Connections>{connections}</ssd:Connections>" if connections else ""
    return f'<ssd:System name="{name}">{before}<ssd:Elements>{elements}</ssd:Elements>{wired}</ssd:System>'


def write(
    folder: Path, root: str, fmu_dir: Path, units: str = "", files: dict[str, str | bytes] | None = None
) -> Path:
    """`folder` with SystemStructure.ssd (the root system `root`), the toy FMUs and `files`."""
    folder.mkdir(parents=True, exist_ok=True)
    for toy in TOYS:
        shutil.copy(fmu_dir / f"{toy}.fmu", folder / f"{toy}.fmu")
    units_element = f"<ssd:Units>{units}</ssd:Units>" if units else ""
    (folder / "SystemStructure.ssd").write_text(
        f'<?xml version="1.0" encoding="UTF-8"?><ssd:SystemStructureDescription {NS} version="1.0" '
        f'name="conformance">{root}{units_element}'
        '<ssd:DefaultExperiment startTime="0" stopTime="0.2"/></ssd:SystemStructureDescription>',
        encoding="utf-8",
    )
    for name, text in (files or {}).items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text, encoding="utf-8")
    return folder


def with_entry(fmu: Path, entry: str, data: str) -> None:
    """Add file `entry` to the FMU zip `fmu` (as a tool ships parameter sets inside an FMU)."""
    with zipfile.ZipFile(fmu, "a") as zf:
        zf.writestr(entry, data)


def without_unit(fmu: Path, unit: str) -> None:
    """Rewrite the FMU's modelDescription.xml with every `unit="<unit>"` removed."""
    with zipfile.ZipFile(fmu) as zf:
        contents = {i.filename: zf.read(i) for i in zf.infolist()}
    text = contents["modelDescription.xml"].decode()
    contents["modelDescription.xml"] = text.replace(f' unit="{unit}"', "").encode()
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in contents.items():
            zf.writestr(name, data)


def parameters(folder: Path) -> dict[str, float | int | bool | str]:
    """`Component.variable` -> the value the run plan sets before initialisation."""
    with open_system(folder) as read:
        plan = make_plan(read)
        return {f"{c.name}.{n}": v for c in plan.components for n, v in c.parameters}


def routes(folder: Path) -> dict[str, tuple[float, float]]:
    """`start -> end` -> (factor, offset) of each flattened connection's map."""
    with open_system(folder) as read:
        plan = make_plan(read)
        infos = {c.name: c.info for c in plan.components}
        return {
            f"{c.start} -> {c.end}": (
                connection_map(read, c, infos).factor,
                connection_map(read, c, infos).offset,
            )
            for c in read.connections
        }


def final(folder: Path, column: str, stop: float = 0.2, step: float = 0.1) -> float:
    """The value of `column` recorded at `stop`."""
    with open_system(folder) as read:
        sink = MemorySink()
        Execution(make_plan(read), TimeGrid(0.0, stop, step), "jacobi", [sink]).run()
        return float(sink.result()[column][-1])


def exit_codes(folder: Path, out: Path) -> tuple[int, int]:
    """(validate's exit code, run's exit code) for the system in `folder`."""
    return main(["validate", str(folder)]), main(["run", str(folder), "--out", str(out)])
