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

from vtol_cosim.errors import ConfigurationError, Problem, ValidationError
from vtol_cosim.plan.arrays import with_structural_values  # FMI 3.0 arrays sized by bindings (issue 25)
from vtol_cosim.plan.model_description import INTEGER_RANGES, FmuInfo, read_fmu_info
from vtol_cosim.plan.units import IDENTITY, Affine, UnitMismatch, conversion
from vtol_cosim.ssp.reader import (
    INT32,
    Component,
    Connection,
    Connector,
    ParameterBinding,
    ParameterValue,
    System,
    Unit,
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

    @property
    def name(self) -> str:
        return f"{self.component}.{self.parameter}"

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


def parameter_values(
    component: Component,
    info: FmuInfo,
    system: System,
    overrides: tuple[Override, ...],
    problems: list[Problem],
) -> dict[str, float | int | bool | str]:
    """The values to set on one component: its bindings in order, then the overrides.

    Values are converted to the FMU's types and units and checked against its min/max; problems
    are appended for anything that does not fit. A binding's name that matches no variable is
    ignored, as SSP 1.0 says, with a warning (a set may serve several components; a typo stays
    visible); an override (`--set`) must name a parameter. Variables given nowhere keep the FMU's
    own start values (not set, not copied here).
    """
    values: dict[str, float | int | bool | str] = {}
    for binding in component.parameter_bindings:
        for parameter in binding.values:
            name = parameter.name
            if binding.prefix:
                if not name.startswith(binding.prefix):
                    continue
                name = name[len(binding.prefix) :]
            place = {
                "file": system.display(binding.place),
                "element": parameter_element(parameter),
                "variable": f"{component.name}.{name}",
            }
            variable = info.variables.get(name)
            if variable is None:
                problems.append(
                    Problem(
                        f"{component.name} has no such variable '{name}': the value is ignored",
                        severity="warning",
                        **place,
                    )
                )
                continue
            refused = _not_bindable(component, info, name)
            if refused:
                problems.append(Problem(refused, **place))
                continue
            type_name = info.variable_type(variable)
            if parameter.type_name != type_name:
                problems.append(
                    Problem(f"ssv:{parameter.type_name} given for {_a(type_name)} variable", **place)
                )
                continue
            value = parameter.value
            if type_name == "Real" and parameter.unit is not None:
                try:
                    value = _named_conversion(
                        _binding_unit(binding, system, parameter.unit), info.unit_of(variable)
                    )(value)
                except UnitMismatch as error:
                    problems.append(Problem(str(error), **place))
                    continue
                if not math.isfinite(value):
                    problems.append(Problem(f"value is not finite in {variable.unit}", **place))
                    continue
            out_of_range = check_range(info, name, value)
            if out_of_range:
                problems.append(Problem(out_of_range, **place))
                continue
            values[name] = value
    for override in overrides:
        if override.component != component.name:
            continue
        place = {"element": override.element, "variable": override.name}
        if override.parameter not in info.variables:
            problems.append(Problem(_no_such_parameter(component.name, info, override.parameter), **place))
            continue
        refused = _not_a_parameter(component, info, override.parameter)
        if refused:
            problems.append(Problem(refused, **place))
            continue
        variable = info.variables[override.parameter]
        type_name = info.variable_type(variable)
        try:
            value = coerce(override.value, type_name)
        except ValueError as error:
            problems.append(Problem(f"bad value for {_a(type_name)} parameter: {error}", **place))
            continue
        out_of_range = check_range(info, override.parameter, value)
        if out_of_range:
            problems.append(Problem(out_of_range, **place))
            continue
        values[override.parameter] = value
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
    """The affine map from the start FMU variable to the end FMU variable, units and transformation included.

    FMU output unit -> start connector unit -> (linear transformation, or unit conversion unless
    suppressed) -> end connector unit -> FMU input unit. Raises UnitMismatch.
    """
    start_info, end_info = infos[connection.start_element], infos[connection.end_element]
    start_var = start_info.variables[connection.start_connector]
    end_var = end_info.variables[connection.end_connector]
    if start_info.variable_type(start_var) != "Real":
        return IDENTITY
    start_fmu, end_fmu = start_info.unit_of(start_var), end_info.unit_of(end_var)
    start_connector = system.component(connection.start_element).connector(connection.start_connector)
    end_connector = system.component(connection.end_element).connector(connection.end_connector)

    def connector_unit(connector, fallback: Unit | None) -> Unit | None:
        if connector is None or connector.unit is None:
            return fallback
        if fallback is not None and connector.unit == fallback.name:
            return fallback
        return system.unit(connector.unit) or Unit(connector.unit)

    start_unit = connector_unit(start_connector, start_fmu)
    end_unit = connector_unit(end_connector, end_fmu)
    if connection.transformation is not None:
        middle = Affine(connection.transformation.factor, connection.transformation.offset)
    elif connection.suppress_unit_conversion:
        middle = IDENTITY
    else:
        middle = _named_conversion(start_unit, end_unit)
    return _named_conversion(start_fmu, start_unit).then(middle).then(_named_conversion(end_unit, end_fmu))


def _named_conversion(source: Unit | None, target: Unit | None) -> Affine:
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
        if info.variable_type(variable) != connector.type_name:
            problems.append(
                Problem(
                    f"type ssc:{connector.type_name} but the FMU variable is {info.variable_type(variable)}",
                    **place,
                )
            )
        if connector.unit is not None:
            try:
                _named_conversion(system.unit(connector.unit) or Unit(connector.unit), info.unit_of(variable))
            except UnitMismatch as error:
                problems.append(Problem(f"{error} (FMU unit)", **place))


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
    if variable.causality != causality:
        problems.append(
            Problem(
                f"{variable_name} is {_a(variable.causality)}: "
                f"the {end} of a connection must be {_a(causality)}",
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
        if start_type == "String":
            problems.append(Problem("String connections are not supported", file, element))
            continue
        if connection.transformation is not None and start_type != "Real":
            problems.append(
                Problem(f"ssc:LinearTransformation on a {start_type} connection (Real only)", file, element)
            )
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
        _check_connectors(system, component, info, problems)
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
        if override.component not in names:
            problems.append(
                Problem(
                    f"unknown component '{override.component}' (components: {', '.join(sorted(names))})",
                    element=override.element,
                )
            )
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
