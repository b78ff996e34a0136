"""Small SSDs of toy FMUs, written from compact descriptions, for the master's tests."""

from __future__ import annotations

import shutil
from dataclasses import dataclass, field
from pathlib import Path

HEADER = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"
    xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"
    xmlns:vc="https://github.com/vtol-cosim/ssp-annotations" version="1.0" name="{name}">
  <ssd:System name="{name}">
    <ssd:Elements>
"""


@dataclass(frozen=True)
class Toy:
    """A component: its name, the toy FMU it instantiates, its connectors and its parameter values."""

    name: str
    fmu: str
    connectors: tuple[tuple[str, str, str | None], ...]  # (name, kind, unit)
    parameters: dict[str, float] = field(default_factory=dict)
    ssv: str | None = None  # source URI of a parameter set file instead of inline values
    prefix: str = ""  # SSP 1.0 §5.3.3: prepended to the names of the set
    events: str | None = None  # vtol-cosim annotation: names of event-time parameters


@dataclass(frozen=True)
class Link:
    start: str
    end: str
    factor: float | None = None
    offset: float | None = None
    suppress: bool = False


def _component(toy: Toy) -> str:
    lines = [f'      <ssd:Component name="{toy.name}" source="{toy.fmu}.fmu">', "        <ssd:Connectors>"]
    for name, kind, unit in toy.connectors:
        typed = f'<ssc:Real unit="{unit}"/>' if unit else "<ssc:Real/>"
        lines.append(f'          <ssd:Connector name="{name}" kind="{kind}">{typed}</ssd:Connector>')
    lines.append("        </ssd:Connectors>")
    if toy.ssv or toy.parameters:
        prefix = f' prefix="{toy.prefix}"' if toy.prefix else ""
        lines.append("        <ssd:ParameterBindings>")
        if toy.ssv:
            lines.append(f'          <ssd:ParameterBinding source="{toy.ssv}"{prefix}/>')
        else:
            lines.append(f"          <ssd:ParameterBinding{prefix}><ssd:ParameterValues>")
            lines.append(f'            <ssv:ParameterSet version="1.0" name="{toy.name}"><ssv:Parameters>')
            for key, value in toy.parameters.items():
                lines.append(
                    f'              <ssv:Parameter name="{key}"><ssv:Real value="{value!r}"/></ssv:Parameter>'
                )
            lines.append("            </ssv:Parameters></ssv:ParameterSet>")
            lines.append("          </ssd:ParameterValues></ssd:ParameterBinding>")
        lines.append("        </ssd:ParameterBindings>")
    if toy.events:
        lines.append(
            '        <ssd:Annotations><ssc:Annotation type="org.vtol-cosim">'
            f'<vc:EventTimes parameters="{toy.events}"/></ssc:Annotation></ssd:Annotations>'
        )
    lines.append("      </ssd:Component>")
    return "\n".join(lines) + "\n"


def _link(link: Link) -> str:
    (se, sc), (ee, ec) = link.start.split("."), link.end.split(".")
    suppress = ' suppressUnitConversion="true"' if link.suppress else ""
    text = (
        f'      <ssd:Connection startElement="{se}" startConnector="{sc}" endElement="{ee}" '
        f'endConnector="{ec}"{suppress}'
    )
    if link.factor is None and link.offset is None:
        return text + "/>\n"
    return (
        text + f'><ssc:LinearTransformation factor="{link.factor if link.factor is not None else 1.0!r}" '
        f'offset="{link.offset if link.offset is not None else 0.0!r}"/></ssd:Connection>\n'
    )


def write_system(
    folder: Path,
    toys: list[Toy],
    links: list[Link],
    *,
    stop: float = 1.0,
    step: float = 0.1,
    units: str = "",
    fmu_dir: Path | None = None,
    name: str = "toy",
) -> Path:
    """Write `folder/SystemStructure.ssd` (copying the toy FMUs from `fmu_dir`) and return the folder."""
    folder.mkdir(parents=True, exist_ok=True)
    if fmu_dir is not None:
        for toy in toys:
            shutil.copy(fmu_dir / f"{toy.fmu}.fmu", folder / f"{toy.fmu}.fmu")
    text = HEADER.format(name=name) + "".join(_component(t) for t in toys) + "    </ssd:Elements>\n"
    if links:
        text += (
            "    <ssd:Connections>\n" + "".join(_link(link) for link in links) + "    </ssd:Connections>\n"
        )
    text += "  </ssd:System>\n"
    if units:
        text += f"  <ssd:Units>\n{units}  </ssd:Units>\n"
    text += (
        f'  <ssd:DefaultExperiment startTime="0" stopTime="{stop!r}"><ssd:Annotations>'
        '<ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>'
        f'<osp:FixedStepAlgorithm baseStepSize="{step!r}"/></osp:Algorithm></ssc:Annotation>'
        "</ssd:Annotations></ssd:DefaultExperiment>\n</ssd:SystemStructureDescription>\n"
    )
    (folder / "SystemStructure.ssd").write_text(text, encoding="utf-8")
    return folder


def gain(name: str = "G", **parameters: float) -> Toy:
    return Toy(name, "Gain", (("u", "input", "m"), ("y", "output", "m/s")), parameters)


def integrator(name: str = "I", **parameters: float) -> Toy:
    return Toy(name, "Integrator", (("u", "input", "m/s"), ("x", "output", "m")), parameters)


def write_decay(folder: Path, fmu_dir: Path, *, stop: float = 1.0, step: float = 0.1) -> Path:
    """The loop x' = -x from x0 = 1 (Integrator I fed back through Gain G, k = -1), as `write_system`."""
    toys = [gain(k=-1.0), integrator(x0=1.0)]
    return write_system(
        folder, toys, [Link("I.x", "G.u"), Link("G.y", "I.u")], stop=stop, step=step, fmu_dir=fmu_dir
    )
