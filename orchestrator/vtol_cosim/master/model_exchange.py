"""A model-exchange FMU (FMI 2.0 or 3.0) as a slave: the master integrates it over each communication step.

`ModelExchangeSlave` is a `Slave` (same batched gets and sets, same life cycle, same errors) whose
`step_call` integrates the FMU's continuous states from t to t + h with SUNDIALS CVode (BDF, the
one fmpy ships: `fmpy.sundials`; scipy's BDF where fmpy has none for the platform: ode_solvers.py),
handling its events as FMI 2.0 (3.2.2) and 3.0 (3.1) describe:

- after exitInitializationMode the FMU is in event mode: the event iteration (fmi2NewDiscreteStates
  or fmi3UpdateDiscreteStates until no further update is needed), then continuous-time mode;
- each communication step starts the solver afresh at t (the inputs, held over the step, may have
  jumped there) and integrates to t + h, stopping at the FMU's next time event if it lies within,
  and at a state event: a sign change of an event indicator, located by CVode's root finding;
- after each solver step fmi2CompletedIntegratorStep / fmi3CompletedIntegratorStep if the FMU needs
  it (it may ask for an event, or end the simulation);
- at an event: enterEventMode, the event iteration, enterContinuousTimeMode, the solver restarted
  from the states the FMU now has. An event at t + h itself is handled in the step: the outputs
  read at t + h are those after it (right limits), as in fmpy's simulate_fmu;
- terminateSimulation ends the run as a co-simulation FMU's end does (`SimulationEnded`);
- an FMU state (adaptive rollback, checkpoints) is the FMU's with the next time event beside it:
  the solver starts afresh at every step and holds nothing else.

The relative tolerance is the component's (`ComponentPlan.tolerance`, else `DEFAULT_TOLERANCE`);
the absolute one is it times each state's nominal value. It is given to the FMU too (FMI 2.0
setupExperiment, FMI 3.0 enterInitializationMode). A connected discrete input (FMI lets it change
only in event mode) that changes at a communication point is set in event mode, and the step
starts with that event's iteration; continuous inputs are set in continuous-time mode.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vtol_cosim.errors import ConfigurationError, FmuError, SimulationEnded, StepFailure
from vtol_cosim.master import ode_solvers
from vtol_cosim.master.fmi_api import ENDED, StepEnd
from vtol_cosim.master.routing import ReadWhole, SignalBuffers
from vtol_cosim.master.slave import BoundCall, Slave, native_groups
from vtol_cosim.plan.resolve import ComponentPlan
from vtol_cosim.ssp.archive import UnpackedFmus

DEFAULT_TOLERANCE = 1e-6
MAX_EVENT_ITERATIONS = 1000


_HEADER = struct.Struct("<?d")  # a serialised state's: a time event is due, its time


@dataclass(frozen=True)
class _State:
    """An FMU state of a model-exchange slave: the FMU's own and the next time event it gave."""

    fmu: Any
    next_event: float | None


class _Ended(Exception):
    """The FMU asked to end the simulation at `time`."""

    def __init__(self, time: float) -> None:
        self.time = time


class ModelExchangeSlave(Slave):
    """A component run through its FMU's model-exchange interface (see the module docstring)."""

    def __init__(
        self,
        plan: ComponentPlan,
        k: int,
        buffers: SignalBuffers,
        read_all: ReadWhole = True,
        folders: UnpackedFmus | None = None,
    ) -> None:
        if plan.info.fmi_version not in ("2.0", "3.0"):
            raise ConfigurationError(
                f"{plan.name}: FMI {plan.info.fmi_version} model exchange is not supported (FMI 2.0, 3.0)"
            )
        super().__init__(plan, k, buffers, read_all, folders)
        self._discrete = [  # per input batch (as Slave makes them): whether it sets a discrete input
            any(plan.info.variables[names[i]].variability != "continuous" for i in positions)
            for names, _ in buffers.input_layout(k).values()
            for positions in native_groups(plan, names).values()
        ]
        self._input_event = False
        self._last_discrete: list[np.ndarray | None] = []  # what each discrete batch set last
        self.relative_tolerance = plan.tolerance if plan.tolerance is not None else DEFAULT_TOLERANCE
        self.tolerance = self.relative_tolerance
        self._solver: Any = None
        self._next_event: float | None = None
        self._time = 0.0

    def _bind_step(self, dll) -> None:
        self.step_call = self._step
        self._step_end = StepEnd()
        self._cvode = ode_solvers.cvode_available()
        self.step_name = "CVode" if self._cvode else "scipy BDF"
        self.set_calls = [
            self._in_event_mode(call, batch) if discrete else call
            for call, batch, discrete in zip(self.set_calls, self._inputs, self._discrete)
        ]

    def _in_event_mode(self, bound: BoundCall, batch: Any) -> BoundCall:
        """The set of a batch holding discrete inputs: between steps only when a value changed, and
        then in event mode (entered here; the step starts with the event iteration), as FMI requires."""
        function, name, slave = bound
        index = len(self._last_discrete)
        self._last_discrete.append(None)

        def set_discrete() -> int:
            values, last = batch.slots[batch.positions], self._last_discrete[index]
            changed = last is None or not np.array_equal(values, last)
            if self._stepping:
                if not changed:
                    return 0  # not set again: FMI sets a discrete input in event mode only
                if not self._input_event:
                    self._call("EnterEventMode", self._time, self._instance.enterEventMode)
                    self._input_event = True
            self._last_discrete[index] = values.copy()
            return function()

        return set_discrete, name, slave

    # -- the FMI calls of model exchange, each checked as every call is ------------------------
    def _call(self, base: str, time: float | None, method: Callable[..., Any], *args: Any) -> Any:
        return self._through_fmpy(self.api.name(base), time, method, *args)

    def _event_iteration(self, time: float, enter: bool = True) -> None:
        """Event mode (entered unless it already is), discrete updates until none is needed, then
        continuous-time mode; the next time event is kept. `_Ended` if the FMU ends the simulation."""
        fmu = self._instance
        if enter:
            self._call("EnterEventMode", time, fmu.enterEventMode)
        update = "NewDiscreteStates" if self.api.version == "2.0" else "UpdateDiscreteStates"
        method = fmu.newDiscreteStates if self.api.version == "2.0" else fmu.updateDiscreteStates
        for _ in range(MAX_EVENT_ITERATIONS):
            again, terminate, _nominals, _values, next_defined, next_time = self._call(update, time, method)
            if terminate:
                raise _Ended(time)
            if not again:
                break
        else:
            raise FmuError(
                self.name, self.api.name(update), time, f"no fixed point in {MAX_EVENT_ITERATIONS} iterations"
            )
        self._next_event = float(next_time) if next_defined else None
        self._call("EnterContinuousTimeMode", time, fmu.enterContinuousTimeMode)

    def exit_initialization_mode(self, time: float) -> None:
        super().exit_initialization_mode(time)
        try:
            self._event_iteration(time, enter=False)
        except _Ended:
            raise FmuError(
                self.name,
                self.api.name("ExitInitializationMode"),
                time,
                "the FMU ended the simulation at its initial event",
            ) from None
        self._time = time
        self._solver = self._make_solver(time)

    # -- the solver --------------------------------------------------------------------------
    def _counts(self) -> tuple[int, int]:
        """(continuous states, event indicators): FMI 3.0 asks the instance (structural parameters
        may size them), FMI 2.0 reads the modelDescription."""
        if self.api.version == "3.0":
            fmu = self._instance
            return (
                self._call("GetNumberOfContinuousStates", self._time, fmu.getNumberOfContinuousStates),
                self._call("GetNumberOfEventIndicators", self._time, fmu.getNumberOfEventIndicators),
            )
        description = self.plan.info.description
        return description.numberOfContinuousStates, description.numberOfEventIndicators

    def _make_solver(self, time: float) -> Any:
        fmu, slave, call = self._instance, self, self._call
        nx, nz = self._counts()
        derivatives = (
            ("GetDerivatives", fmu.getDerivatives)
            if self.api.version == "2.0"
            else ("GetContinuousStateDerivatives", fmu.getContinuousStateDerivatives)
        )
        calls = ode_solvers.ModelCalls(
            get_x=lambda x, n: call("GetContinuousStates", slave._time, fmu.getContinuousStates, x, n),
            set_x=lambda x, n: call("SetContinuousStates", slave._time, fmu.setContinuousStates, x, n),
            get_dx=lambda dx, n: call(derivatives[0], slave._time, derivatives[1], dx, n),
            get_z=lambda z, n: call("GetEventIndicators", slave._time, fmu.getEventIndicators, z, n),
            get_nominals=lambda x, n: call(
                "GetNominalsOfContinuousStates", slave._time, fmu.getNominalsOfContinuousStates, x, n
            ),
            set_time=lambda t: call("SetTime", t, fmu.setTime, t),
        )
        return ode_solvers.make_solver(nx, nz, calls, time, self.relative_tolerance, self._cvode)

    def _advance(self, time: float, target: float) -> tuple[bool, float]:
        """One solver call from `time` towards `target`: (a state event was found, the time reached)."""
        try:
            state_event, reached = self._solver.step(time, target)
        except FmuError:
            raise
        except Exception as error:  # noqa: BLE001 - the solver's own failure, said in one line
            raise StepFailure(self.name, self.step_name, time, str(error)) from None
        self._time = reached
        self._call("SetTime", reached, self._instance.setTime, reached)
        return state_event, reached

    def _completed_step(self, time: float) -> bool:
        """completedIntegratorStep if the FMU needs it: whether it asks for an event."""
        if not self.plan.info.description.modelExchange.needsCompletedIntegratorStep:
            return False
        event, terminate = self._call(
            "CompletedIntegratorStep", time, self._instance.completedIntegratorStep, True
        )
        if terminate:
            raise _Ended(time)
        return bool(event)

    def _integrate(self, t: float, t_end: float) -> None:
        """From t to t_end (see the module docstring); the FMU is left at t_end in continuous-time mode."""
        eps = 1e-12 * max(1.0, abs(t_end))
        time = t
        self._time = t
        if self._input_event:  # a discrete input changed at t: its event, in event mode already
            self._input_event = False
            self._event_iteration(t, enter=False)
        self._solver.reset(t)  # the states as the FMU has them, the inputs set for this step
        while time < t_end - eps:
            target = t_end
            if self._next_event is not None and self._next_event < t_end + eps:
                target = self._next_event
                if target <= time + eps:
                    raise FmuError(
                        self.name,
                        self.step_name,
                        time,
                        f"next time event {target!r} is not after t = {time!r}",
                    )
            state_event, time = self._advance(time, target)
            step_event = self._completed_step(time)
            time_event = self._next_event is not None and time >= self._next_event - eps
            if state_event or time_event or step_event:
                self._event_iteration(time)
                self._solver.reset(time)
        if time != t_end:  # within eps of it: the outputs are read at t_end
            self._time = t_end
            self._call("SetTime", t_end, self._instance.setTime, t_end)

    def _step(self, t: float, h: float, no_prior_state: int = 1) -> int:
        """The communication step from t by h: 0, or `ENDED` if the FMU ended the simulation in it."""
        try:
            self._integrate(t, t + h)
        except _Ended as ended:
            self._step_end.ended, self._step_end.last_time = True, ended.time
            return ENDED
        return 0

    def check_step(self, status: int, t: float, h: float) -> None:
        if status == ENDED:
            last = self._step_end.last_time
            completed = last is not None and last >= t + h - 1e-9 * h
            raise SimulationEnded(self.name, self.step_name, t + h if completed else t, "terminateSimulation")
        super().check_step(status, t, h)

    # -- FMU state: the FMU's, and the next time event beside it ------------------------------
    def get_state(self, time: float) -> _State:
        return _State(super().get_state(time), self._next_event)

    def set_state(self, state: _State, time: float) -> None:
        super().set_state(state.fmu, time)
        self._restored(state.next_event, time)

    def free_state(self, state: _State, time: float) -> None:
        super().free_state(state.fmu, time)

    def serialize_state(self, time: float) -> bytes:
        """The FMU's serialised state after our header: whether a time event is due, and when."""
        due = self._next_event is not None
        return _HEADER.pack(due, self._next_event if due else 0.0) + super().serialize_state(time)

    def restore_state(self, data: bytes, time: float) -> None:
        due, next_event = _HEADER.unpack_from(data)
        super().restore_state(data[_HEADER.size :], time)
        self._restored(next_event if due else None, time)

    def _restored(self, next_event: float | None, time: float) -> None:
        """After a state was set: its time event, its time; discrete inputs are set again (in event mode)."""
        self._next_event, self._time = next_event, time
        self._last_discrete = [None] * len(self._last_discrete)
