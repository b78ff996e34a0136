"""Coupling algorithms: how one communication step moves data and steps the FMUs.

Both keep zero-order hold on the inputs. Jacobi routes every connection from the outputs at t,
then steps every FMU from the same values. Gauss-Seidel steps the FMUs one after another in an
order from the connection graph, routing into each just before its step, so downstream FMUs
see the outputs their upstream FMUs reached at t + h.

Gauss-Seidel order: the strongly connected groups of the connection graph (scipy.sparse.csgraph) in
topological order, sources first; ties between groups, and the order inside a group (a feedback
loop), follow the order of the components in the SSD. Our FMUs have no direct feedthrough, so
no group is an algebraic loop; the SSD lists the flight computer before the plant so that the
plant steps with the rotor speeds computed from its state at t.
"""

from __future__ import annotations

import heapq
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from vtol_cosim.errors import SimulationEnded
from vtol_cosim.master.routing import Router
from vtol_cosim.master.slave import Slave
from vtol_cosim.ssp.reader import System


@dataclass
class StepTimings:
    """Wall time [s] spent in FMI calls, in routing and (two processes) waiting for the worker,
    summed over the steps done so far."""

    fmi: float = 0.0
    routing: float = 0.0
    waiting: float = 0.0


class CouplingAlgorithm(Protocol):
    """One communication step from t to t + h; afterwards the output buffers hold the values at t + h."""

    name: str

    def step(self, t: float, h: float) -> None: ...


Call = tuple[Callable[[], int], str, Slave]  # a bound FMI get or set, its name, its slave


def _calls(slaves: list[Slave], kind: str) -> list[Call]:
    """The slaves' `input_calls` or `output_calls`, in slave order, each with its slave."""
    return [(function, name, slave) for slave in slaves for function, name in getattr(slave, kind)]


def step_failed(slave: Slave, status: int, t: float, h: float, ended: list[SimulationEnded]) -> None:
    """Hand a doStep status above 1 to the slave's check. An FMU that ended the simulation after
    completing the step is kept in `ended` (the others complete it too, then `raise_if_ended`);
    one that ended within the step raises at once, as a failure does."""
    try:
        slave.check_step(status, t, h)
    except SimulationEnded as end:
        if end.time <= t:
            raise
        ended.append(end)


def raise_if_ended(ended: list[SimulationEnded]) -> None:
    """After a whole step: raise the first FMU's end of the simulation, if one ended it."""
    if ended:
        raise ended[0]


class FlatStep:
    """One step's FMI calls for a set of slaves as three flat lists (all sets, all doSteps, all
    gets), built once the FMUs are instantiated; each status above 1 goes to its slave's check.
    `ended`: the FMUs that ended the simulation in the step (see `step_failed`)."""

    def __init__(self, slaves: list[Slave]) -> None:
        self.sets = _calls(slaves, "input_calls")
        self.steps = [(slave.step_call, slave) for slave in slaves]
        self.gets = _calls(slaves, "output_calls")
        self.ended: list[SimulationEnded] = []

    def set_and_step(self, t: float, h: float) -> None:
        """Set every slave's inputs (routed beforehand), then step each from t by h."""
        for function, call, slave in self.sets:
            status = function()
            if status > 1:
                slave.check(status, call, t)
        for do_step, slave in self.steps:
            status = do_step(t, h, 1)
            if status > 1:
                step_failed(slave, status, t, h, self.ended)

    def get(self, t_end: float) -> None:
        """Read every slave's outputs (at t_end) into the buffers."""
        for function, call, slave in self.gets:
            status = function()
            if status > 1:
                slave.check(status, call, t_end)


class Jacobi:
    """All FMUs step from the same inputs (the outputs at t): parallel in principle, one step of lag.

    A step is three flat loops over bound FMI calls (all sets, all doSteps, all gets), built once
    the FMUs are instantiated: no Python method per FMU and call on the way.
    """

    name = "jacobi"

    def __init__(self, slaves: list[Slave], router: Router, timings: StepTimings) -> None:
        self._router = router
        self._timings = timings
        self._calls = FlatStep(slaves)

    def step(self, t: float, h: float) -> None:
        clock, calls = time.perf_counter, self._calls
        t0 = clock()
        self._router.route_all()
        t1 = clock()
        calls.set_and_step(t, h)
        calls.get(t + h)
        t2 = clock()
        self._timings.routing += t1 - t0
        self._timings.fmi += t2 - t1
        if calls.ended:
            raise_if_ended(calls.ended)


class GaussSeidel:
    """FMUs step in `order`; each gets its inputs routed from the freshest outputs just before stepping."""

    name = "gauss-seidel"

    def __init__(self, slaves: list[Slave], router: Router, timings: StepTimings, order: list[int]) -> None:
        self._sequence = [
            (k, slaves[k].input_calls, slaves[k].step_call, slaves[k], slaves[k].output_calls) for k in order
        ]
        self._router = router
        self._timings = timings
        self._ended: list[SimulationEnded] = []

    def step(self, t: float, h: float) -> None:
        clock = time.perf_counter
        route_into = self._router.route_into
        routing = fmi = 0.0
        t_end = t + h
        for k, sets, do_step, slave, gets in self._sequence:
            t0 = clock()
            route_into(k)
            t1 = clock()
            for function, call in sets:
                status = function()
                if status > 1:
                    slave.check(status, call, t)
            status = do_step(t, h, 1)
            if status > 1:
                step_failed(slave, status, t, h, self._ended)
            for function, call in gets:
                status = function()
                if status > 1:
                    slave.check(status, call, t_end)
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

    rows, columns = (np.array(side, dtype=np.intp) for side in zip(*edges)) if edges else ([], [])
    graph = coo_array((np.ones(len(rows)), (rows, columns)), shape=(n, n)).tocsr()
    _, labels = connected_components(graph, directed=True, connection="strong")
    return [int(label) for label in labels]


ALGORITHMS = ("jacobi", "gauss-seidel")
