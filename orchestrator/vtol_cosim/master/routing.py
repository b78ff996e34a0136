"""The signal buffers of a run and the router that moves outputs to inputs through them.

One numpy buffer per type holds every output (and one every input) of every component; each
slave reads and writes its slots of them directly through ctypes, and a route is one vectorised
`inputs[target] = factor * outputs[source] + offset` per component and type.

Within a component's slots of an output buffer its connected outputs come first (in the plan's
order), then the others: the outputs a step must read when nothing is recorded are then one
contiguous run, read by one call. `output_position` maps the plan's slots to the buffer's.

The buffers are plain numpy arrays, or views into a block of memory (`memory`, from byte `start`
on, `buffer_bytes` long) that an algorithm may share with another process: the same plan gives
the same layout there.
"""

from __future__ import annotations

from mmap import mmap

import numpy as np

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.resolve import ROUTED_TYPES, SIGNAL_TYPES, Plan, Routes

DTYPES = {"Real": np.float64, "Integer": np.int32, "Boolean": np.int32, "String": object}
Layout = dict[str, tuple[tuple[str, ...], np.ndarray]]
# the types of which a component gives every output after each step, not only its connected ones
# (True: all types, False: none)
ReadWhole = bool | tuple[str, ...]
_ALIGN = 64  # every buffer starts on a cache line of its own


def _sizes(plan: Plan) -> list[tuple[str, str, int]]:
    """(outputs or inputs, type, length) of every buffer, in their order in shared memory."""
    return [
        (kind, t, offsets[t][-1])
        for t in SIGNAL_TYPES
        for kind, offsets in (("outputs", plan.output_offsets), ("inputs", plan.input_offsets))
    ]


def _aligned(n: int) -> int:
    return -(-n // _ALIGN) * _ALIGN


def buffer_bytes(plan: Plan) -> int:
    """Bytes the buffers of `plan` take in shared memory (each aligned to a cache line)."""
    return sum(_aligned(length * np.dtype(DTYPES[t]).itemsize) for _, t, length in _sizes(plan))


class SignalBuffers:
    """Flat output and input buffers per type (fmi2Integer and fmi2Boolean are C ints)."""

    def __init__(self, plan: Plan, memory: memoryview | mmap | None = None, start: int = 0) -> None:
        """Zeroed numpy buffers, or views into `memory` from byte `start` (see `buffer_bytes`)."""
        if memory is not None and plan.output_offsets["String"][-1]:  # before any view holds `memory`
            raise ConfigurationError(
                "String connections need the FMUs in one process (--processes 1)", element="--processes"
            )
        self.outputs: dict[str, np.ndarray] = {}
        self.inputs: dict[str, np.ndarray] = {}
        offset = start
        for kind, t, length in _sizes(plan):
            if memory is None:
                array = np.zeros(length, DTYPES[t])
            else:
                array = np.frombuffer(memory, DTYPES[t], length, offset)
                offset += _aligned(array.nbytes)
            getattr(self, kind)[t] = array
        if plan.output_offsets["String"][-1]:  # only then: the buffers stay plain numbers otherwise
            for kind, by_type in (("outputs", plan.output_offsets), ("inputs", plan.input_offsets)):
                getattr(self, kind)["String"] = np.full(by_type["String"][-1], "", dtype=object)
        self._plan = plan
        connected = {t: {int(s) for routes in plan.routes for s in routes[t].source} for t in ROUTED_TYPES}
        self.output_position: dict[str, np.ndarray] = {}
        self._connected_outputs: dict[str, list[tuple[str, ...]]] = {}
        self._output_names: dict[str, list[tuple[str, ...]]] = {}
        for t in ROUTED_TYPES:
            offsets = plan.output_offsets[t]
            position = np.zeros(offsets[-1], dtype=np.intp)
            self._connected_outputs[t], self._output_names[t] = [], []
            for k, component in enumerate(plan.components):
                slots = range(offsets[k], offsets[k + 1])
                first = [s for s in slots if s in connected[t]]
                order = first + [s for s in slots if s not in connected[t]]
                position[order] = np.arange(offsets[k], offsets[k + 1])
                names = component.outputs[t]
                self._output_names[t].append(tuple(names[s - offsets[k]] for s in order))
                self._connected_outputs[t].append(tuple(names[s - offsets[k]] for s in first))
            self.output_position[t] = position

    def output_layout(self, k: int, read_all: ReadWhole, types: tuple[str, ...] = SIGNAL_TYPES) -> Layout:
        """Per type: the names of component k's outputs to read (all, for the types `read_all`
        names, or only the connected ones) in buffer order, and the buffer view they are read into."""
        whole = SIGNAL_TYPES if read_all is True else () if read_all is False else read_all
        layout = {}
        for t in types:
            names = self._output_names[t][k] if t in whole else self._connected_outputs[t][k]
            start = self._plan.output_offsets[t][k]
            layout[t] = (names, self.outputs[t][start : start + len(names)])
        return layout

    def input_layout(self, k: int, types: tuple[str, ...] = SIGNAL_TYPES) -> Layout:
        """Per type: component k's connected inputs and the buffer view they are written from."""
        offsets = self._plan.input_offsets
        return {
            t: (self._plan.components[k].inputs[t], self.inputs[t][offsets[t][k] : offsets[t][k + 1]])
            for t in types
        }

    def string_layout(self, k: int) -> tuple[Layout, Layout]:
        """Component k's connected String outputs and inputs (names, buffer views), as the layouts
        above; empty when the system has no String connection (its buffers hold no "String")."""
        if "String" not in self.outputs:
            return {}, {}
        return self.output_layout(k, read_all=False, types=("String",)), self.input_layout(k, ("String",))

    def output_name(self, type_name: str, position: int) -> str:
        """'Component.variable' of the output in buffer slot `position`."""
        offsets = self._plan.output_offsets[type_name]
        k = int(np.searchsorted(offsets, position, side="right")) - 1
        names = self._output_names[type_name][k]
        return f"{self._plan.components[k].name}.{names[position - offsets[k]]}"


class Router:
    """Applies the plan's connections: into one component (Gauss-Seidel) or into all (Jacobi)."""

    def __init__(self, plan: Plan, buffers: SignalBuffers, into: tuple[int, ...] | None = None) -> None:
        """`into`: the components `route_all` routes into (all by default; one process's share)."""
        self._per_component = [self._compile(routes, buffers) for routes in plan.routes]
        merged = self._merged(plan.routes)
        # a share routes like the whole does: affine (x * 1 + 0 turns -0.0 into 0.0) when any route is
        affine = {t: not merged[t].is_copy for t in ROUTED_TYPES}
        share = merged if into is None else self._merged([plan.routes[k] for k in into])
        self._all = self._compile(share, buffers, affine)
        self._tables_of = [self._tables(routes, buffers) for routes in plan.routes]
        self._all_tables = self._tables(share, buffers)

    @staticmethod
    def _tables(routes: dict[str, Routes], buffers: SignalBuffers) -> tuple:
        """(input buffer, slot, table as a dict) of every mapped connection of `routes`."""
        return tuple(
            (buffers.inputs[t], slot, dict(table)) for t, r in routes.items() for slot, table in r.tables
        )

    @staticmethod
    def _map(tables: tuple) -> None:
        """The mapping transformations, on the values just routed (values not listed stay)."""
        for inp, slot, table in tables:
            inp[slot] = table.get(int(inp[slot]), inp[slot])

    @staticmethod
    def _merged(routes: list[dict[str, Routes]] | tuple[dict[str, Routes], ...]) -> dict[str, Routes]:
        def joined(t: str, f: str) -> np.ndarray:
            return np.concatenate([getattr(r[t], f) for r in routes]) if routes else np.zeros(0)

        return {
            t: Routes(
                joined(t, "source"),
                joined(t, "target"),
                joined(t, "factor"),
                joined(t, "offset"),
                tuple(pair for r in routes for pair in r[t].tables),
            )
            for t in ROUTED_TYPES
        }

    @staticmethod
    def _compile(
        routes: dict[str, Routes], buffers: SignalBuffers, affine: dict[str, bool] | None = None
    ) -> tuple:
        """`affine`: per type, whether to apply factor and offset (default: unless all are copies)."""
        compiled = []
        for type_name, r in routes.items():
            if len(r.source) == 0:
                continue
            out, inp = buffers.outputs[type_name], buffers.inputs[type_name]
            source = buffers.output_position[type_name][r.source.astype(np.intp)]
            target = r.target.astype(np.intp)
            scaled = not r.is_copy if affine is None else affine[type_name]
            scaled = scaled and type_name == "Real"
            compiled.append((out, inp, source, target, r.factor if scaled else None, r.offset))
        return tuple(compiled)

    @property
    def flat_routes(self) -> tuple | None:
        """What `route_all` applies, as (outputs, inputs, source, target, factor or None, offset) per
        type, for a compiled loop (compiled_loop.py); None if a mapping table or a String is among
        them (those are Python's)."""
        if self._all_tables or any(out.dtype == object for out, *_ in self._all):
            return None
        return self._all

    def route_into(self, k: int) -> None:
        for out, inp, source, target, factor, offset in self._per_component[k]:
            inp[target] = out[source] if factor is None else factor * out[source] + offset
        self._map(self._tables_of[k])

    def route_all(self) -> None:
        for out, inp, source, target, factor, offset in self._all:
            inp[target] = out[source] if factor is None else factor * out[source] + offset
        self._map(self._all_tables)
