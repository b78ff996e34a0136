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

Disturbances. An input whose miss is over the tolerance even at the min step is one no step the
run allows can predict: a gust (the Wind FMU's turbulence is white noise held over 2 ms and
shaped, so its one-step miss shrinks like sqrt(h), not h^(k+1)), or a transient faster than the
min step. Once an input has forced DISTURBANCE_STEPS steps at the min step it is left out of the
estimate for the rest of the run (it is still extrapolated as set), and the run's note says so and
names it, and warns that the step cannot pay then: the inputs left in follow the disturbance too
(in wind the rates, rotor speeds and velocities follow the gusts), so the misses that set the
steps are the disturbance's, not the coupling error (measured in docs/adaptive-step.md). A run
that still spends most of its steps at the min step over the tolerance says so too, naming the
inputs that forced them; the note always names the inputs that most often had the largest miss.
"""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from contextlib import ExitStack, suppress
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from vtol_cosim.errors import ConfigurationError, SimulationEnded
from vtol_cosim.master.algorithms import CoupledRun, FlatStep, SerialAlgorithm, raise_if_ended
from vtol_cosim.master.coupling_settings import CouplingSettings
from vtol_cosim.master.extrapolation import Extrapolator, event_restarts, slot_settings
from vtol_cosim.master.routing import ReadWhole, SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.master.time_grid import TimeGrid
from vtol_cosim.plan.resolve import ComponentPlan, Plan
from vtol_cosim.ssp.archive import UnpackedFmus

SAFETY, SHRINK_MIN, GROW_MAX = 0.9, 0.2, 2.0
DISTURBANCE_STEPS = 50  # min steps over the tolerance that make an input a disturbance (see the module)


@dataclass
class AdaptiveStats:
    """Steps accepted and rejected, accepted at the min step though too large an error, and step range
    [s]; per input, the steps it forced at the min step, and the inputs left out as disturbances with
    the time [s] they were."""

    accepted: int = 0
    rejected: int = 0
    forced: int = 0
    smallest: float = math.inf
    largest: float = 0.0
    forced_by: dict[str, int] = field(default_factory=dict)
    limited_by: dict[str, int] = field(default_factory=dict)  # accepted steps whose largest miss it was
    disturbances: dict[str, float] = field(default_factory=dict)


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
                element="algorithm",
            )


class AdaptiveJacobi(SerialAlgorithm):
    """Extrapolated Jacobi with error-controlled steps; its `points` do the stepping (see the module).

    `coupling`: its step control with explicit bounds (`CouplingSettings.for_run`).
    """

    name = "adaptive"

    def __init__(self, coupling: CouplingSettings) -> None:
        self._settings = coupling.extrapolation
        control = coupling.step_control
        self._tolerance, self._min, self._max = control.tolerance, control.min_step, control.max_step
        self._ended: SimulationEnded | None = None
        self._saved: tuple[list[Any], dict[str, np.ndarray], Any] | None = None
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
        offsets = plan.input_offsets["Real"]
        names = {
            offsets[k] + i: f"{c.name}.{n}"
            for k, c in enumerate(plan.components)
            for i, n in enumerate(c.inputs["Real"])
        }
        self._names = [names[int(slot)] for slot in self._slots]
        self._ratios = np.zeros(len(self._slots))
        return super().buffers(plan)

    def open_slaves(
        self,
        plan: Plan,
        buffers: SignalBuffers,
        stack: ExitStack,
        read_all: tuple[ReadWhole, ...],
        folders: UnpackedFmus,
    ) -> list[Slave]:
        slaves = super().open_slaves(plan, buffers, stack, read_all, folders)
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
        assert self._min is not None and self._max is not None  # explicit: CouplingSettings.for_step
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
            if len(self._ratios) and error > 0.0:
                name = self._names[int(np.argmax(self._ratios))]
                self.stats.limited_by[name] = self.stats.limited_by.get(name, 0) + 1
            if error > 1.0:
                self.stats.forced += 1
                self._count_forced(t_next)
            self.stats.smallest = min(self.stats.smallest, t_next - t)
            self.stats.largest = max(self.stats.largest, t_next - t)
            h_ticks = max(1, min(max_ticks, math.floor((target - n) * self._factor(error))))
            n, t = target, t_next  # on an event off the tick grid, n is the tick before it
            yield t, n
            if self._ended is not None:
                return

    def _count_forced(self, t: float) -> None:
        """Charge a step forced at the min step to the inputs over the tolerance; leave out of the
        estimate those that have forced DISTURBANCE_STEPS (see the module)."""
        over = np.flatnonzero(self._ratios > 1.0)
        for k in over.tolist():
            name = self._names[k]
            count = self.stats.forced_by[name] = self.stats.forced_by.get(name, 0) + 1
            if count >= DISTURBANCE_STEPS:
                self.stats.disturbances[name] = t
        keep = np.array([name not in self.stats.disturbances for name in self._names], dtype=bool)
        if not keep.all():
            self._slots, self._ratios = self._slots[keep], self._ratios[keep]
            self._names = [name for name, kept in zip(self._names, keep) if kept]

    def note(self) -> str:
        """The step counts, and a warning line for each thing the step control could not do."""
        stats = self.stats
        if not stats.accepted:
            return ""
        lines = [
            f"adaptive steps: {stats.accepted} accepted, {stats.rejected} rejected and tried again shorter, "
            f"{stats.forced} accepted at the min step over the tolerance; steps "
            f"{stats.smallest * 1e3:g} to {stats.largest * 1e3:g} ms",
            "largest miss: " + _shares(stats.limited_by, stats.accepted),
        ]
        if stats.disturbances:
            names = ", ".join(f"{n} (from {t:g} s)" for n, t in stats.disturbances.items())
            lines.append(
                f"warning: left out of the step's error estimate, over the tolerance even at the min step "
                f"{DISTURBANCE_STEPS} times (a disturbance, such as gusts, that no allowed step predicts; "
                f"its coupling error is not controlled): {names}"
            )
            lines.append(
                "warning: with such a disturbance the adaptive step cannot pay: the inputs left in the "
                "estimate follow it too, so their misses, not the coupling error, set the steps, and it "
                "takes about as many steps as fixed-step jacobi (staggered in wind: 1.13 times those of "
                "10 ms jacobi at the default tolerance, docs/adaptive-step.md); prefer jacobi"
            )
        if 2 * stats.forced > stats.accepted:
            drivers = sorted(stats.forced_by.items(), key=lambda item: -item[1])[:5]
            lines.append(
                f"warning: most steps ({stats.forced} of {stats.accepted}) were taken at the min step over "
                "the tolerance, forced by "
                + ", ".join(f"{n} ({k})" for n, k in drivers)
                + ": raise --tolerance or lower --min-step"
            )
        return "\n  ".join(lines)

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
        self._ratios = error / scale
        self._timings.routing += (t1 - t0) + (clock() - t2)
        return float(np.max(self._ratios, initial=0.0))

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
        assert self._saved is not None  # the attempt being rolled back saved it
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


def _shares(counts: dict[str, int], total: int, most: int = 3) -> str:
    """'A 61 %, B 30 %, C 9 %': the inputs that most often had a step's largest miss."""
    top = sorted(counts.items(), key=lambda item: -item[1])[:most]
    return ", ".join(f"{name} {100 * k / max(total, 1):.0f} %" for name, k in top) or "none"
