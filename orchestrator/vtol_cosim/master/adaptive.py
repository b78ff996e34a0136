"""Adaptive communication step: extrapolated Jacobi whose step is chosen by a local error estimate,
with rejected steps rolled back through FMU state.

The estimator (docs/adaptive-step.md): before a step from t by h every FMU's state and the output
buffers are saved, the inputs are predicted as in extrapolated Jacobi (extrapolation.py), and the
FMUs step. Then each connected Real input is predicted once more, at t + h, by the polynomial of
its order through its values at t and before (for order 0: its value at t), and compared with the
value routed from the outputs the FMUs reached at t + h:

    err = max over inputs |u(t+h) - p(t+h)| / (tolerance + tolerance * |u(t+h)|)

the error the prediction makes over one step, O(h^(k+1)) for order k: a measure of the coupling
error the step commits (at order 0 it is OMSimulator's estimate: each input held over the step
against the output it is connected to at the step's end, scaled alike). err <= 1
accepts the step; otherwise every FMU is set back to its saved state, the buffers and the
extrapolation history are restored, and the step is tried again, shorter. Either way the next
step is h * clip(0.9 * err^(-1/(k+1)), 0.2, 2) within [min step, max step]. A step at the min
step is accepted whatever its error (counted in `forced`).

Time is t0 + n * min_step from an integer counter (each step a whole number of min steps), and an
event time (a release) is always a communication point: a step that would cross it ends on it,
and the inputs its component feeds (which may jump there) are left out of that step's estimate.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import ExitStack, suppress
from dataclasses import dataclass

import numpy as np

from vtol_cosim.errors import ConfigurationError, SimulationEnded
from vtol_cosim.master.algorithms import CoupledRun, FlatStep, SerialAlgorithm, raise_if_ended
from vtol_cosim.master.coupling_settings import CouplingSettings
from vtol_cosim.master.execution import TimeGrid
from vtol_cosim.master.extrapolation import Extrapolator, event_restarts, slot_settings
from vtol_cosim.master.routing import SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.plan.resolve import ComponentPlan, Plan

SAFETY, SHRINK_MIN, GROW_MAX = 0.9, 0.2, 2.0


@dataclass
class AdaptiveStats:
    """Steps accepted and rejected, accepted at the min step though too large an error, and step range [s]."""

    accepted: int = 0
    rejected: int = 0
    forced: int = 0
    smallest: float = math.inf
    largest: float = 0.0


def refuse_without_state(components: tuple[ComponentPlan, ...]) -> None:
    """One clear error, before any FMU is loaded, if one cannot have its state saved and restored
    (no rollback then): it must declare canGetAndSetFMUstate (FMI 1.0 has no FMU state)."""
    for component in components:
        capabilities = component.info.capabilities(component.interface)  # its interface's (issue 25)
        declared = getattr(capabilities, "canGetAndSetFMUstate", False)
        if component.info.fmi_version == "1.0" or not declared:
            raise ConfigurationError(
                f"{component.name} ({component.info.path.name}) does not declare canGetAndSetFMUstate: "
                "the adaptive algorithm needs to roll its steps back (use jacobi)",
                element="--algorithm",
            )


class AdaptiveJacobi(SerialAlgorithm):
    """Extrapolated Jacobi with error-controlled steps; its `points` do the stepping (see the module).

    `coupling`: its step control with explicit bounds (`CouplingSettings.for_step`).
    """

    name = "adaptive"

    def __init__(self, coupling: CouplingSettings) -> None:
        self._settings = coupling.extrapolation
        control = coupling.step_control
        self._tolerance, self._min, self._max = control.tolerance, control.min_step, control.max_step
        self._ended: SimulationEnded | None = None
        self._saved = None
        self.stats = AdaptiveStats()

    def buffers(self, plan: Plan) -> SignalBuffers:
        """The plain buffers, once the plan is checked (before any FMU is loaded): the extrapolation
        settings, and every FMU able to roll back."""
        refuse_without_state(plan.components)
        self._slot_settings = slot_settings(plan, self._settings)
        self._restarts = event_restarts(plan)
        self._events = [e.time for e in plan.events]
        self._slots = np.unique(np.concatenate([routes["Real"].target for routes in plan.routes])).astype(
            np.intp
        )
        return super().buffers(plan)

    def open_slaves(
        self, plan: Plan, buffers: SignalBuffers, stack: ExitStack, read_all: bool
    ) -> list[Slave]:
        slaves = super().open_slaves(plan, buffers, stack, read_all)
        stack.callback(self._free_saved)  # before the slaves are freed
        return slaves

    def start(self, run: CoupledRun) -> None:
        self._slaves = run.slaves
        self._router = run.router
        self._timings = run.timings
        self._calls = FlatStep(run.slaves)
        self._buffers = run.buffers
        self._inputs = run.buffers.inputs["Real"]
        self.extrapolator = Extrapolator(*self._slot_settings, self._restarts)
        self._exponent = 1.0 / (int(self.extrapolator.orders.max(initial=0)) + 1)

    def step(self, t: float, h: float) -> None:
        """The step to t + h has been done by `points`: only raise an FMU's end of the simulation."""
        if self._ended is not None:
            raise self._ended

    def points(self, planned: Iterator[tuple[float, int]], grid: TimeGrid) -> Iterator[tuple[float, int]]:
        """Each accepted communication point after the start, with the min steps done (instead of
        those `planned`): the run's step is the first one tried."""
        start, stop, delta = grid.start, grid.stop, self._min
        ticks_to_stop = math.ceil((stop - start) / delta - 1e-9)
        n, t = 0, start
        h_ticks = max(1, round(min(grid.step, self._max) / delta))
        max_ticks = max(1, math.floor(self._max / delta + 1e-9))
        events = [e for e in self._events if start < e < stop]
        while t < stop:
            target = min(n + h_ticks, ticks_to_stop)
            t_next = stop if target == ticks_to_stop else start + target * delta
            event = next((e for e in events if t < e < t_next - 1e-9 * delta), None)
            if event is not None:
                t_next = event
                target = math.floor((event - start) / delta + 1e-9)
            error = self._attempt(t, t_next - t)
            if error > 1.0 and t_next - t > delta * (1 + 1e-9) and self._ended is None:
                self._roll_back(t)
                self.stats.rejected += 1
                h_ticks = max(1, min(target - n - 1, math.floor((target - n) * self._factor(error))))
                continue
            self.stats.accepted += 1
            self.stats.forced += error > 1.0
            self.stats.smallest = min(self.stats.smallest, t_next - t)
            self.stats.largest = max(self.stats.largest, t_next - t)
            h_ticks = max(1, min(max_ticks, math.floor((target - n) * self._factor(error))))
            n, t = target, t_next  # on an event off the tick grid, n is the tick before it
            yield t, n
            if self._ended is not None:
                return

    def note(self) -> str:
        stats = self.stats
        if not stats.accepted:
            return ""
        return (
            f"adaptive steps: {stats.accepted} accepted, {stats.rejected} rejected and tried again shorter, "
            f"{stats.forced} accepted at the min step over the tolerance; steps "
            f"{stats.smallest * 1e3:g} to {stats.largest * 1e3:g} ms"
        )

    def _factor(self, error: float) -> float:
        if error == 0.0:
            return GROW_MAX
        return min(GROW_MAX, max(SHRINK_MIN, SAFETY * error**-self._exponent))

    def _attempt(self, t: float, h: float) -> float:
        """Save, step from t by h, and return the error estimate of the step (see the module)."""
        clock, calls = time.perf_counter, self._calls
        t0 = clock()
        self._router.route_all()
        self._saved = self._save(t)
        self.extrapolator.push(t, self._inputs)
        self.extrapolator.predict(h, self._inputs)
        t1 = clock()
        try:
            calls.set_and_step(t, h)
            calls.get(t + h)
        finally:
            t2 = clock()
            self._timings.fmi += t2 - t1
        if calls.ended:
            try:
                raise_if_ended(calls.ended)
            except SimulationEnded as ended:
                self._ended = ended
            return 0.0
        self._router.route_all()
        reached = self._inputs[self._slots]
        predicted = self._inputs.copy()
        self.extrapolator.evaluate(t + h, predicted)
        error = np.abs(reached - predicted[self._slots])
        scale = self._tolerance * (1.0 + np.abs(reached))
        jumped = self.extrapolator.jumps(t, t + h)
        if len(jumped):
            error[np.isin(self._slots, jumped)] = 0.0
        self._timings.routing += (t1 - t0) + (clock() - t2)
        return float(np.max(error / scale, initial=0.0))

    def _save(self, t: float):
        """Every FMU's state, the output buffers and the extrapolation history at t."""
        states = [slave.get_state(t) for slave in self._slaves]
        old = self._saved
        if old is not None:
            for slave, state in zip(self._slaves, old[0]):
                slave.free_state(state, t)
        outputs = {kind: values.copy() for kind, values in self._buffers.outputs.items()}
        return states, outputs, self.extrapolator.state()

    def _roll_back(self, t: float) -> None:
        states, outputs, history = self._saved
        for slave, state in zip(self._slaves, states):
            slave.set_state(state, t)
        for kind, values in outputs.items():
            self._buffers.outputs[kind][:] = values
        self.extrapolator.restore(history)

    def _free_saved(self) -> None:
        """Free the last saved states (before the FMUs are freed); never raises."""
        saved, self._saved = self._saved, None
        if saved is not None:
            for slave, state in zip(self._slaves, saved[0]):
                with suppress(Exception):  # freeing goes on after a failed FMU
                    slave.free_state(state, math.nan)
