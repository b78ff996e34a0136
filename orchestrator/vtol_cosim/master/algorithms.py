"""Coupling algorithms: how one communication step moves data and steps the FMUs (Jacobi, Gauss-Seidel).

Both keep zero-order hold on the inputs. Jacobi routes every connection from the outputs at t,
then steps every FMU from the same values. Gauss-Seidel steps the FMUs one after another in an
order from the connection graph, routing into each just before its step, so downstream FMUs
see the outputs their upstream FMUs reached at t + h.

Gauss-Seidel order: the strongly connected groups of the connection graph (scipy.sparse.csgraph)
in topological order, sources first; ties between groups, and the order inside a group (a feedback
loop), follow the order of the components in the SSD. Our FMUs have no direct feedthrough, so
no group is an algebraic loop; the SSD lists the flight computer before the plant so that the
plant steps with the rotor speeds computed from its state at t.

The algorithm interface (`CouplingAlgorithm`); registry.py names the algorithms and makes them
(`make_algorithm`). `Execution` uses an algorithm through this interface, knowing nothing else of it:

    with algorithm:                                    # frees what it owns, on every path
        algorithm.start_early()                        # optional: slow set-up, before the plan exists
        buffers = algorithm.buffers(plan)              # the run's signal buffers (routing.py)
        slaves = algorithm.open_slaves(plan, buffers, stack, read_all, folders)   # one per component
        ... the execution initialises the slaves (instantiate ... exitInitializationMode) ...
        algorithm.start(CoupledRun(plan, buffers, slaves, router, timings))
        for t_next, n in algorithm.points(planned, grid):   # the grid's points, or its own
            algorithm.step(t, t_next - t)                # each step: then outputs hold t + h
        report.note = algorithm.note()                 # what it says of its steps ("" if nothing)

`SerialAlgorithm` does the first three for an algorithm stepping every FMU in this process
(plain buffers, one `Slave` each); a new algorithm subclasses it and writes `start` and `step`,
then registers a factory in registry.py. The two-process Jacobi (master/parallel/) does all of them itself.
An algorithm's `step` runs the slaves' bound calls (`Slave.set_calls`, `step_call`, `get_calls`)
with their status checks (`call_checked`, `step_failed`), adding its times to `timings`.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Iterator
from contextlib import ExitStack
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

from vtol_cosim.errors import SimulationEnded

if TYPE_CHECKING:  # the command line imports this module for the registry's names: nothing heavy
    from vtol_cosim.master.routing import ReadWhole, Router, SignalBuffers
    from vtol_cosim.master.slave import Slave
    from vtol_cosim.master.time_grid import TimeGrid
    from vtol_cosim.plan.resolve import Plan
    from vtol_cosim.ssp.archive import UnpackedFmus
    from vtol_cosim.ssp.reader import System


@dataclass
class StepTimings:
    """Wall time [s] spent in FMI calls, in routing and (two processes) waiting for the other
    process, summed over the steps done so far."""

    fmi: float = 0.0
    routing: float = 0.0
    waiting: float = 0.0


@dataclass(frozen=True)
class CoupledRun:
    """What an algorithm steps, handed over once the slaves are initialised: the plan, its buffers,
    the slaves (as `open_slaves` gave them), the router over all connections, the run's timings."""

    plan: Plan
    buffers: SignalBuffers
    slaves: list[Any]  # Slave, or what steps like one (parallel/: RemoteSlave)
    router: Router
    timings: StepTimings


class CouplingAlgorithm(Protocol):
    """One run's coupling: the life cycle in the module docstring; `step` goes from t to t + h."""

    name: str

    def __enter__(self) -> object: ...

    def __exit__(self, *exc: object) -> None: ...

    def start_early(self) -> None: ...

    def buffers(self, plan: Plan) -> SignalBuffers: ...

    def open_slaves(
        self,
        plan: Plan,
        buffers: SignalBuffers,
        stack: ExitStack,
        read_all: tuple[ReadWhole, ...],
        folders: UnpackedFmus,
    ) -> list[Any]:
        """A slave per component; `read_all[k]`: the types of which component k gives every output
        after each step; `folders`: where the FMUs are unpacked (the session's)."""
        ...

    def start(self, run: CoupledRun) -> None: ...

    def points(self, planned: Iterator[tuple[float, int]], grid: TimeGrid) -> Iterator[tuple[float, int]]: ...

    def step(self, t: float, h: float) -> None: ...

    def note(self) -> str: ...


class FixedPoints:
    """The communication points of a fixed-step algorithm: those planned (the grid's and the events'),
    and nothing to say of them."""

    def points(self, planned: Iterator[tuple[float, int]], grid: TimeGrid) -> Iterator[tuple[float, int]]:
        return planned

    def note(self) -> str:
        return ""


class SerialAlgorithm(FixedPoints):
    """The life cycle of an algorithm that steps every FMU in this process: nothing to start early
    or free, plain numpy buffers, one `Slave` per component (freed by `stack`)."""

    name = ""

    def __enter__(self) -> SerialAlgorithm:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def start_early(self) -> None:
        pass

    def buffers(self, plan: Plan) -> SignalBuffers:
        from vtol_cosim.master.routing import SignalBuffers

        return SignalBuffers(plan)

    def open_slaves(
        self,
        plan: Plan,
        buffers: SignalBuffers,
        stack: ExitStack,
        read_all: tuple[ReadWhole, ...],
        folders: UnpackedFmus,
    ) -> list[Slave]:
        from vtol_cosim.master.slaves import make_slave

        return [
            stack.enter_context(make_slave(c, k, buffers, read_all[k], folders))
            for k, c in enumerate(plan.components)
        ]


def step_failed(slave: Slave, status: int, t: float, h: float, ended: list[SimulationEnded]) -> None:
    """Hand a doStep status above 1 to the slave's check. An FMU that ended the simulation after
    completing the step is kept in `ended` (the others complete it too, then `raise_if_ended`);
    one that ended within the step raises at once, as a failure does."""
    try:
        slave.check_step(status, t, h)
    except SimulationEnded as end:
        if end.time is None or end.time <= t:
            raise
        ended.append(end)


def raise_if_ended(ended: list[SimulationEnded]) -> None:
    """After a whole step: raise the first FMU's end of the simulation, if one ended it."""
    if ended:
        raise ended[0]


class FlatStep:
    """The one set/step/get kernel every algorithm steps with (Jacobi, Gauss-Seidel one component at
    a time, extrapolated, adaptive, both sides of the two-process Jacobi): one step's FMI calls for
    a set of slaves as three flat lists (all sets, all doSteps, all gets), built once the FMUs are
    instantiated; each status above 1 goes to its slave's check. `ended`: the FMUs that ended the
    simulation in the step (see `step_failed`), a list of its own or one shared by several kernels."""

    def __init__(self, slaves: list[Slave], ended: list[SimulationEnded] | None = None) -> None:
        from vtol_cosim.master.slave import call_checked

        self.sets = [call for slave in slaves for call in slave.set_calls]
        self.steps = [(slave.step_call, slave) for slave in slaves]
        self.gets = [call for slave in slaves for call in slave.get_calls]
        self.ended: list[SimulationEnded] = [] if ended is None else ended
        self._call_checked = call_checked

    def set_and_step(self, t: float, h: float) -> None:
        """Set every slave's inputs (routed beforehand), then step each from t by h."""
        self._call_checked(self.sets, t)
        for do_step, slave in self.steps:
            status = do_step(t, h, 1)
            if status > 1:
                step_failed(slave, status, t, h, self.ended)

    def get(self, t_end: float) -> None:
        """Read every slave's outputs (at t_end) into the buffers."""
        self._call_checked(self.gets, t_end)

    def finish(self, call: int, status: int, t: float, h: float) -> None:
        """Finish the step from t by h that a compiled loop (compiled_loop.py) stopped in: call `call`
        (counted over the sets, the doSteps, the gets) returned `status`, the calls before it were
        made; the rest as `set_and_step` and `get` make them, then `raise_if_ended`."""
        n_sets, n_steps = len(self.sets), len(self.steps)
        for i in range(call, n_sets + n_steps + len(self.gets)):
            if i < n_sets:
                function, name, slave = self.sets[i]
                status = status if i == call else function()
                if status > 1:
                    slave.check(status, name, t)
            elif i < n_sets + n_steps:
                do_step, slave = self.steps[i - n_sets]
                status = status if i == call else do_step(t, h, 1)
                if status > 1:
                    step_failed(slave, status, t, h, self.ended)
            else:
                function, name, slave = self.gets[i - n_sets - n_steps]
                status = status if i == call else function()
                if status > 1:
                    slave.check(status, name, t + h)
        raise_if_ended(self.ended)


class Jacobi(SerialAlgorithm):
    """All FMUs step from the same inputs (the outputs at t): parallel in principle, one step of lag.

    A step is three flat loops over bound FMI calls (all sets, all doSteps, all gets), built once
    the FMUs are instantiated: no Python method per FMU and call on the way.
    """

    name = "jacobi"

    def start(self, run: CoupledRun) -> None:
        self._router = run.router
        self._timings = run.timings
        self._calls = FlatStep(run.slaves)

    def step(self, t: float, h: float) -> None:
        clock, calls = time.perf_counter, self._calls
        t0 = clock()
        self._set_inputs(t, h)
        t1 = clock()
        calls.set_and_step(t, h)
        calls.get(t + h)
        t2 = clock()
        self._timings.routing += t1 - t0
        self._timings.fmi += t2 - t1
        if calls.ended:
            raise_if_ended(calls.ended)

    def _set_inputs(self, t: float, h: float) -> None:
        """Fill the input buffers for the step from t by h: the outputs at t, routed (zero-order hold)."""
        self._router.route_all()

    def compiled_kernel(self) -> FlatStep | None:
        """The kernel a compiled loop may fly in place of `step` (compiled_loop.py): a Jacobi step is
        `route_all` then this kernel's calls, nothing else; None for a subclass that steps otherwise
        (its own `step` or `_set_inputs`: extrapolated inputs, a benchmark's timed calls)."""
        plain = type(self).step is Jacobi.step and type(self)._set_inputs is Jacobi._set_inputs
        return self._calls if plain else None


class GaussSeidel(SerialAlgorithm):
    """FMUs step in graph order, each with its inputs routed from the freshest outputs just before."""

    name = "gauss-seidel"

    def start(self, run: CoupledRun) -> None:
        self._ended: list[SimulationEnded] = []
        self._sequence = [
            (k, FlatStep([run.slaves[k]], self._ended)) for k in gauss_seidel_order(run.plan.system)
        ]
        self._router = run.router
        self._timings = run.timings

    def step(self, t: float, h: float) -> None:
        clock = time.perf_counter
        route_into = self._router.route_into
        routing = fmi = 0.0
        t_end = t + h
        for k, calls in self._sequence:
            t0 = clock()
            route_into(k)
            t1 = clock()
            calls.set_and_step(t, h)
            calls.get(t_end)
            routing += t1 - t0
            fmi += clock() - t1
        self._timings.routing += routing
        self._timings.fmi += fmi
        if self._ended:
            raise_if_ended(self._ended)


def gauss_seidel_order(system: System) -> list[int]:
    """Indices of `system.components` in Gauss-Seidel order (see the module docstring)."""
    names = [c.name for c in system.components]
    index = {n: i for i, n in enumerate(names)}
    edges = {
        (index[c.start_element], index[c.end_element])
        for c in system.connections
        if c.start_element in index and c.end_element in index and c.start_element != c.end_element
    }
    group_of = _strongly_connected(len(names), edges)
    groups: dict[int, list[int]] = {}
    for v, g in enumerate(group_of):
        groups.setdefault(g, []).append(v)
    group_edges = {(group_of[v], group_of[w]) for v, w in edges if group_of[v] != group_of[w]}
    indegree = dict.fromkeys(groups, 0)
    group_successors: dict[int, list[int]] = {g: [] for g in groups}
    for g, h in group_edges:
        group_successors[g].append(h)
        indegree[h] += 1
    ready = [(members[0], g) for g, members in groups.items() if indegree[g] == 0]
    heapq.heapify(ready)
    order: list[int] = []
    while ready:
        _, g = heapq.heappop(ready)
        order.extend(groups[g])
        for h in group_successors[g]:
            indegree[h] -= 1
            if indegree[h] == 0:
                heapq.heappush(ready, (groups[h][0], h))
    return order


def _strongly_connected(n: int, edges: set[tuple[int, int]]) -> list[int]:
    """The strongly connected group of each of `n` vertices (scipy's labels: any numbering)."""
    import numpy as np  # here: the command line imports this module for the algorithms' names
    from scipy.sparse import coo_array
    from scipy.sparse.csgraph import connected_components

    rows, columns = (np.array(side, dtype=np.intp) for side in zip(*edges)) if edges else ((), ())
    graph = coo_array((np.ones(len(rows)), (rows, columns)), shape=(n, n)).tocsr()
    _, labels = connected_components(graph, directed=True, connection="strong")
    return [int(label) for label in labels]
