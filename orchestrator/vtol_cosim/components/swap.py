"""Swap a component's FMU for another: checked against the component's contract, then a new System.

`replace_components(system, replacements)` is a function from a read System to a new one: the
replaced component flies the given FMU (any co-simulation FMU of FMI 1.0, 2.0 or 3.0), its
connectors, connections, parameter bindings and event-time parameters renamed where the
replacement's names differ (`Replacement.names`), and the contract's names and units of its
outputs and parameters kept (`Component.contract_names`): its results are recorded, and its
parameters set, by the contract's names. Before anything else it checks the replacement against
what the system asks of that component (`contract_problems`): every connector the system wires to
it (or the names map names), by name, causality, type and unit (converted as SSP converts them,
from the connector's unit to the FMU's: an error where they cannot convert), and every parameter
the system's bindings give it, with its unit. Each mismatch is one Problem; any of them, or an
FMU that cannot be used at all, refuses the swap (ContractMismatch, a ValidationError: exit 2),
so nothing flies.
"""

from __future__ import annotations

import dataclasses
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from vtol_cosim.errors import ConfigurationError, Problem, ValidationError
from vtol_cosim.plan.checks import named_conversion
from vtol_cosim.plan.model_description import FmuInfo, read_fmu_info
from vtol_cosim.plan.units import IDENTITY, UnitMismatch, conversion
from vtol_cosim.ssp.reader import (
    Component,
    Connection,
    Connector,
    ContractName,
    ParameterBinding,
    ParameterValue,
    System,
    Unit,
)


@dataclass(frozen=True)
class Replacement:
    """Component `component` flies `fmu`; `names` maps the contract's names to the FMU's own."""

    component: str
    fmu: Path
    names: tuple[tuple[str, str], ...] = ()

    def fmu_name(self, name: str) -> str:
        """The replacement's name for the contract's variable `name`."""
        return dict(self.names).get(name, name)

    @property
    def element(self) -> str:
        return f"--replace {self.component}"


ReplaceSpec = Mapping[str, "str | Path | Replacement | tuple[str | Path, Mapping[str, str]]"]


def _replacement(component: str, value: object) -> Replacement:
    """One value of `replace={...}`: a path, (path, {contract name: the FMU's}), or a Replacement."""
    if isinstance(value, Replacement):
        return value
    if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], Mapping):
        return Replacement(component, Path(value[0]), tuple((str(k), str(v)) for k, v in value[1].items()))
    if isinstance(value, (str, Path)):
        return Replacement(component, Path(value))
    raise ConfigurationError(
        f"expected a path to an FMU or (path, {{name: yours}}), not {value!r}", element=f"replace {component}"
    )


def as_replacements(replace: ReplaceSpec | Iterable[Replacement]) -> tuple[Replacement, ...]:
    """`{"Controller": path}`, `{"Controller": (path, {"theta": "pitch"})}` or Replacements as
    Replacements, each FMU path made absolute."""
    if isinstance(replace, Mapping):
        items = [_replacement(str(name), value) for name, value in replace.items()]
    else:
        items = list(replace)
        if not all(isinstance(item, Replacement) for item in items):
            raise ConfigurationError(
                'expected {"COMPONENT": path} or {"COMPONENT": (path, {name: yours})}', element="replace"
            )
    out = [dataclasses.replace(item, fmu=Path(item.fmu).expanduser().absolute()) for item in items]
    names = [r.component for r in out]
    twice = next((n for k, n in enumerate(names) if n in names[:k]), None)
    if twice is not None:
        raise ConfigurationError(f"{twice} is replaced twice", element=f"--replace {twice}")
    for replacement in out:
        _check_names(replacement)
    return tuple(out)


def _check_names(replacement: Replacement) -> None:
    """A names map is one to one: no contract name mapped twice, no name of yours given for two."""
    for side, other, what in ((0, 1, "is mapped twice"), (1, 0, "stands for two of the contract's names")):
        seen: dict[str, str] = {}
        for pair in replacement.names:
            if pair[side] in seen:
                raise ConfigurationError(
                    f"{pair[side]} {what} ({seen[pair[side]]} and {pair[other]})",
                    element=f"--replace-map {replacement.component}",
                )
            seen[pair[side]] = pair[other]


_MISSING = re.compile(r" has no (input|output|parameter|Real parameter) ")


class ContractMismatch(ValidationError):
    """Replacements that cannot fly: one line naming every FMU that cannot be used (no such file, not
    a co-simulation FMU, no such component) and every mismatch with a contract, by --replace."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = list(problems)
        groups: dict[str | None, list[Problem]] = {}
        for problem in self.problems:
            groups.setdefault(problem.element, []).append(problem)
        (first, items), *others = groups.items()  # the error's element names the first
        texts = [_group_text(items), *(f"{element}: {_group_text(more)}" for element, more in others)]
        missing = any(_MISSING.search(p.message) for p in self.problems)
        self.hint = "--replace-map NAME=YOURS where your FMU calls a variable otherwise" if missing else ""
        ConfigurationError.__init__(
            self, "; ".join(texts) + (f" ({self.hint})" if missing else ""), element=first
        )


def _group_text(problems: list[Problem]) -> str:
    """One replacement's problems: those that stop the check (no variable), then its mismatches."""
    texts = [p.message for p in problems if p.variable is None]
    mismatches = [p.message for p in problems if p.variable is not None]
    if mismatches:
        count = len(mismatches)
        texts.append(
            f"does not fit the contract ({count} mismatch{'es' if count > 1 else ''}): "
            + "; ".join(mismatches)
        )
    return "; ".join(texts)


def _a(word: str) -> str:
    return f"an {word}" if word[:1].lower() in "aeiou" else f"a {word}"


def _wired(system: System, component: str, connector: str) -> list[str]:
    """The other ends of the connections of `component.connector`."""
    full = f"{component}.{connector}"
    return [c.start for c in system.connections if c.end == full] + [
        c.end for c in system.connections if c.start == full
    ]


def bound_parameters(component: Component) -> list[tuple[str, ParameterValue, ParameterBinding]]:
    """(name, value, binding) of every value the component's parameter bindings give it."""
    bound = []
    for binding in component.parameter_bindings:
        for value in binding.values:
            if binding.prefix and not value.name.startswith(binding.prefix):
                continue
            bound.append((value.name[len(binding.prefix) :], value, binding))
    return bound


def contract_problems(
    system: System, replacement: Replacement, info: FmuInfo, parameters: Iterable[str] = ()
) -> list[Problem]:
    """Every way the FMU `info` describes fails what `system` asks of `replacement.component`;
    `parameters`: other names the names map may hold (the contract's parameters, for the kit)."""
    component = system.component(replacement.component)
    assert component is not None
    problems: list[Problem] = []
    fmu = info.path.name

    def problem(message: str, variable: str) -> None:
        problems.append(Problem(message, None, replacement.element, f"{replacement.component}.{variable}"))

    mapped = dict(replacement.names)
    for connector in component.connectors:
        peers = _wired(system, component.name, connector.name)
        if not peers and connector.name not in mapped:
            continue  # recorded only: kept where the FMU has it alike
        name = replacement.fmu_name(connector.name)
        shown = name if name == connector.name else f"{name} (for {connector.name})"
        role = f"{connector.kind} {shown}" + (f" [{connector.unit}]" if connector.unit else "")
        wired = (
            f"wired {'from' if connector.kind == 'input' else 'to'} {', '.join(peers)}" if peers else "mapped"
        )
        variable = info.variables.get(name)
        if variable is None:
            problem(f"{fmu} has no {role}, {wired}", name)
            continue
        if variable.causality != connector.kind:
            problem(
                f"{name} is {_a(variable.causality)} in {fmu}; the contract needs {_a(connector.kind)}", name
            )
        type_name = info.variable_type(variable)
        if type_name != connector.type_name:
            problem(f"{name} is {type_name} in {fmu}; the contract needs {connector.type_name}", name)
            continue
        if type_name == "Real" and connector.unit is not None:
            try:
                named_conversion(system.unit(connector.unit) or Unit(connector.unit), info.unit_of(variable))
            except UnitMismatch as error:
                problem(f"{name}: {error} (contract unit to {fmu}'s)", name)
    for name, value, binding in bound_parameters(component):
        own = replacement.fmu_name(name)
        variable = info.variables.get(own)
        place = Path(binding.place).name if binding.source is not None else "an inline parameter set"
        if variable is None:
            problem(f"{fmu} has no parameter {own}, which {place} binds", own)
        elif info.why_not_settable(own) is not None:
            problem(f"{own} {info.why_not_settable(own)} in {fmu}, but {place} binds it", own)
        elif info.variable_type(variable) != value.type_name:
            problem(
                f"{own} is {info.variable_type(variable)} in {fmu}; {place} binds {_a(value.type_name)}", own
            )
        elif value.type_name == "Real" and value.unit is not None:
            given = next((u for u in binding.units if u.name == value.unit), None) or system.unit(value.unit)
            try:
                named_conversion(given or Unit(value.unit), info.unit_of(variable))
            except UnitMismatch as error:
                problem(f"{own}: {error} ({place}'s unit to {fmu}'s)", own)
    known = {c.name for c in component.connectors} | {n for n, _, _ in bound_parameters(component)}
    known |= set(parameters)
    for name, own in replacement.names:
        if name not in known | set(component.event_parameters):
            problem(
                f"--replace-map {name}={own}: {component.name} has no connector or bound parameter {name}",
                own,
            )
    for name in component.event_parameters:
        own = replacement.fmu_name(name)
        variable = info.variables.get(own)
        if variable is None or variable.causality != "parameter" or info.variable_type(variable) != "Real":
            problem(f"{fmu} has no Real parameter {own}: it is an event time of {component.name}", own)
    outputs = info.by_causality("output")
    names = _contract_names(system, component, replacement, info)
    recorded = {n.name: n.variable for n in names if n.variable in {v.name for v in outputs}}
    for variable in outputs:
        yours = recorded.get(variable.name)
        if yours is not None and yours != variable.name and variable.name not in recorded.values():
            problem(
                f"{fmu}'s own output {variable.name} would be recorded as {component.name}."
                f"{variable.name}, the contract's name for your {yours}",
                variable.name,
            )
    return problems


def _fits(system: System, connector: Connector, info: FmuInfo, name: str) -> bool:
    """Whether the FMU's variable `name` can stand for `connector`: causality, type, a unit that converts."""
    variable = info.variables.get(name)
    if variable is None or variable.causality != connector.kind:
        return False
    if info.variable_type(variable) != connector.type_name:
        return False
    if connector.unit is None or connector.type_name != "Real":
        return True
    try:
        named_conversion(system.unit(connector.unit) or Unit(connector.unit), info.unit_of(variable))
    except UnitMismatch:
        return False
    return True


def our_fmu(component: Component) -> FmuInfo | None:
    """The modelDescription of the FMU the system had in the component's place (None: unreadable)."""
    try:
        return read_fmu_info(component.fmu_path)
    except ConfigurationError:
        return None


def _contract_names(
    system: System, component: Component, replacement: Replacement, info: FmuInfo
) -> tuple[ContractName, ...]:
    """The replacement's outputs and parameters that stand for the contract's under other names or
    units: recorded and set under the contract's names, in its units (ours, for parameters)."""
    named = []
    for connector in component.connectors:
        name = replacement.fmu_name(connector.name)
        if connector.kind != "output" or not _fits(system, connector, info, name):
            continue
        unit = info.unit_of(info.variables[name])
        if name != connector.name or (connector.unit and unit is not None and unit.name != connector.unit):
            named.append(ContractName(name, connector.name, connector.unit))
    ours = our_fmu(component)
    if ours is None:
        return tuple(named)
    for parameter in ours.by_causality("parameter"):
        name = replacement.fmu_name(parameter.name)
        variable = info.variables.get(name)
        if variable is None or variable.causality != "parameter":
            continue
        real = info.variable_type(variable) == "Real"
        given_in = _parameter_unit(ours.unit_of(parameter), info.unit_of(variable)) if real else None
        if name != parameter.name or given_in is not None:
            named.append(ContractName(name, parameter.name, given_in))
    return tuple(named)


def _parameter_unit(ours: Unit | None, theirs: Unit | None) -> str | None:
    """Our parameter's unit where a value in it is not the same number in theirs (a conversion, or
    none: then a value given by the contract's name is refused), else None."""
    if ours is None or theirs is None or ours.name == theirs.name:
        return None
    try:
        return None if conversion(ours, theirs) == IDENTITY else ours.name
    except UnitMismatch:
        return ours.name


def _renamed_component(
    system: System, component: Component, replacement: Replacement, info: FmuInfo
) -> Component:
    """The component flying the replacement, under the replacement's names; connectors the system
    does not wire and the FMU does not have (or has otherwise) are left out. Its outputs are
    recorded under the contract's names and units (`contract_names`)."""
    connectors = [
        dataclasses.replace(connector, name=replacement.fmu_name(connector.name))
        for connector in component.connectors
        if _fits(system, connector, info, replacement.fmu_name(connector.name))
    ]
    bindings = tuple(
        dataclasses.replace(
            binding,
            values=tuple(
                dataclasses.replace(
                    value, name=binding.prefix + replacement.fmu_name(value.name[len(binding.prefix) :])
                )
                if value.name.startswith(binding.prefix)
                else value
                for value in binding.values
            ),
        )
        for binding in component.parameter_bindings
    )
    return dataclasses.replace(
        component,
        source=str(replacement.fmu),
        fmu_path=replacement.fmu,
        connectors=tuple(connectors),
        parameter_bindings=bindings,
        event_parameters=tuple(replacement.fmu_name(n) for n in component.event_parameters),
        step_cost=None,  # the SSD's figure is our FMU's
        contract_names=_contract_names(system, component, replacement, info),
    )


def _renamed_connection(connection: Connection, replacements: dict[str, Replacement]) -> Connection:
    start, end = replacements.get(connection.start_element), replacements.get(connection.end_element)
    return dataclasses.replace(
        connection,
        start_connector=start.fmu_name(connection.start_connector) if start else connection.start_connector,
        end_connector=end.fmu_name(connection.end_connector) if end else connection.end_connector,
    )


def replace_components(system: System, replace: ReplaceSpec | Iterable[Replacement]) -> System:
    """`system` with each replaced component flying its replacement; ValidationError listing every
    mismatch with a contract (or an unknown component, an FMU that cannot be read) if any."""
    replacements = as_replacements(replace)
    if not replacements:
        return system
    problems: list[Problem] = []
    infos: dict[str, FmuInfo] = {}
    known = ", ".join(c.name for c in system.components)
    for replacement in replacements:
        component = system.component(replacement.component)
        if component is None:
            message = f"no component {replacement.component} to replace (components: {known})"
            problems.append(Problem(message, element=replacement.element))
            continue
        if replacement.fmu.is_dir():
            message = f"{replacement.fmu} is a folder, not an FMU file (a zip archive, .fmu)"
            problems.append(Problem(message, element=replacement.element))
            continue
        try:
            infos[replacement.component] = read_fmu_info(replacement.fmu)
        except ConfigurationError as error:
            problems.append(Problem(str(error), element=replacement.element))
            continue
        ours = our_fmu(component)
        parameters = [] if ours is None else [v.name for v in ours.by_causality("parameter")]
        problems += contract_problems(system, replacement, infos[replacement.component], parameters)
    if problems:
        raise ContractMismatch(problems)
    by_name = {r.component: r for r in replacements}
    return dataclasses.replace(
        system,
        components=tuple(
            _renamed_component(system, c, by_name[c.name], infos[c.name]) if c.name in by_name else c
            for c in system.components
        ),
        connections=tuple(_renamed_connection(c, by_name) for c in system.connections),
    )
