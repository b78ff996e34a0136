"""Fly a small test bench through our own master: the FMU under test, ours around it, values bound.

A bench is a few components, their connections and the values bound to them (parameters and the
start values of unconnected inputs, in the contract's units). `fly` writes it as an SSP 1.0 SSD
in a private folder and runs it with `run_scenario` (nothing written), so any FMU the master
runs can be tested: FMI 1.0, 2.0 or 3.0, under its own names and units. The FMU under test is
addressed by the contract's names (`Candidate`): its names map and its units convert both ways.
"""

from __future__ import annotations

import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from vtol_cosim.components.contract import Contract, Parameter, Port
from vtol_cosim.components.swap import Replacement
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.model_description import FmuInfo, read_fmu_info
from vtol_cosim.plan.units import conversion
from vtol_cosim.ssp.reader import BASE_UNITS, Unit

_NAMESPACES = (
    'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
    'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
    'xmlns:vc="https://github.com/vtol-cosim/ssp-annotations"'
)


@dataclass(frozen=True)
class Candidate:
    """The FMU under test in the role of `contract.component`, with its names map."""

    replacement: Replacement
    contract: Contract

    @property
    def role(self) -> str:
        return self.contract.component

    def name(self, contract_name: str) -> str:
        return self.replacement.fmu_name(contract_name)

    def unit(self, contract_name: str) -> str | None:
        """The contract's unit of a connector or parameter (None: none, or no such name)."""
        ports: list[Port | Parameter] = [
            *self.contract.inputs,
            *self.contract.outputs,
            *self.contract.parameters,
        ]
        return next((p.unit for p in ports if p.name == contract_name), None)


@dataclass(frozen=True)
class Member:
    """One component of a bench: its FMU, the values bound to it (name -> value) with their units."""

    name: str
    fmu: Path
    values: dict[str, float | bool | int] = field(default_factory=dict)
    units: dict[str, str | None] = field(default_factory=dict)
    events: tuple[str, ...] = ()


def _unit_xml(unit: Unit) -> str:
    exponents = " ".join(f'{b}="{e}"' for b, e in zip(BASE_UNITS, unit.exponents) if e)
    return (
        f'<ssc:Unit name={quoteattr(unit.name)}><ssc:BaseUnit {exponents} factor="{unit.factor!r}" '
        f'offset="{unit.offset!r}"/></ssc:Unit>'
    )


def _value_xml(name: str, value: float | bool | int, unit: str | None) -> str:
    if isinstance(value, bool):
        typed = f'<ssv:Boolean value="{str(value).lower()}"/>'
    elif isinstance(value, int):
        typed = f'<ssv:Integer value="{value}"/>'
    else:
        shown = f" unit={quoteattr(unit)}" if unit else ""
        typed = f'<ssv:Real value="{float(value)!r}"{shown}/>'
    return f"<ssv:Parameter name={quoteattr(name)}>{typed}</ssv:Parameter>"


def _ssd(members: list[Member], infos: dict[str, FmuInfo], connections: list[tuple[str, str]]) -> str:
    ends: dict[str, list[tuple[str, str]]] = {m.name: [] for m in members}
    for start, end in connections:
        for full, kind in ((start, "output"), (end, "input")):
            component, variable = full.split(".", 1)
            if (variable, kind) not in ends[component]:
                ends[component].append((variable, kind))
    units: dict[str, Unit] = {}
    parts = []
    for member in members:
        info = infos[member.name]
        units.update(info.units)
        connectors = []
        for variable, kind in ends[member.name]:
            fmu_variable = info.variables[variable]
            type_name = info.variable_type(fmu_variable)
            unit = info.unit_of(fmu_variable)
            shown = f" unit={quoteattr(unit.name)}" if unit is not None and type_name == "Real" else ""
            connectors.append(
                f'<ssd:Connector name={quoteattr(variable)} kind="{kind}">'
                f"<ssc:{type_name}{shown}/></ssd:Connector>"
            )
        values = "".join(_value_xml(n, v, member.units.get(n)) for n, v in member.values.items())
        bindings = (
            "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            f'<ssv:ParameterSet version="1.0" name="kit"><ssv:Parameters>{values}</ssv:Parameters>'
            "</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
            if values
            else ""
        )
        events = (
            '<ssd:Annotations><ssc:Annotation type="org.vtol-cosim">'
            f"<vc:EventTimes parameters={quoteattr(' '.join(member.events))}/>"
            "</ssc:Annotation></ssd:Annotations>"
            if member.events
            else ""
        )
        connectors_xml = f"<ssd:Connectors>{''.join(connectors)}</ssd:Connectors>" if connectors else ""
        parts.append(
            f'<ssd:Component name={quoteattr(member.name)} source="resources/{member.name}.fmu">'
            f"{connectors_xml}{bindings}{events}</ssd:Component>"
        )
    wires = "".join(
        f'<ssd:Connection startElement="{s.split(".", 1)[0]}" startConnector={quoteattr(s.split(".", 1)[1])} '
        f'endElement="{e.split(".", 1)[0]}" endConnector={quoteattr(e.split(".", 1)[1])}/>'
        for s, e in connections
    )
    wires_xml = f"<ssd:Connections>{wires}</ssd:Connections>" if wires else ""
    units_xml = f"<ssd:Units>{''.join(_unit_xml(u) for u in units.values())}</ssd:Units>" if units else ""
    return (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<ssd:SystemStructureDescription {_NAMESPACES} '
        f'version="1.0" name="kit"><ssd:System name="bench"><ssd:Elements>{"".join(parts)}</ssd:Elements>'
        f"{wires_xml}</ssd:System>{units_xml}</ssd:SystemStructureDescription>\n"
    )


@dataclass(frozen=True)
class Flown:
    """What a bench recorded, read by the contract's names in the contract's units."""

    time: np.ndarray
    columns: dict[str, np.ndarray]

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def fly(
    members: list[Member],
    connections: list[tuple[str, str]],
    stop: float,
    step: float,
    candidate: Candidate | None = None,
) -> Flown:
    """Run the bench from 0 to `stop` at `step`; the candidate (the member named as its role) is
    given and read under the contract's names: `connections` and `values` use them too."""
    from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario

    def own(full: str) -> str:
        component, variable = full.split(".", 1)
        if candidate is not None and component == candidate.role:
            return f"{component}.{candidate.name(variable)}"
        return full

    renamed = []
    for member in members:
        if candidate is not None and member.name == candidate.role:
            member = Member(
                member.name,
                member.fmu,
                {candidate.name(n): v for n, v in member.values.items()},
                {candidate.name(n): candidate.unit(n) for n in member.values},
                tuple(candidate.name(n) for n in member.events),
            )
        renamed.append(member)
    wires = [(own(s), own(e)) for s, e in connections]
    infos = {m.name: read_fmu_info(m.fmu) for m in renamed}
    if candidate is not None:
        info = infos[candidate.role]
        lacking = [
            n for m in renamed if m.name == candidate.role for n in m.values if n not in info.variables
        ]
        if lacking:
            raise ConfigurationError(
                f"the kit's bench sets {', '.join(lacking)} of {candidate.role}, which {info.path.name} "
                "does not have (--replace-map NAME=YOURS where it calls them otherwise)",
                element=f"--as {candidate.role}",
            )
    with tempfile.TemporaryDirectory(prefix="vtol_kit_") as tmp:
        folder = Path(tmp)
        (folder / "resources").mkdir()
        for member in renamed:
            link = folder / "resources" / f"{member.name}.fmu"
            try:
                link.symlink_to(member.fmu.resolve())
            except OSError:  # no symbolic links here (Windows without the right): a copy
                shutil.copyfile(member.fmu, link)
        (folder / "SystemStructure.ssd").write_text(_ssd(renamed, infos, wires), encoding="utf-8")
        spec = ScenarioSpec(
            folder, stop_time=stop, step_size=step, processes=1, outputs=Outputs(False, False, False, False)
        )
        result = run_scenario(spec).result
    assert result is not None
    columns = {}
    for index, column in enumerate(result.columns):
        component, variable = column.split(".", 1)
        if candidate is not None and component == candidate.role:
            names = {candidate.name(p.name): p.name for p in candidate.contract.outputs}
            contract_name = names.get(variable, variable)
            info = infos[component]
            unit = info.unit_of(info.variables[variable])
            wanted = candidate.unit(contract_name)
            values = result.values[:, index]
            if unit is not None and wanted is not None and unit.name != wanted:
                affine = conversion(unit, _contract_unit(wanted, infos))
                values = affine.factor * values + affine.offset
            columns[f"{component}.{contract_name}"] = values
        else:
            columns[column] = result.values[:, index]
    return Flown(result.time, columns)


def _contract_unit(name: str, infos: dict[str, FmuInfo]) -> Unit:
    """A contract unit's definition, from whichever FMU of the bench defines it."""
    return next((i.units[name] for i in infos.values() if name in i.units), Unit(name))
