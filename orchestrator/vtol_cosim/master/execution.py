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
from typing import TYPE_CHECKING

import numpy as np

from vtol_cosim.errors import FmuError, InitializationError, SimulationEnded, StepFailure
from vtol_cosim.master.algorithms import CoupledRun, CouplingAlgorithm, StepTimings
from vtol_cosim.master.compiled_loop import DONE, MAX_CHUNK, NOT_FINITE, CompiledLoop
from vtol_cosim.master.registry import make_algorithm
from vtol_cosim.master.routing import Router
from vtol_cosim.master.slave import Slave
from vtol_cosim.master.time_grid import TimeGrid, event_points
from vtol_cosim.outputs.recorders import BLOCK_ROWS, Recorder, Sink
from vtol_cosim.plan.resolve import SIGNAL_TYPES, Plan
from vtol_cosim.ssp.archive import UnpackedFmus

if TYPE_CHECKING:
    from vtol_cosim.master.kept import KeptInstances

MAX_INITIALIZATION_ITERATIONS = 20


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
    compiled: bool = False  # whether the compiled loop flew the steps (compiled_loop.py)


def _completed(ended: SimulationEnded, t: float, t_next: float) -> bool:
    """Whether the FMU that ended the simulation in the step from t to t_next completed that step."""
    return ended.time is not None and ended.time > t + 0.5 * (t_next - t)


def _reset_all(slaves: list[Slave], plan: Plan) -> bool:
    """Reset kept instances for a run of `plan` from the start (kept.py); False if an FMU refused."""
    try:
        for slave, component in zip(slaves, plan.components):
            slave.reset(component)
    except FmuError:
        return False
    return True


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.array_equal(a, b, equal_nan=True))


def _elementwise_same(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    same: np.ndarray = (a == b) | (np.isnan(a) & np.isnan(b))
    return same


Observer = Callable[[float], None]  # called with t after every communication point
CHUNK_SECONDS = 0.002  # [s] a compiled loop's call aims at: the checks run about this often


def _next_chunk(size: int, flown: int, seconds: float) -> int:
    """The points of the next compiled call: about CHUNK_SECONDS' worth at the pace of the last one,
    at most doubling, between 1 and MAX_CHUNK."""
    if flown < size:  # the last call was cut short (the recorder's block, the end): same pace
        return size
    pace = seconds / flown if seconds > 0 else 0.0
    wanted = MAX_CHUNK if pace == 0.0 else int(CHUNK_SECONDS / pace)
    return max(1, min(MAX_CHUNK, 2 * size, wanted))


class Execution:
    """One run of a plan, the centre of the master: it knows the plan, the time grid, the algorithm,
    the recorder and the observers, and nothing else (no files, no signals, no summary).

    Either `run()` (initialise, fly to the stop, free) or step by step: `initialize()`, then
    `advance(until)` as often as wanted, then `close()` (or use it as a context manager). Every
    FMU instance (and whatever the algorithm owns) is freed on every path.

    `algorithm`: a name of the registry (one process) or an algorithm `make_algorithm` made (e.g.
    with two processes, maybe started early so that its start-up overlapped the caller's reading
    of the system); this run owns it. `observers` are called with t after every communication
    point (the start included); one that raises stops the run there, as a failing FMU does.
    `instances`: FMU instances an earlier run kept (kept.py), taken instead of making new ones:
    as they are, initialised and stepped (`adopted`: a run that continues a checkpoint), or with
    `reset` terminated, reset (fmi2Reset, fmi3Reset) and initialised as new ones for a run from
    the start (new ones are made if an FMU refuses the reset); the same results either way.
    `release_instances` hands this run's over to the caller. `recorded`: the columns the sinks get
    (None: every output). `folders`: where the FMUs are unpacked, the session's (`vtol_cosim.Session`;
    default: folders of this execution's own, removed as its instances are freed).
    """

    def __init__(
        self,
        plan: Plan,
        grid: TimeGrid,
        algorithm: str | CouplingAlgorithm = "jacobi",
        sinks: list[Sink] | None = None,
        progress: Callable[[float], None] | None = None,
        instances: KeptInstances | None = None,
        recorded: tuple[str, ...] | None = None,
        reset: bool = False,
        folders: UnpackedFmus | None = None,
        compiled: bool = True,
    ) -> None:
        self.plan = plan
        self._folders = UnpackedFmus() if folders is None else folders
        self.grid = grid
        self.algorithm = make_algorithm(algorithm, grid.steps) if isinstance(algorithm, str) else algorithm
        self._instances = instances
        self._reset = reset
        self.adopted = instances is not None and not reset
        self.buffers = self.algorithm.buffers(plan) if instances is None else instances.buffers
        self.recorder = Recorder(plan, self.buffers, sinks or [], recorded)
        self.report = ExecutionReport()
        self.observers: list[Observer] = []
        self.checks: list[Observer] = []
        self._progress = progress
        self._compiled_wanted = compiled
        self._compiled: CompiledLoop | None = None
        self._real_outputs = self.buffers.outputs["Real"]
        self._zeros = np.zeros_like(self._real_outputs)
        self._stack: ExitStack | None = None
        self._owner: ExitStack | None = None
        self.slaves: list[Slave] = []

    def __enter__(self) -> Execution:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def initialized(self) -> bool:
        return self._stack is not None

    def run(self) -> ExecutionReport:
        """Initialise, fly to the stop, free."""
        started = wall.perf_counter()
        self.initialize()
        try:
            self.advance()
        finally:
            self.close()
        self.report.wall_time = wall.perf_counter() - started
        return self.report

    def initialize(self) -> None:
        """Load and initialise every FMU (or take the instances an earlier run kept, reset and
        initialised again if `reset`), record the start and hand the slaves to the algorithm."""
        if self._stack is not None:
            raise RuntimeError("the execution is initialised already")
        algorithm = self.algorithm
        adopted, self._instances = self._instances, None
        stack = ExitStack()
        try:
            stack.enter_context(algorithm)  # first in, last out: after every slave is freed
            algorithm.start_early()
            owner = stack.enter_context(ExitStack())  # frees the slaves, unless they are kept
            fresh = adopted is None
            if adopted is not None:
                owner.enter_context(adopted.owner)
                slaves = adopted.slaves
                if self._reset and not _reset_all(slaves, self.plan):  # an FMU refused: new ones then
                    owner.close()
                    fresh = True
            if fresh:
                slaves = algorithm.open_slaves(
                    self.plan, self.buffers, owner, self.recorder.reads_all, self._folders
                )
            router = Router(self.plan, self.buffers)
            self.recorder.open()
            stack.callback(self.recorder.close)
            with np.errstate(invalid="ignore", over="ignore"):  # non-finite outputs are ours to report
                if fresh or self._reset:
                    self._initialize(slaves, router, instantiate=fresh)
                algorithm.start(CoupledRun(self.plan, self.buffers, slaves, router, self.report.timings))
            if self._compiled_wanted:
                kernel = getattr(algorithm, "compiled_kernel", lambda: None)()
                self._compiled = CompiledLoop.build(kernel, slaves, router, self.buffers, self.recorder)
        except BaseException:
            stack.close()
            raise
        self._stack, self._owner, self.slaves = stack, owner, slaves

    def advance(self, until: float = math.inf) -> None:
        """Fly to the last communication point at or before `until` (the stop by default); nothing
        once an FMU has ended the simulation."""
        if self._stack is None:
            raise RuntimeError("initialize() the execution first")
        if self.report.ended is not None:
            return
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite outputs are ours to report
            if self._compiled is not None and not self.observers:
                self._fly_compiled(self._compiled, self.algorithm, until)
            else:
                self._loop(self.algorithm, until)

    def close(self) -> None:
        """Free every FMU instance and whatever the algorithm owns; closing twice does nothing."""
        stack, self._stack = self._stack, None
        if stack is not None:
            stack.close()

    def release_instances(self) -> ExitStack:
        """Hand the FMU instances over to the caller (to keep them for a next run, kept.py): the stack
        returned frees them, `close` then leaves them alone."""
        if self._owner is None:
            raise RuntimeError("initialize() the execution first")
        return self._owner.pop_all()

    def _initialize(self, slaves: list[Slave], router: Router, instantiate: bool = True) -> None:
        """Instantiate (unless they are reset instances), setupExperiment, parameters and start values,
        initialisation mode with outputs propagated until they settle (the order of fmpy and libcosim:
        some FMUs reset their variables in setupExperiment, so values set before it would be lost)."""
        t0 = self.grid.start
        for slave in slaves:
            if instantiate:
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
            assert previous is not None  # more than one iteration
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

    def points_between(self, after: float, until: float = math.inf) -> Iterator[tuple[float, int]]:
        """Each communication point t with after < t <= until, and the grid steps done once it is
        reached: t0 + n*h from the counter (the last one on the stop time), event times in between (0)."""
        start, h, stop = self.grid.start, self.grid.step, self.grid.stop
        if after >= stop:
            return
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
        observers = self.observers + self.checks
        t, points, recording = report.end_time, 0, 0.0
        try:
            for t_next, n in algorithm.points(self.points_between(t, until), self.grid):
                try:
                    step(t, t_next - t)
                except SimulationEnded as ended:
                    self._end(ended, t, t_next, n)
                    if _completed(ended, t, t_next):  # the step was completed: keep its results
                        points += 1
                        t = t_next
                        for observer in observers:
                            observer(t)
                    break
                if not finite(outputs.dot(zeros)):
                    self._check_finite(t_next)
                if sample is not None:
                    started = clock()
                    sample(t_next)
                    recording += clock() - started
                t = t_next
                points += 1
                if observers:
                    for observer in observers:
                        observer(t)
                if n:
                    report.grid_steps = n
                    if progress is not None and n % report_every == 0:
                        progress(t)
        finally:
            report.communication_points += points
            report.end_time = t
            report.recording += recording
            report.note = algorithm.note()

    def _fly_compiled(self, compiled: CompiledLoop, algorithm: CouplingAlgorithm, until: float) -> None:
        """`_loop` with the steps flown by the compiled loop (compiled_loop.py), many points per call
        (as many as take about CHUNK_SECONDS, as the recorder's block holds); the checks after each
        call. A point the loop stops at is finished here, in Python, as `_loop` would fly it."""
        report, recorder, timings = self.report, self.recorder, self.report.timings
        progress, report_every = self._progress, max(1, self.grid.steps // 200)
        planned: Iterator[tuple[float, int]] = algorithm.points(
            self.points_between(report.end_time, until), self.grid
        )
        t, points, recording, size = report.end_time, 0, 0.0, 1
        report.compiled = True
        try:
            while True:
                chunk = self._chunk(planned, min(size, recorder.free_rows) if recorder.active else size)
                if not chunk:
                    break
                started = wall.perf_counter()
                first_row = BLOCK_ROWS - recorder.free_rows if recorder.active else -1
                flown = compiled.fly(t, [point for point, _ in chunk], first_row, timings)
                if flown.points:
                    committed = wall.perf_counter()
                    recorder.commit(first_row, flown.points)
                    recording += wall.perf_counter() - committed
                    t, points = chunk[flown.points - 1][0], points + flown.points
                    steps = [n for _, n in chunk[: flown.points] if n]
                    if steps:
                        report.grid_steps = steps[-1]
                        if progress is not None and steps[-1] % report_every == 0:
                            progress(t)
                if flown.code == NOT_FINITE:
                    self._check_finite(chunk[flown.points][0])  # raises, naming the output
                if flown.code != DONE:  # a status worse than a warning: `finish` raises
                    t_next, n = chunk[flown.points]
                    try:
                        compiled.kernel.finish(flown.call, flown.status, t, t_next - t)
                    except SimulationEnded as ended:
                        self._end(ended, t, t_next, n)
                        if _completed(ended, t, t_next):
                            points, t = points + 1, t_next
                        break
                    raise RuntimeError(f"status {flown.status} at t = {t_next} was not raised")
                for check in self.checks:
                    check(t)
                size = _next_chunk(size, len(chunk), wall.perf_counter() - started)
        finally:
            report.communication_points += points
            report.end_time = t
            report.recording += recording
            report.note = algorithm.note()

    def _chunk(self, planned: Iterator[tuple[float, int]], size: int) -> list[tuple[float, int]]:
        """The next `size` points, or fewer: up to the next grid step that reports progress (every
        `steps // 200`), where `_loop` calls `progress`."""
        every, chunk = max(1, self.grid.steps // 200), []
        for point in planned:
            chunk.append(point)
            if len(chunk) == size or (self._progress is not None and point[1] and point[1] % every == 0):
                break
        return chunk

    def _end(self, ended: SimulationEnded, t: float, t_next: float, n: int) -> None:
        """An FMU ended the simulation in the step from t to t_next: record t_next if that step was
        completed, and note who ended the run and when."""
        end_time = t_next if _completed(ended, t, t_next) else t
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
        for observer in self.observers + self.checks:
            observer(t)

    def _check_finite(self, t: float) -> None:
        """Raise a StepFailure naming the first Real output that is inf or NaN at time t."""
        # outputs . 0 is 0 unless an output is inf or NaN (0 * inf is NaN): the cheapest test in numpy
        if math.isfinite(self._real_outputs.dot(self._zeros)):
            return
        bad = next(k for k, v in enumerate(self._real_outputs) if not math.isfinite(v))
        component, _, variable = self.buffers.output_name("Real", bad).partition(".")
        raise StepFailure(component, "fmi2GetReal", t, f"output '{variable}' is {self._real_outputs[bad]}")
