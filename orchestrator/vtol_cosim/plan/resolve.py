"""A validated system resolved once into what the loop needs: flat indices, maps and values.

Every output of every component gets a slot in one flat output buffer per type (Real, Integer,
Boolean; String for the connected ones), every input a slot in one input buffer; a connection
becomes (source slot, target slot, factor, offset). Nothing in the co-simulation loop looks a
name up or works out a unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from vtol_cosim.plan.arrays import expand_arrays
from vtol_cosim.plan.checks import (
    Override,
    Problem,
    connection_map,
    parameter_values,
    recorded_columns,
    require_valid,
    start_value,
)
from vtol_cosim.plan.mappings import Table, connection_table
from vtol_cosim.plan.model_description import FmuInfo, check_tolerance, chosen_interface
from vtol_cosim.plan.units import IDENTITY, Affine
from vtol_cosim.ssp.reader import System

SIGNAL_TYPES = ("Real", "Integer", "Boolean")  # recorded, and held in (shareable) numeric buffers
ROUTED_TYPES = (*SIGNAL_TYPES, "String")  # routed: a String output only when it is connected


@dataclass(frozen=True)
class ComponentPlan:
    """One component: its FMU, the parameter values to set, its outputs and its connected inputs by type.

    Unconnected inputs are never set, so they keep the FMU's start values. String outputs are
    listed only where connected (they are routed, never recorded). `recorded` maps the outputs
    recorded under another name (vc:ContractNames) to that name and the map into its unit.
    """

    name: str
    info: FmuInfo
    parameters: tuple[tuple[str, float | int | bool | str], ...]
    outputs: dict[str, tuple[str, ...]]
    inputs: dict[str, tuple[str, ...]]
    recorded: dict[str, tuple[str, Affine]] = field(default_factory=dict)
    interface: str = "CoSimulation"  # or "ModelExchange": how the master runs the FMU (issue 25)
    tolerance: float | None = None  # model exchange: the solver's relative tolerance (None: its default)

    def value_references(self, names: tuple[str, ...]) -> list[int]:
        return [self.info.variables[n].valueReference for n in names]


@dataclass(frozen=True)
class Routes:
    """Connections of one signal type into one component, as index arrays into the flat buffers.

    `tables`: (target slot, table) of the Boolean, Integer and Enumeration connections whose values
    go through a mapping transformation (`plan.mappings`) after they are copied."""

    source: np.ndarray
    target: np.ndarray
    factor: np.ndarray
    offset: np.ndarray
    tables: tuple[tuple[int, Table], ...] = ()

    @property
    def is_copy(self) -> bool:
        return bool(np.all(self.factor == 1.0) and np.all(self.offset == 0.0))


@dataclass(frozen=True)
class EventTime:
    """A time at which a communication point must lie, and the parameter that gave it."""

    time: float
    component: str
    parameter: str


@dataclass(frozen=True)
class Plan:
    """Everything fixed about a run: components, buffer layout, routes, events and columns."""

    system: System
    components: tuple[ComponentPlan, ...]
    output_offsets: dict[str, tuple[int, ...]]
    input_offsets: dict[str, tuple[int, ...]]
    routes: tuple[dict[str, Routes], ...]
    events: tuple[EventTime, ...]
    warnings: tuple[Problem, ...] = ()

    @property
    def columns(self) -> tuple[str, ...]:
        """Recorded columns after `time`: Real outputs of every component, then Integer, then Boolean,
        each under the name vc:ContractNames gives it, if any."""
        return tuple(
            f"{c.name}.{c.recorded[n][0] if n in c.recorded else n}"
            for t in SIGNAL_TYPES
            for c in self.components
            for n in c.outputs[t]
        )

    @property
    def column_maps(self) -> tuple[tuple[int, Affine], ...]:
        """(column index after `time`, the map into its recorded unit) of each column recorded in
        another unit than its FMU's."""
        outputs = [(c, n) for t in SIGNAL_TYPES for c in self.components for n in c.outputs[t]]
        maps = [(k, c.recorded[n][1]) for k, (c, n) in enumerate(outputs) if n in c.recorded]
        return tuple((k, affine) for k, affine in maps if affine != IDENTITY)

    def index(self, name: str) -> int:
        return self.components.index(next(c for c in self.components if c.name == name))


def _offsets(counts: list[int]) -> tuple[int, ...]:
    return tuple(int(x) for x in np.concatenate([[0], np.cumsum(counts, dtype=int)]))


def make_plan(system: System, overrides: tuple[Override, ...] = (), tolerance: float | None = None) -> Plan:
    """Validate `system` with the overrides and resolve it (ValidationError lists every problem).
    `tolerance`: the relative tolerance of the solver of model-exchange components (None: its default).

    Validation guarantees what the resolution relies on: every connection runs from an output to
    an input of the same type, every value fits its variable.
    """
    system = expand_arrays(system)  # SSP 2.0 arrays as their elements (plan/arrays.py, issue 25)
    infos, warnings = require_valid(system, overrides)
    check_tolerance(tolerance)
    connected = {(c.end_element, c.end_connector) for c in system.connections}
    feeding = {(c.start_element, c.start_connector) for c in system.connections}
    components = []
    for component in system.components:
        info = infos[component.name]
        problems: list = []
        values = parameter_values(component, info, system, overrides, problems)
        recorded = recorded_columns(system, component, info, problems)
        components.append(
            ComponentPlan(
                component.name,
                info,
                tuple(values.items()),
                {
                    t: tuple(
                        v.name
                        for v in info.by_causality("output", t)
                        if t != "String" or (component.name, v.name) in feeding
                    )
                    + tuple(  # a connected calculatedParameter is routed (and recorded) as an output
                        v.name
                        for v in info.by_causality("calculatedParameter", t)
                        if (component.name, v.name) in feeding
                    )
                    for t in ROUTED_TYPES
                },
                {
                    t: tuple(
                        v.name for v in info.by_causality("input", t) if (component.name, v.name) in connected
                    )
                    for t in ROUTED_TYPES
                },
                recorded,
                interface := chosen_interface(component, info, system.display(system.ssd_path)),
                tolerance if interface == "ModelExchange" else None,
            )
        )
    output_offsets = {t: _offsets([len(c.outputs[t]) for c in components]) for t in ROUTED_TYPES}
    input_offsets = {t: _offsets([len(c.inputs[t]) for c in components]) for t in ROUTED_TYPES}
    slot_out = {
        (c.name, n): (t, output_offsets[t][k] + i)
        for k, c in enumerate(components)
        for t in ROUTED_TYPES
        for i, n in enumerate(c.outputs[t])
    }
    slot_in = {
        (c.name, n): (t, input_offsets[t][k] + i)
        for k, c in enumerate(components)
        for t in ROUTED_TYPES
        for i, n in enumerate(c.inputs[t])
    }
    routes = []
    for component_plan in components:
        per_type: dict[str, list[tuple[int, int, float, float]]] = {t: [] for t in ROUTED_TYPES}
        tables: dict[str, list[tuple[int, Table]]] = {t: [] for t in ROUTED_TYPES}
        for connection in system.connections:
            if connection.end_element != component_plan.name:
                continue
            type_name, source = slot_out[(connection.start_element, connection.start_connector)]
            _, target = slot_in[(connection.end_element, connection.end_connector)]
            affine = connection_map(system, connection, infos)
            per_type[type_name].append((source, target, affine.factor, affine.offset))
            table = connection_table(connection, infos[connection.start_element], infos[component_plan.name])
            if table is not None:
                tables[type_name].append((target, table))
        routes.append(
            {
                t: Routes(
                    np.array([r[0] for r in rs], dtype=np.intp),
                    np.array([r[1] for r in rs], dtype=np.intp),
                    np.array([r[2] for r in rs], dtype=float),
                    np.array([r[3] for r in rs], dtype=float),
                    tuple(tables[t]),
                )
                for t, rs in per_type.items()
            }
        )
    return Plan(
        system,
        tuple(components),
        output_offsets,
        input_offsets,
        tuple(routes),
        _event_times(system, components),
        tuple(warnings),
    )


def _event_times(system: System, components: list[ComponentPlan]) -> tuple[EventTime, ...]:
    events = []
    for component, plan in zip(system.components, components):
        values = dict(plan.parameters)
        for name in component.event_parameters:
            value = values.get(name, start_value(plan.info, name))
            if isinstance(value, float) and math.isfinite(value):
                events.append(EventTime(value, component.name, name))
    return tuple(sorted(events, key=lambda e: (e.time, e.component, e.parameter)))
