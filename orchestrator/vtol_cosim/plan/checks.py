"""Check a configuration against the FMUs' model descriptions and report ALL problems with places.

`check_system` never stops at the first problem: it returns every one it finds, errors and
warnings, each naming its file, element (with its line) and variable. The resolvers used here
(`parameter_values`, `connection_map`) are the same ones the run plan uses, so what validates is
what runs.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass

from fmpy.model_description import ModelVariable

from vtol_cosim.errors import ConfigurationError, Problem, ValidationError
from vtol_cosim.plan.arrays import with_structural_values  # FMI 3.0 arrays sized by bindings (issue 25)
from vtol_cosim.plan.mappings import chained, connection_table, items, refusal
from vtol_cosim.plan.model_description import INTEGER_RANGES, FmuInfo, chosen_interface, read_fmu_info
from vtol_cosim.plan.units import IDENTITY, Affine, UnitMismatch, conversion
from vtol_cosim.ssp.reader import (
    INT32,
    BoundValue,
    Component,
    Connection,
    Connector,
    LinearTransformation,
    MappingTransformation,
    ParameterBinding,
    ParameterValue,
    System,
    Transformation,
    Unit,
    Value,
)

__all__ = ["Override", "Problem", "check_system", "parameter_values", "require_valid"]

OverrideValue = str | float | int | bool


@dataclass(frozen=True)
class Override:
    """A parameter value given on top of the SSD and .ssv files: `Component.parameter=value`."""

    component: str
    parameter: str
    value: OverrideValue
    given_as: str | None = None  # how the user gave it, for messages (default `--set Component.parameter`)

    @classmethod
    def parse(cls, text: str) -> Override:
        name, sep, value = text.partition("=")
        component, dot, parameter = name.strip().partition(".")
        if not sep or not dot or not component or not parameter.strip() or not value.strip():
            raise ConfigurationError(f"--set {text!r}: expected Component.parameter=value")
        return cls(component, parameter.strip(), value.strip())

    @classmethod
    def parse_all(cls, texts: list[str] | tuple[str, ...]) -> tuple[Override, ...]:
        """`--set` given many times: a parameter set twice to different values is refused (the
        last would otherwise win silently); the same value twice is one setting."""
        overrides: dict[str, Override] = {}
        for text in texts:
            override = cls.parse(text)
            earlier = overrides.setdefault(override.name, override)
            if earlier.value != override.value:
                raise ConfigurationError(
                    f"given twice, as {earlier.value!r} and {override.value!r}: give it once",
                    element=f"--set {override.name}",
                )
        return tuple(overrides.values())

    @property
    def name(self) -> str:
        return f"{self.component}.{self.parameter}"

    def variable_of(self, component: str) -> str | None:
        """The variable of `component` this override names, or None: `Sub.G.k` is k of the nested
        component `Sub.G` (hierarchical names, SSP 1.0 §5.2.3), `G.k` is k of G."""
        head = f"{component}."
        return self.name[len(head) :] if self.name.startswith(head) else None

    @property
    def element(self) -> str:
        return self.given_as or f"--set {self.name}"


def _a(word: str) -> str:
    """`a parameter`, `an output`."""
    return f"an {word}" if word[:1].lower() in "aeiou" else f"a {word}"


def _line(line: int | None) -> str:
    return "" if line is None else f" (line {line})"


def component_element(component: Component) -> str:
    return f"ssd:Component '{component.name}'{_line(component.line)}"


def connector_element(component: Component, connector: Connector) -> str:
    return f"ssd:Connector '{component.name}.{connector.name}'{_line(connector.line)}"


def connection_element(connection: Connection) -> str:
    return f"ssd:Connection {connection.start} -> {connection.end}{_line(connection.line)}"


def parameter_element(parameter: ParameterValue) -> str:
    return f"ssv:Parameter '{parameter.name}'{_line(parameter.line)}"


def read_fmu_infos(system: System) -> tuple[dict[str, FmuInfo], list[Problem]]:
    """The model description of every component whose FMU can be read, and problems for the others."""
    infos: dict[str, FmuInfo] = {}
    problems: list[Problem] = []
    for component in system.components:
        try:
            infos[component.name] = with_structural_values(component, read_fmu_info(component.fmu_path))
        except ConfigurationError as error:
            problems.append(
                Problem(
                    system.display(str(error)),
                    system.display(system.ssd_path),
                    component_element(component),
                )
            )
    return infos, problems


def coerce(value: OverrideValue, type_name: str) -> float | int | bool | str:
    """A value as the FMU variable's type; ValueError if it does not fit (Integer: 32 bits).

    Text must be written as XML Schema writes numbers: ASCII digits, no `_` (Python's float()
    and int() would also take `1_5` and Arabic-Indic digits as 15)."""
    if type_name in ("Real", "Integer") and isinstance(value, str) and (not value.isascii() or "_" in value):
        raise ValueError(f"{value!r} is not a number (ASCII digits only, no '_')")
    if type_name == "Real":
        if isinstance(value, bool):
            raise ValueError("a boolean is not a Real")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{value!r} is not a number") from None
        if not math.isfinite(number):
            raise ValueError(f"{value!r} is not finite")
        return number
    if type_name == "Integer":
        if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
            raise ValueError(f"{value!r} is not an integer")
        try:
            number = int(value)
        except (TypeError, ValueError, OverflowError):
            raise ValueError(f"{value!r} is not an integer") from None
        if not INT32[0] <= number <= INT32[1]:
            raise ValueError(f"{value!r} does not fit a 32-bit Integer")
        return number
    if type_name == "Boolean":
        if isinstance(value, bool):
            return value
        if str(value).lower() in ("true", "1"):
            return True
        if str(value).lower() in ("false", "0"):
            return False
        raise ValueError(f"{value!r} is not a boolean (true or false)")
    return str(value)


def _bound(text: str | None) -> float | None:
    try:
        return None if text is None else float(text)
    except ValueError:
        return None


def check_range(info: FmuInfo, name: str, value: float | bool | str) -> str | None:
    """Why `value` is outside the variable's min/max in the modelDescription (or, for an FMI 3.0
    integer type, its range), or None."""
    variable = info.variables[name]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    native = info.native_type(variable)
    if native in INTEGER_RANGES and not INTEGER_RANGES[native][0] <= value <= INTEGER_RANGES[native][1]:
        return f"value {value:g} does not fit the FMU's {native}"
    low, high = _bound(variable.min), _bound(variable.max)
    if low is not None and value < low:
        return f"value {value:g} is below the minimum {variable.min} of the FMU"
    if high is not None and value > high:
        return f"value {value:g} is above the maximum {variable.max} of the FMU"
    return None


def _binding_unit(binding: ParameterBinding, system: System, name: str | None) -> Unit | None:
    if name is None:
        return None
    return next((u for u in binding.units if u.name == name), None) or system.unit(name) or Unit(name)


def _not_a_parameter(component: Component, info: FmuInfo, name: str) -> str | None:
    variable = info.variables.get(name)
    if variable is None:
        return None
    if variable.causality != "parameter":
        return f"{component.name}.{name} is {_a(variable.causality)}, not a parameter"
    if variable.variability not in ("fixed", "tunable"):
        return f"{component.name}.{name} is {variable.variability}: it cannot be set"
    return None


def _not_bindable(component: Component, info: FmuInfo, name: str) -> str | None:
    """Why a parameter binding cannot give variable `name` a value, or None if it can.

    SSP 1.0 binds "the FMU's parameters and start values of other variables": whatever FMI lets
    the master set before initialisation (`FmuInfo.why_not_settable`), which is when it sets them.
    """
    refused = info.why_not_settable(name)
    return None if refused is None else f"{component.name}.{name} {refused}: it cannot be bound"


def _no_such_parameter(component: str, info: FmuInfo, name: str) -> str:
    """The message for a parameter the FMU does not have: the closest names it has, or all of them."""
    names = sorted(n for n, v in info.variables.items() if v.causality == "parameter")
    closest = difflib.get_close_matches(name, names, n=4, cutoff=0.6)
    listed = f"closest: {', '.join(closest)}" if closest else f"its parameters: {', '.join(names) or 'none'}"
    return f"{component} has no parameter '{name}' ({listed})"


def _element_variable(component: Component, binding: ParameterBinding, name: str) -> str | None:
    """The FMU variable of `component` a bound value's name reaches, or None if it names another."""
    return binding.variable_of(component.name, name)


def _bound_value(
    binding: ParameterBinding,
    bound: BoundValue,
    system: System,
    info: FmuInfo,
    variable: ModelVariable,
    feed: Connection | None = None,
) -> float | int | bool | str:
    """A bound value in the FMU variable's type and unit, the mapping's transformation applied.

    A Real with a unit goes to the variable's unit first, then through the entry's linear
    transformation ("the specified transformation will be done after any unit conversions", SSP 1.0
    §7.1.1), unless the entry has suppressUnitConversion. A value bound to a system connector
    (`feed`: the way from it to the variable) goes to that connector's unit, through the
    transformation, then the way's conversions and transformations. Raises UnitMismatch or ValueError.
    """
    parameter, entry = bound.parameter, bound.entry
    type_name = info.variable_type(variable)
    transformation = None if entry is None else entry.transformation
    way = () if feed is None else feed.transformations
    why = refusal(way, "Enumeration" if parameter.type_name == "Enumeration" else type_name)
    if why:
        raise ValueError(f"{why}, on the way from {feed.start if feed else ''}")
    if parameter.type_name == "Enumeration":
        return _enumeration_value(chained(way, parameter.value), variable, transformation)
    if parameter.type_name != type_name:
        raise ValueError(f"ssv:{parameter.type_name} given for {_a(type_name)} variable")
    value = parameter.value
    suppressed = entry is not None and entry.suppress_unit_conversion
    given = (
        None
        if type_name != "Real" or parameter.unit is None
        else _binding_unit(binding, system, parameter.unit)
    )
    if feed is None:
        target = info.unit_of(variable)
    else:
        connector = system.system_connector(feed.start)
        target = _connector_unit(system, None if connector is None else connector.connector.unit, given)
    if given is not None and not suppressed:
        value = _value_conversion(given, target)(float(value))
    if isinstance(transformation, LinearTransformation):
        if type_name != "Real":
            raise ValueError(f"ssc:LinearTransformation on {_a(type_name)} value (Real only)")
        value = transformation.factor * float(value) + transformation.offset
    elif transformation is not None:
        if transformation.type_name != type_name:
            raise ValueError(f"ssc:{transformation.type_name}MappingTransformation on {_a(type_name)} value")
        value = transformation(value)
    if feed is not None and type_name == "Real":
        value = _path_map(system, IDENTITY, target, feed, info)(float(value))
    elif feed is not None:
        value = chained(way, value)
    if type_name == "Real" and not math.isfinite(float(value)):
        raise ValueError(f"value is not finite in {variable.unit}")
    return value


def _enumeration_value(name: Value, variable: ModelVariable, transformation: Transformation | None) -> int:
    """The value of item `name` of an Enumeration variable's type: SSP 1.0 §6.2.5, "the actual numeric
    value this value is mapped to at run time will depend on the item mapping of the enumeration
    type of the variables being parameterized". An EnumerationMappingTransformation maps the name
    first, an IntegerMappingTransformation the value then (§4.5.2.3-4). Raises ValueError."""
    if variable.type != "Enumeration":
        raise ValueError(f"ssv:Enumeration given for {_a(variable.type)} variable")
    if isinstance(transformation, MappingTransformation) and transformation.type_name == "Enumeration":
        name = transformation(name)
    numbers = items(variable)
    if name not in numbers:
        raise ValueError(
            f"'{name}' is not an item of the FMU's enumeration ({', '.join(numbers) or 'no items'})"
        )
    value = numbers[str(name)]
    if isinstance(transformation, MappingTransformation) and transformation.type_name == "Integer":
        value = int(transformation(value))
    elif transformation is not None and not (
        isinstance(transformation, MappingTransformation) and transformation.type_name == "Enumeration"
    ):
        raise ValueError("a linear or Boolean transformation on an ssv:Enumeration value")
    return value


def _value_conversion(source: Unit | None, target: Unit | None) -> Affine:
    """The conversion of a bound value in unit `source` to a variable's unit `target`.

    A value in a unit bound to a variable without one: SSP 1.0 gives the value "in the unit"; the
    FMU variable, without a unit, takes it as it is only when the unit is a plain number (no SI
    exponents, factor 1, offset 0); otherwise the binding is refused (UnitMismatch)."""
    if source is not None and target is None:
        plain = source.exponents == (0,) * 8 and source.factor == 1.0 and source.offset == 0.0
        defined = source.name in ("1", "") or not plain
        if not (plain and defined):
            raise UnitMismatch(
                f"value in '{source.name}' for a variable without a unit (the value cannot be converted)"
            )
        return IDENTITY
    return named_conversion(source, target)


def _targets(
    system: System, component: Component, binding: ParameterBinding, bound: BoundValue
) -> list[tuple[str, Connection | None]]:
    """The variables of `component` a bound value reaches: by hierarchical name (no way), and through
    the system connector it names (the way from there)."""
    direct = _element_variable(component, binding, bound.name)
    targets: list[tuple[str, Connection | None]] = [] if direct is None else [(direct, None)]
    connector = system.system_connector(binding.scope + bound.name)
    if connector is not None:
        targets += [(f.end_connector, f) for f in connector.feeds if f.end_element == component.name]
    return targets


def _target_value(
    component: Component,
    info: FmuInfo,
    system: System,
    binding: ParameterBinding,
    bound: BoundValue,
    name: str,
    feed: Connection | None,
    problems: list[Problem],
) -> float | int | bool | str | None:
    """The value a bound value gives variable `name` of the component, or None (a problem appended)."""
    parameter = bound.parameter
    place = {
        "file": system.display(binding.place),
        "element": parameter_element(parameter),
        "variable": f"{component.name}.{name}",
    }
    if bound.entry is not None:
        place["element"] += f" mapped to '{bound.name}' (line {bound.entry.line})"
    if feed is not None:
        place["element"] += f" through {feed.start}"
    variable = info.variables.get(name)
    if variable is None:
        problems.append(
            Problem(
                f"{component.name} has no such variable '{name}': the value is ignored",
                severity="warning",
                **place,
            )
        )
        return None
    refused = _not_bindable(component, info, name)
    if refused:
        problems.append(Problem(refused, **place))
        return None
    try:
        value = _bound_value(binding, bound, system, info, variable, feed)
    except (UnitMismatch, ValueError) as error:
        problems.append(Problem(str(error), **place))
        return None
    out_of_range = check_range(info, name, value)
    if out_of_range:
        problems.append(Problem(out_of_range, **place))
        return None
    return value


def parameter_values(
    component: Component,
    info: FmuInfo,
    system: System,
    overrides: tuple[Override, ...],
    problems: list[Problem],
) -> dict[str, float | int | bool | str]:
    """The values to set on one component: its bindings in order (its own, then those of the systems
    around it: a later one wins), then the overrides. A value reaching a variable through a
    connection from a bound system connector beats one bound to the variable by its name, whatever
    their order: the connection carries the data (SSP 1.0 §5.3.2), as in OMSimulator, whose
    initialisation propagates parameter connections after the start values.

    Values are converted to the FMU's types and units and checked against its min/max; problems
    are appended for anything that does not fit. A binding's name that reaches the component but
    matches no variable is ignored, as SSP 1.0 says ("Otherwise that parameter value is ignored"),
    with a warning (a typo stays visible); an override (`--set`) must name a parameter. Variables
    given nowhere keep the FMU's own start values (not set, not copied here).
    """
    direct: dict[str, float | int | bool | str] = {}
    fed: dict[str, float | int | bool | str] = {}  # through a connected system connector
    for binding in component.parameter_bindings:
        for bound in binding.applied():
            for name, feed in _targets(system, component, binding, bound):
                value = _target_value(component, info, system, binding, bound, name, feed, problems)
                if value is not None:
                    (direct if feed is None else fed)[name] = value
    values = {**direct, **fed}  # a connection is the data flow (SSP 1.0 §5.3.2): it wins
    for override in overrides:
        given = override.variable_of(component.name)
        if given is None:
            continue
        place = {"element": override.element, "variable": override.name}
        parameter = component.variable_of(given)  # a swapped-in FMU's by its contract's name
        if parameter not in info.variables:
            problems.append(Problem(_no_such_parameter(component.name, info, parameter), **place))
            continue
        refused = _not_a_parameter(component, info, parameter)
        if refused:
            problems.append(Problem(refused, **place))
            continue
        variable = info.variables[parameter]
        type_name = info.variable_type(variable)
        try:
            value = coerce(override.value, type_name)
            named = component.contract_name(given)
            if named is not None and type_name == "Real":  # given in the contract's unit
                value = _to_system_unit(system, info, variable, named.unit, back=True)(float(value))
        except (ValueError, UnitMismatch) as error:
            problems.append(Problem(f"bad value for {_a(type_name)} parameter: {error}", **place))
            continue
        out_of_range = check_range(info, parameter, value)
        if out_of_range:
            problems.append(Problem(out_of_range, **place))
            continue
        values[parameter] = value
    return values


def start_value(info: FmuInfo, name: str) -> float | int | bool | str | None:
    """A variable's start value from the modelDescription, typed."""
    variable = info.variables[name]
    if variable.start is None:
        return None
    try:
        return coerce(variable.start, info.variable_type(variable))
    except ValueError:
        return None


def connection_map(system: System, connection: Connection, infos: dict[str, FmuInfo]) -> Affine:
    """The affine map from the start FMU variable to the end FMU variable, units and transformations included.

    FMU output unit -> start connector unit -> for each connection on the way (one, or one per
    system connector passed, `Connection.via`): the unit conversion to the connector it enters
    unless suppressed, then its linear transformation -> end connector unit -> FMU input unit.
    SSP 1.0 §5.3.2: "otherwise the linear transformation is performed in addition to any unit
    conversions", after them (§4.5.2.1: "the value of source is already converted to the target
    unit"). Raises UnitMismatch.
    """
    start_info, end_info = infos[connection.start_element], infos[connection.end_element]
    start_var = start_info.variables[connection.start_connector]
    if start_info.variable_type(start_var) != "Real":
        return IDENTITY
    start_fmu = start_info.unit_of(start_var)
    start_unit = _connector_unit(
        system, _declared_unit(system, connection.start_element, connection.start_connector), start_fmu
    )
    return _path_map(system, named_conversion(start_fmu, start_unit), start_unit, connection, end_info)


def _declared_unit(system: System, element_name: str, connector_name: str) -> str | None:
    """The unit the SSD gives connector `connector_name` of component `element_name` (None: none, or
    no such connector); the component exists once the system is validated (ConfigurationError if not)."""
    component = system.component(element_name)
    if component is None:
        raise ConfigurationError(f"unknown component '{element_name}'", file=system.display(system.ssd_path))
    connector = component.connector(connector_name)
    return None if connector is None else connector.unit


def _connector_unit(system: System, unit: str | None, fallback: Unit | None) -> Unit | None:
    """A connector's unit by name (the SSD's definition), or `fallback` when it gives none."""
    if unit is None:
        return fallback
    if fallback is not None and unit == fallback.name:
        return fallback
    return system.unit(unit) or Unit(unit)


def _path_map(
    system: System, chain: Affine, start_unit: Unit | None, connection: Connection, end_info: FmuInfo
) -> Affine:
    """`chain` followed by the way of `connection` from a value in `start_unit` (its start
    connector's) to its end FMU variable: per connection on the way, the unit conversion unless
    suppressed, then the linear transformation; then the end connector's unit to the FMU's."""
    end_var = end_info.variables[connection.end_connector]
    end_fmu = end_info.unit_of(end_var)
    end_unit = _connector_unit(
        system, _declared_unit(system, connection.end_element, connection.end_connector), end_fmu
    )
    hops = [(connection.transformation, connection.suppress_unit_conversion)]
    units = [start_unit]
    for passage in connection.via:
        units.append(_connector_unit(system, passage.unit, units[-1]))
        hops.append((passage.transformation, passage.suppress_unit_conversion))
    units.append(end_unit)
    for (transformation, suppressed), (before, after) in zip(hops, zip(units, units[1:])):
        middle = IDENTITY if suppressed else named_conversion(before, after)
        if isinstance(transformation, LinearTransformation):  # a mapping is refused on a Real
            linear = Affine(transformation.factor, transformation.offset)
            middle = linear if middle == IDENTITY else middle.then(linear)
        chain = chain.then(middle)
    return chain.then(named_conversion(end_unit, end_fmu))


def connection_units(
    system: System, connection: Connection, infos: dict[str, FmuInfo]
) -> tuple[Unit | None, Unit | None, Unit | None, Unit | None] | None:
    """For a Real connection, the units a value goes through: the start FMU variable's, the start
    connector's, the end connector's, the end FMU variable's; None for other types (a connection of
    one hop: what a swapped archive rewrites, components/archive.py)."""
    start_info, end_info = infos[connection.start_element], infos[connection.end_element]
    start_var = start_info.variables[connection.start_connector]
    end_var = end_info.variables[connection.end_connector]
    if start_info.variable_type(start_var) != "Real":
        return None
    start_fmu, end_fmu = start_info.unit_of(start_var), end_info.unit_of(end_var)
    return (
        start_fmu,
        _connector_unit(
            system, _declared_unit(system, connection.start_element, connection.start_connector), start_fmu
        ),
        _connector_unit(
            system, _declared_unit(system, connection.end_element, connection.end_connector), end_fmu
        ),
        end_fmu,
    )


def named_conversion(source: Unit | None, target: Unit | None) -> Affine:
    """The map from values in `source` to values in `target`, units known by name (the same name:
    none); UnitMismatch for a unit with no definition or of another dimension."""
    if source is None or target is None or source.name == target.name:
        return IDENTITY
    undefined = [
        u.name
        for u in (source, target)
        if u.exponents == (0,) * 8 and u.factor == 1.0 and u.name not in ("1", "")
    ]
    if undefined:
        raise UnitMismatch(
            f"unit '{undefined[0]}' has no definition, so '{source.name}' cannot convert to '{target.name}'"
        )
    return conversion(source, target)


_KINDS = {
    "input": ("input",),
    "output": ("output",),
    "parameter": ("parameter",),
    "calculatedParameter": ("calculatedParameter",),
    "inout": ("input", "output"),
}


def _check_connectors(system: System, component: Component, info: FmuInfo, problems: list[Problem]) -> None:
    file = system.display(system.ssd_path)
    for connector in component.connectors:
        place = {
            "file": file,
            "element": connector_element(component, connector),
            "variable": f"{component.name}.{connector.name}",
        }
        variable = info.variables.get(connector.name)
        if variable is None:
            problems.append(Problem(f"{info.path.name} has no variable '{connector.name}'", **place))
            continue
        if variable.causality not in _KINDS.get(connector.kind, ()):
            problems.append(
                Problem(f"kind '{connector.kind}' but the FMU variable is {_a(variable.causality)}", **place)
            )
        fmu_type = info.variable_type(variable)
        if variable.type == "Enumeration" and connector.type_name == "Enumeration":
            fmu_type = (
                "Enumeration"  # an Enumeration variable takes ssc:Enumeration, or ssc:Integer as before
            )
        if connector.type_name is not None and fmu_type != connector.type_name:
            problems.append(
                Problem(f"type ssc:{connector.type_name} but the FMU variable is {fmu_type}", **place)
            )
        elif connector.enumeration is not None and not any(
            e.name == connector.enumeration for e in system.enumerations
        ):
            problems.append(
                Problem(
                    f"ssc:Enumeration '{connector.enumeration}' is not one of the SSD's ssd:Enumerations",
                    **place,
                )
            )
        if connector.unit is not None:
            try:
                named_conversion(system.unit(connector.unit) or Unit(connector.unit), info.unit_of(variable))
            except UnitMismatch as error:
                problems.append(Problem(f"{error} (FMU unit)", **place))


def recorded_columns(
    system: System, component: Component, info: FmuInfo, problems: list[Problem]
) -> dict[str, tuple[str, Affine]]:
    """FMU output -> (the name it is recorded under, the map from its unit to the recorded unit), for
    the outputs the component's vc:ContractNames names; a problem for a name of no variable of the
    FMU, an output's unit that does not convert, two outputs recorded under one name."""
    file = system.display(system.ssd_path)
    found: dict[str, tuple[str, Affine]] = {}
    for named in component.contract_names:
        place = (file, component_element(component), f"{component.name}.{named.variable}")
        variable = info.variables.get(named.variable)
        if variable is None:
            problems.append(
                Problem(f"vc:ContractNames: {info.path.name} has no variable {named.variable}", *place)
            )
            continue
        if variable.causality != "output":
            continue
        try:
            found[named.variable] = (named.name, _to_system_unit(system, info, variable, named.unit))
        except UnitMismatch as error:
            problems.append(Problem(f"vc:ContractNames: {error}", *place))
    names = [found.get(v.name, (v.name, IDENTITY))[0] for v in info.by_causality("output")]
    for name in sorted({n for n in names if names.count(n) > 1}):
        problems.append(
            Problem(
                f"two outputs of {info.path.name} would be recorded as {component.name}.{name} "
                "(vc:ContractNames)",
                file,
                component_element(component),
                f"{component.name}.{name}",
            )
        )
    return found


def _to_system_unit(system: System, info: FmuInfo, variable, unit: str | None, back: bool = False) -> Affine:
    """The map from a Real variable's FMU unit to the system's `unit` of it (`back`: the other way);
    UnitMismatch where they do not convert."""
    if unit is None or info.variable_type(variable) != "Real":
        return IDENTITY
    ends = (info.unit_of(variable), system.unit(unit) or info.units.get(unit) or Unit(unit))
    return named_conversion(*(ends[::-1] if back else ends))


_ENDS = (("start", "output"), ("end", "input"))


def _check_connection_end(
    system: System,
    infos: dict[str, FmuInfo],
    connection: Connection,
    end: str,
    causality: str,
    problems: list[Problem],
) -> bool:
    """Problems of one end of a connection; True if that end is a usable FMU variable."""
    file = system.display(system.ssd_path)
    element = connection_element(connection)
    element_name = getattr(connection, f"{end}_element")
    connector_name = getattr(connection, f"{end}_connector")
    variable_name = f"{element_name}.{connector_name}"
    component = system.component(element_name)
    if component is None:
        problems.append(Problem(f"unknown component '{element_name}'", file, element))
        return False
    ok = True
    if component.connector(connector_name) is None:
        problems.append(
            Problem(f"{element_name} has no connector '{connector_name}'", file, element, variable_name)
        )
        ok = False
    info = infos.get(element_name)
    if info is None:
        return False
    variable = info.variables.get(connector_name)
    if variable is None:
        problems.append(
            Problem(f"{info.path.name} has no variable '{connector_name}'", file, element, variable_name)
        )
        return False
    routed = (causality, "calculatedParameter") if end == "start" else (causality,)  # SSP 1.0 §5.3.2.1
    if variable.causality not in routed:
        why = (  # §5.3.2.1 allows it from a calculatedParameter (settled in the initialisation): not done
            "a connection into an FMU's parameter is not supported"
            if (end, variable.causality) == ("end", "parameter")
            else f"the {end} of a connection must be {_a(causality)}"
        )
        problems.append(
            Problem(
                f"{variable_name} is {_a(variable.causality)}: {why}",
                file,
                element,
                variable_name,
            )
        )
        return False
    return ok


def _check_connections(system: System, infos: dict[str, FmuInfo], problems: list[Problem]) -> None:
    file = system.display(system.ssd_path)
    sources: dict[str, str] = {}
    for connection in system.connections:
        element = connection_element(connection)
        ends_ok = [
            _check_connection_end(system, infos, connection, end, causality, problems)
            for end, causality in _ENDS
        ]
        if not all(ends_ok):
            continue
        start_info, end_info = infos[connection.start_element], infos[connection.end_element]
        start_type = start_info.variable_type(start_info.variables[connection.start_connector])
        end_type = end_info.variable_type(end_info.variables[connection.end_connector])
        if start_type != end_type:
            problems.append(Problem(f"type mismatch: {start_type} into {end_type}", file, element))
            continue
        try:
            connection_table(connection, start_info, end_info)
        except ValueError as error:
            problems.append(Problem(str(error), file, element))
            continue
        if connection.end in sources:
            problems.append(
                Problem(f"input already fed by {sources[connection.end]}", file, element, connection.end)
            )
        sources[connection.end] = connection.start
        try:
            affine = connection_map(system, connection, infos)
        except UnitMismatch as error:
            problems.append(Problem(str(error), file, element))
            continue
        if not (math.isfinite(affine.factor) and math.isfinite(affine.offset)):
            problems.append(
                Problem("the unit conversion overflows (non-finite factor or offset)", file, element)
            )
    connected = {c.end for c in system.connections}
    for component in system.components:
        info = infos.get(component.name)
        for variable in [] if info is None else info.by_causality("input"):
            if f"{component.name}.{variable.name}" not in connected:
                problems.append(
                    Problem(
                        "input is not connected: it keeps its start value",
                        file,
                        component_element(component),
                        f"{component.name}.{variable.name}",
                        severity="warning",
                    )
                )


def _check_binding_names(system: System, problems: list[Problem]) -> None:
    """What a binding names beyond the components' variables (those are checked per component).

    A system's value that reaches no component is ignored (SSP 1.0 §5.2.3: "Otherwise that
    parameter value is ignored"), with a warning, and so is one for a system connector that feeds no
    FMU; one for a system's output or calculatedParameter connector is refused (the value would have
    to flow against the connections).
    A mapping entry whose source the set does not hold maps nothing: a warning too.
    """
    for binding in system.bindings_everywhere:
        names = {binding.prefix + v.name for v in binding.values}
        for entry in binding.mapping or ():
            if entry.source not in names:
                problems.append(
                    Problem(
                        f"source '{entry.source}' is not in the parameter set: the entry maps nothing",
                        system.display(binding.mapping_source or binding.place),
                        f"ssm:MappingEntry (line {entry.line})",
                        severity="warning",
                    )
                )
    for binding in system.bindings:
        file = system.display(binding.place)
        for bound in binding.applied():
            full = binding.scope + bound.name
            place = (file, parameter_element(bound.parameter), full)
            connector = system.system_connector(full)
            if connector is not None and connector.connector.kind in ("output", "calculatedParameter"):
                problems.append(
                    Problem(
                        f"names a system's {connector.connector.kind} connector: only inputs and parameters "
                        "of systems take values",
                        *place,
                    )
                )
            elif connector is not None and not connector.feeds:
                problems.append(
                    Problem(
                        "the system connector feeds no FMU: the value is ignored", *place, severity="warning"
                    )
                )
            elif connector is None and not any(full.startswith(f"{c.name}.") for c in system.components):
                problems.append(
                    Problem("reaches no component: the value is ignored", *place, severity="warning")
                )


def _check_declared_twice(
    system: System,
    component: Component,
    info: FmuInfo,
    overrides: tuple[Override, ...],
    problems: list[Problem],
) -> None:
    """An FMI 1.0 variable declared twice (`FmuInfo.twice`) is refused where the system uses it."""
    if not info.twice:
        return
    used = {c.name for c in component.connectors} | set(component.event_parameters)
    overridden = (o.variable_of(component.name) for o in overrides)
    used |= {name for name in overridden if name is not None}
    for binding in component.parameter_bindings:
        reached = (_element_variable(component, binding, b.name) for b in binding.applied())
        used |= {name for name in reached if name is not None}
    for name in sorted(used & set(info.twice)):
        problems.append(
            Problem(
                f"{info.path.name} declares the variable '{name}' twice: it cannot be used",
                system.display(system.ssd_path),
                component_element(component),
                f"{component.name}.{name}",
            )
        )


def check_system(
    system: System, infos: dict[str, FmuInfo], overrides: tuple[Override, ...] = ()
) -> list[Problem]:
    """Every problem of the configuration: connectors, connections, bindings, overrides, events, times."""
    problems: list[Problem] = []
    file = system.display(system.ssd_path)
    for component in system.components:
        info = infos.get(component.name)
        if info is None:
            continue
        try:  # the interface `implementation` asks for (as make_plan chooses it)
            chosen_interface(component, info, file)
        except ConfigurationError as error:
            problems.append(Problem(error.detail, error.file, error.element, error.variable))
        _check_connectors(system, component, info, problems)
        recorded_columns(system, component, info, problems)
        _check_declared_twice(system, component, info, overrides, problems)
        values = parameter_values(component, info, system, overrides, problems)
        for name in component.event_parameters:
            variable = info.variables.get(name)
            place = (file, component_element(component), f"{component.name}.{name}")
            if (
                variable is None
                or variable.causality != "parameter"
                or info.variable_type(variable) != "Real"
            ):
                problems.append(Problem("event-time parameter is not a Real parameter of the FMU", *place))
            elif name not in values and start_value(info, name) is None:
                problems.append(Problem("event-time parameter has no value", *place))
    names = {c.name for c in system.components}
    for override in overrides:
        if not any(override.variable_of(name) is not None for name in names):
            problems.append(
                Problem(
                    f"unknown component '{override.component}' (components: {', '.join(sorted(names))})",
                    element=override.element,
                )
            )
    _check_binding_names(system, problems)
    _check_connections(system, infos, problems)
    experiment = system.default_experiment
    if experiment.stop_time is not None and experiment.stop_time <= experiment.start_time:
        problems.append(Problem("stopTime must be after startTime", file, "ssd:DefaultExperiment"))
    if experiment.step_size is not None and experiment.step_size <= 0:
        problems.append(Problem("baseStepSize must be positive", file, "osp:FixedStepAlgorithm"))
    return problems


def require_valid(
    system: System, overrides: tuple[Override, ...] = ()
) -> tuple[dict[str, FmuInfo], list[Problem]]:
    """Model descriptions of a valid system and its warnings; else ValidationError listing every error."""
    infos, problems = read_fmu_infos(system)
    problems += check_system(system, infos, overrides)
    errors = [p for p in problems if p.severity == "error"]
    if errors:
        raise ValidationError(errors)
    return infos, [p for p in problems if p.severity != "error"]
