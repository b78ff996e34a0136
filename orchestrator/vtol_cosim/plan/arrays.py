"""SSP 2.0 arrays against the FMUs: array connectors, connections and values become their elements.

An FMU's array variable is a signal per element (`y[1]`, `A[1,2]`: model_description.py). An SSD
connector naming an array variable (SSP 2.0: with `ssc:Dimension`s; a fixed `size` must match the
FMU's) stands for all its elements, a connection between two array connectors for one connection
per element (row-major, the same transformation), and a parameter value holding several values
(SSP 2.0, row-major) for one value per element. The rest of the plan sees scalars only. Sizes
that do not match, a connection between an array and a scalar, and an array value for a scalar
are refused naming them. An array connector without a type takes its FMU variable's. Values are
matched to variables as SSP 1.0 applies them (prefix, mapping, hierarchical names: the binding's
`variable_of`); an element value keeps its array value's name with the element's index appended
(`K` -> `K[1]`, `K[2]`), and so do the mapping entries naming it.
Components whose FMU cannot be read are left to the checks to report. An array sized by a
structural parameter the component binds has the bound size (`with_structural_values`).
"""

from __future__ import annotations

from dataclasses import replace

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.model_description import FmuInfo, read_fmu_info
from vtol_cosim.ssp.reader import (
    Component,
    Connection,
    Connector,
    MappingTransformation,
    ParameterBinding,
    ParameterValue,
    System,
)


def _info(component: Component) -> FmuInfo | None:
    try:
        return with_structural_values(component, read_fmu_info(component.fmu_path))
    except ConfigurationError:
        return None


def with_structural_values(component: Component, info: FmuInfo) -> FmuInfo:
    """The FMU's description with the arrays sized by the structural parameters the component's
    bindings give (the last binding of a name wins, as for every value)."""
    sizes: dict[str, int] = {}
    for binding in component.parameter_bindings:
        for bound in binding.applied():
            name = binding.variable_of(component.name, bound.name) or ""
            variable = info.variables.get(name)
            if variable is not None and variable.causality == "structuralParameter":
                value = bound.parameter
                transformation = None if bound.entry is None else bound.entry.transformation
                if isinstance(transformation, MappingTransformation):
                    value = replace(value, value=transformation(value.value))
                if isinstance(value.value, bool) or not isinstance(value.value, int) or value.value < 0:
                    raise ConfigurationError(
                        f"structural parameter '{value.name}' must be a whole number, not {value.value!r}",
                        file=binding.place or None,
                        element=f"ssv:Parameter '{value.name}'"
                        + (f" (line {value.line})" if value.line else ""),
                    )
                sizes[name] = value.value
    return info.with_structure(sizes)


def element_names(info: FmuInfo, array: str) -> tuple[str, ...]:
    """The names of an array variable's elements, row-major; () if `array` is no array variable."""
    return tuple(name for name, (of, _) in info.elements.items() if of == array)


def _place(system: System, component: Component) -> dict[str, str]:
    line = f" (line {component.line})" if component.line else ""
    return {"file": system.display(system.ssd_path), "element": f"ssd:Component '{component.name}'{line}"}


def _connectors(system: System, component: Component, info: FmuInfo) -> tuple[Connector, ...]:
    connectors: list[Connector] = []
    for connector in component.connectors:
        elements = element_names(info, connector.name)
        variable = info.variables.get(connector.name)
        if connector.type_name is None and elements:  # an array without a type: the FMU's
            connector = replace(connector, type_name=info.variable_type(info.variables[elements[0]]))
        if not elements:
            if connector.dimensions and variable is not None and not variable.dimensions:
                raise ConfigurationError(
                    f"connector '{connector.name}' is an array, the FMU's variable a scalar",
                    **_place(system, component),
                )
            connectors.append(connector)
            continue
        shape = tuple(info.variables[connector.name].shape or ())
        given = connector.dimensions
        if given and (
            len(given) != len(shape) or any(g is not None and g != s for g, s in zip(given, shape))
        ):
            sizes = "x".join("?" if g is None else str(g) for g in given)
            raise ConfigurationError(
                f"connector '{connector.name}' has dimensions {sizes}, the FMU's variable "
                f"{'x'.join(map(str, shape))}",
                **_place(system, component),
            )
        connectors += [replace(connector, name=name, dimensions=()) for name in elements]
    return tuple(connectors)


def _values(
    binding: ParameterBinding, info: FmuInfo, system: System, component: Component
) -> ParameterBinding:
    """The binding with every value it applies to an array variable of the component replaced by one
    value per element (the mapping entries naming it likewise), the binding itself if there is none."""
    suffixes: dict[str, tuple[str, ...]] = {}  # a value's name -> its elements' index suffixes
    for bound in binding.applied():
        value = bound.parameter
        place = {
            "file": binding.place or system.display(system.ssd_path),
            "element": f"ssv:Parameter '{value.name}'" + (f" (line {value.line})" if value.line else ""),
        }
        if value.elements and system.system_connector(binding.scope + bound.name) is not None:
            raise ConfigurationError("array values for a system connector are not supported", **place)
        variable = binding.variable_of(component.name, bound.name)
        elements = () if variable is None else element_names(info, variable)
        if variable is None or not (elements or value.elements):
            continue
        items = value.elements or (value.value,)
        if len(elements) != len(items):
            what = f"an array of {len(elements)} elements" if elements else "no array variable of the FMU"
            raise ConfigurationError(
                f"parameter '{value.name}' gives {len(items)} values, but it is {what}", **place
            )
        suffix = tuple(element[len(variable) :] for element in elements)
        if suffixes.setdefault(value.name, suffix) != suffix:
            raise ConfigurationError("mapped to arrays of different shapes", **place)
    if not suffixes:
        return binding
    values: list[ParameterValue] = []
    for value in binding.values:
        items = value.elements or (value.value,)
        values += (
            [
                replace(value, name=value.name + s, value=item, elements=())
                for s, item in zip(suffixes[value.name], items)
            ]
            if value.name in suffixes
            else [value]
        )
    mapping = binding.mapping
    if mapping is not None:
        mapped = {binding.prefix + name: suffix for name, suffix in suffixes.items()}
        mapping = tuple(
            expanded
            for entry in mapping
            for expanded in (
                [
                    replace(entry, source=entry.source + s, target=entry.target + s)
                    for s in mapped[entry.source]
                ]
                if entry.source in mapped
                else [entry]
            )
        )
    return replace(binding, values=tuple(values), mapping=mapping)


def _is_array(system: System, element: str, connector: str, infos: dict[str, FmuInfo]) -> tuple[str, ...]:
    info = infos.get(element)
    return () if info is None else element_names(info, connector)


def _connections(system: System, infos: dict[str, FmuInfo]) -> tuple[Connection, ...]:
    connections: list[Connection] = []
    for connection in system.connections:
        start = _is_array(system, connection.start_element, connection.start_connector, infos)
        end = _is_array(system, connection.end_element, connection.end_connector, infos)
        if not start and not end:
            connections.append(connection)
            continue
        if len(start) != len(end):
            sizes = f"{len(start) or 'a scalar'} to {len(end) or 'a scalar'}"
            raise ConfigurationError(
                f"connects arrays of different sizes ({sizes} elements)",
                file=system.display(system.ssd_path),
                element=f"ssd:Connection {connection.start} -> {connection.end}"
                + (f" (line {connection.line})" if connection.line else ""),
            )
        connections += [replace(connection, start_connector=a, end_connector=b) for a, b in zip(start, end)]
    return tuple(connections)


def expand_arrays(system: System) -> System:
    """`system` with every array connector, connection and value replaced by its elements (the
    same system, unchanged, when its FMUs have no arrays and its values none)."""
    infos = {c.name: info for c in system.components if (info := _info(c)) is not None}
    arrays = any(c.dimensions for component in system.components for c in component.connectors)
    values = any(bool(v.elements) for c in system.components for b in c.parameter_bindings for v in b.values)
    if not (arrays or values or any(info.elements for info in infos.values())):
        return system
    components = []
    for component in system.components:
        info = infos.get(component.name)
        if info is None:
            components.append(component)
            continue
        components.append(
            replace(
                component,
                connectors=_connectors(system, component, info),
                parameter_bindings=tuple(
                    _values(b, info, system, component) for b in component.parameter_bindings
                ),
            )
        )
    return replace(system, components=tuple(components), connections=_connections(system, infos))
