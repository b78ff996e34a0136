"""The execution: owns time, initialises the FMUs consistently, steps them and feeds the recorder.

Time is t0 + n*h from an integer step counter, never accumulated. A communication step that
would cross an event time (a release, from the parameters the SSD marks as event times) is split
there, so a communication point lands exactly on it; the grid after it is unchanged.
One step reads top to bottom in `_loop` and the algorithm's `step`: route the outputs at t through
the connections, set inputs, step each FMU, read the outputs at t + h, check them, record at t + h.
The algorithm (master/algorithms.py: its interface and registry) provides the buffers and the
slaves and does the steps; whatever it owns besides (another process) is its own business.
"""

from __future__ import annotations

import math
import time as wall
from collections.abc import Callable, Iterator
from contextlib import ExitStack
from dataclasses import dataclass, field

import numpy as np

from vtol_cosim.errors import ConfigurationError, InitializationError, SimulationEnded, StepFailure
from vtol_cosim.master.algorithms import CoupledRun, CouplingAlgorithm, StepTimings, make_algorithm
from vtol_cosim.master.checkpoint import CheckpointSession
from vtol_cosim.master.interrupts import pending_signals, raise_if_interrupted
from vtol_cosim.master.routing import Router
from vtol_cosim.master.slave import Slave
from vtol_cosim.outputs.recorders import Recorder, Sink
from vtol_cosim.plan.resolve import SIGNAL_TYPES, Plan

MAX_INITIALIZATION_ITERATIONS = 20
MAX_STEPS = 1e8
Place = dict[str, str]  # ConfigurationError's file and element: where a time came from


@dataclass(frozen=True)
class TimeGrid:
    """Start, stop and communication step [s], checked when made (the one check of a run's times):
    finite, stop after start, step positive and not longer than the run, at most `MAX_STEPS` steps.

    `places` says where each came from, for the messages: "start", "stop", "step" and "steps"
    (what to blame for too many steps) -> ConfigurationError's `file`, `element` (default:
    `--stop`, `--step`; the steps blame the step's place)."""

    start: float
    stop: float
    step: float
    places: dict[str, Place] = field(default_factory=dict, compare=False, repr=False)

    def _refuse(self, what: str, message: str) -> ConfigurationError:
        default = (
            self.places.get("step", {"element": "--step"}) if what == "steps" else {"element": f"--{what}"}
        )
        return ConfigurationError(message, **self.places.get(what, default))

    def __post_init__(self) -> None:
        start, stop, step = self.start, self.stop, self.step
        for name in ("start", "stop", "step"):
            if not math.isfinite(getattr(self, name)):
                raise self._refuse(name, f"must be finite, not {getattr(self, name)!r}")
        if stop <= start:
            raise self._refuse("stop", f"stop time {stop:g} s must be after the start time {start:g} s")
        if step <= 0:
            raise self._refuse("step", f"step must be positive, not {step:g} s")
        if step > stop - start:
            raise self._refuse("step", f"step {step:g} s is longer than the run ({start:g} s to {stop:g} s)")
        steps = (stop - start) / step
        if steps > MAX_STEPS:
            run = f"{start:g} s to {stop:g} s at a step of {step:g} s"
            raise self._refuse("steps", f"{run} is {steps:.3g} steps, more than {MAX_STEPS:.0e}")

    @property
    def steps(self) -> int:
        """Grid steps; the last one is shortened to end exactly on `stop`."""
        return max(1, math.ceil((self.stop - self.start) / self.step - 1e-9))

    def point(self, n: int) -> float:
        return min(self.start + n * self.step, self.stop)


@dataclass
class ExecutionReport:
    """What a finished (or failed) execution did: points recorded, last time, where the time went."""

    grid_steps: int = 0
    communication_points: int = 0
    end_time: float = 0.0
    timings: StepTimings = field(default_factory=StepTimings)
    recording: float = 0.0
    wall_time: float = 0.0
    initialization_iterations: int = 0
    ended: str | None = None  # the note of an FMU that ended the simulation, if one did
    note: str = ""  # what the algorithm says of its steps (an adaptive step's counts), if anything


def event_points(plan: Plan, grid: TimeGrid) -> list[float]:
    """Event times strictly inside the run that are not already grid points, sorted."""
    tolerance = 1e-9 * grid.step
    points = []
    for event in plan.events:
        if not grid.start + tolerance < event.time < grid.stop - tolerance:
            continue
        n = round((event.time - grid.start) / grid.step)
        if abs(grid.point(n) - event.time) <= tolerance:
            continue
        if not points or event.time - points[-1] > tolerance:
            points.append(event.time)
    return points


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a, b, equal_nan=True))


def _elementwise_same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a == b) | (np.isnan(a) & np.isnan(b))


class Execution:
    """One run of a plan: use `run()`; every FMU instance (and whatever the algorithm owns) is freed
    on every path.

    `algorithm`: a name of the registry (one process) or an algorithm `make_algorithm` made (e.g.
    with two processes, maybe started early so that its start-up overlapped the caller's reading
    of the system); this run owns it.
    """

    def __init__(
        self,
        plan: Plan,
        grid: TimeGrid,
        algorithm: str | CouplingAlgorithm = "jacobi",
        sinks: list[Sink] | None = None,
        progress: Callable[[float], None] | None = None,
        checkpoints: CheckpointSession | None = None,
    ) -> None:
        self.plan = plan
        self.grid = grid
        self.algorithm = make_algorithm(algorithm, grid.steps) if isinstance(algorithm, str) else algorithm
        self._adopted = None if checkpoints is None else checkpoints.adopt(plan, grid)  # kept.py
        self.buffers = self.algorithm.buffers(plan) if self._adopted is None else self._adopted.buffers
        self.recorder = Recorder(plan, self.buffers, sinks or [])
        self.report = ExecutionReport()
        self._progress = progress
        self._checkpoints = checkpoints
        self._real_outputs = self.buffers.outputs["Real"]
        self._zeros = np.zeros_like(self._real_outputs)

    def run(self) -> ExecutionReport:
        started = wall.perf_counter()
        algorithm = self.algorithm
        session, adopted, self._adopted = self._checkpoints, self._adopted, None
        with ExitStack() as stack:
            stack.enter_context(algorithm)  # first in, last out: after every slave is freed
            algorithm.start_early()
            owner = stack.enter_context(ExitStack())  # frees the slaves, unless they are kept
            if adopted is None:
                slaves = algorithm.open_slaves(self.plan, self.buffers, owner, self.recorder.active)
            else:
                owner.enter_context(adopted.owner)
                slaves = adopted.slaves
            router = Router(self.plan, self.buffers)
            self.recorder.open()
            stack.callback(self.recorder.close)
            with np.errstate(invalid="ignore", over="ignore"):  # non-finite outputs are ours to report
                if adopted is None:
                    self._initialize(slaves, router)
                keep = session is not None and session.keep
                if keep:  # the outputs at the start, as the next run that takes these instances checks them
                    start_row = session.start_row(self) if adopted is None else adopted.start_row
                algorithm.start(CoupledRun(self.plan, self.buffers, slaves, router, self.report.timings))
                self._fly(algorithm, slaves, adopted is not None)
            if keep and self.report.ended is None:
                session.keep_instances(self, slaves, start_row, owner.pop_all())
        self.report.wall_time = wall.perf_counter() - started
        return self.report

    def _initialize(self, slaves: list[Slave], router: Router) -> None:
        """Instantiate, setupExperiment, parameters and start values, initialisation mode with outputs
        propagated until they settle (the order of fmpy and libcosim: some FMUs reset their variables
        in setupExperiment, so values set before it would be lost)."""
        t0 = self.grid.start
        for slave in slaves:
            slave.instantiate()
            slave.setup_experiment(t0, self.grid.stop)
            slave.set_parameters()
        for slave in slaves:
            slave.enter_initialization_mode(t0)
        previous: list[np.ndarray] | None = None
        previous_strings: list[str] | None = None
        for iteration in range(1, MAX_INITIALIZATION_ITERATIONS + 1):  # noqa: B007 - read after the loop
            for slave in slaves:
                slave.get_all_outputs(t0)
            current = [self.buffers.outputs[t].copy() for t in SIGNAL_TYPES]
            strings = list(self.buffers.outputs.get("String", ()))  # connected String outputs settle too
            if previous is not None and all(map(_same, previous, current)) and strings == previous_strings:
                break
            previous, previous_strings = current, strings
            router.route_all()
            for slave in slaves:
                slave.set_inputs(t0)
        else:
            for slave in slaves:
                slave.get_all_outputs(t0)
            changing = [
                self.buffers.output_name(t, int(position))
                for t, before in zip(SIGNAL_TYPES, previous)
                for position in np.flatnonzero(~_elementwise_same(before, self.buffers.outputs[t]))
            ]
            raise InitializationError(
                f"outputs did not settle in {MAX_INITIALIZATION_ITERATIONS} "
                f"initialisation iterations: {', '.join(changing[:5])}"
            )
        self.report.initialization_iterations = iteration
        for slave in slaves:
            slave.exit_initialization_mode(t0)
        for slave in slaves:
            slave.get_all_outputs(t0)
        self._check_finite(t0)
        self._record(t0)

    def _fly(self, algorithm: CouplingAlgorithm, slaves: list[Slave], adopted: bool = False) -> None:
        """Fly to the stop; with checkpoints, continue one first and stop at each save (checkpoint.py).
        `adopted`: the slaves are instances kept from an earlier run, not initialised by this one."""
        session = self._checkpoints
        if session is None:
            self._loop(algorithm)
            return
        if session.resume is not None:
            session.restore(self, slaves, adopted)
        for t in session.times:
            self._loop(algorithm, until=t)
            if self.report.ended or self.report.end_time != t:
                return
            session.save(self, slaves, t)
        self._loop(algorithm)

    def points_between(self, after: float, until: float = math.inf) -> Iterator[tuple[float, int]]:
        """Each communication point t with after < t <= until, and the grid steps done once it is
        reached: t0 + n*h from the counter (the last one on the stop time), event times in between (0)."""
        start, h, stop = self.grid.start, self.grid.step, self.grid.stop
        events = [e for e in event_points(self.plan, self.grid) if e > after]
        next_event = 0
        first = max(1, math.floor((after - start) / h))
        while self.grid.point(first) <= after:
            first += 1
        for n in range(first, self.grid.steps + 1):
            t_grid = min(start + n * h, stop)
            while next_event < len(events) and events[next_event] < t_grid:
                if events[next_event] > until:
                    return
                yield events[next_event], 0
                next_event += 1
            if t_grid > until:
                return
            yield t_grid, n

    def _loop(self, algorithm: CouplingAlgorithm, until: float = math.inf) -> None:
        """Step to each point (up to `until`), check the outputs, record; the report is brought up to
        date on any exit."""
        report, step, sample = (
            self.report,
            algorithm.step,
            self.recorder.sample if self.recorder.active else None,
        )
        finite, outputs, zeros, clock = math.isfinite, self._real_outputs, self._zeros, wall.perf_counter
        progress, report_every = self._progress, max(1, self.grid.steps // 200)
        signals = pending_signals  # Ctrl-C and SIGTERM are honoured at the next point (interrupts.py)
        t, points, recording = report.end_time, 0, 0.0
        try:
            for t_next, n in algorithm.points(self.points_between(t, until), self.grid):
                try:
                    step(t, t_next - t)
                except SimulationEnded as ended:
                    self._end(ended, t, t_next, n)
                    if ended.time > t + 0.5 * (t_next - t):  # the step was completed: keep its results
                        points += 1
                        t = t_next
                    break
                if not finite(outputs.dot(zeros)):
                    self._check_finite(t_next)
                if sample is not None:
                    started = clock()
                    sample(t_next)
                    recording += clock() - started
                t = t_next
                points += 1
                if signals:
                    raise_if_interrupted(t)
                if n:
                    report.grid_steps = n
                    if progress is not None and n % report_every == 0:
                        progress(t)
        finally:
            report.communication_points += points
            report.end_time = t
            report.recording += recording
            report.note = algorithm.note()

    def _end(self, ended: SimulationEnded, t: float, t_next: float, n: int) -> None:
        """An FMU ended the simulation in the step from t to t_next: record t_next if that step was
        completed, and note who ended the run and when."""
        end_time = t_next if ended.time > t + 0.5 * (t_next - t) else t
        if end_time == t_next:
            self._check_finite(t_next)
            if self.recorder.active:
                self.recorder.sample(t_next)
            if n:
                self.report.grid_steps = n
        fmu = self.plan.components[self.plan.index(ended.component)].info.path.name
        at = f"at t = {end_time:.9g} s ({ended.call}: {ended.detail})"
        self.report.ended = f"{ended.component} ({fmu}) ended the simulation {at}"

    def _record(self, t: float) -> None:
        if self.recorder.active:
            clock = wall.perf_counter()
            self.recorder.sample(t)
            self.report.recording += wall.perf_counter() - clock
        self.report.communication_points += 1
        self.report.end_time = t

    def _check_finite(self, t: float) -> None:
        """Raise a StepFailure naming the first Real output that is inf or NaN at time t."""
        # outputs . 0 is 0 unless an output is inf or NaN (0 * inf is NaN): the cheapest test in numpy
        if math.isfinite(self._real_outputs.dot(self._zeros)):
            return
        bad = next(k for k, v in enumerate(self._real_outputs) if not math.isfinite(v))
        component, _, variable = self.buffers.output_name("Real", bad).partition(".")
        raise StepFailure(component, "fmi2GetReal", t, f"output '{variable}' is {self._real_outputs[bad]}")
