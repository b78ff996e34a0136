"""The library's entry points: `run(source, ...) -> Result` and `Simulation(source, ...)` (public,
exported by `vtol_cosim`, docs/api.md), and `run_scenario(ScenarioSpec(...)) -> RunResult`, what
they, the command line and a campaign's workers share.

A campaign worker calls `run_scenario` with `out_dir=None` (nothing written, summary returned);
the command line calls it with an output folder, a progress callback and its signal handling
(`supervise`: the library itself installs no signal handler). Parameter values come only from the
FMUs' defaults, the SSD's .ssv bindings and the overrides (`parameters`, `seed`). Errors name the
argument they come from (`step: ...`); the command line names its flags instead (cli.py).
"""

from __future__ import annotations

import json
import math
import os
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, ExitStack, contextmanager, suppress
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from vtol_cosim.build.source import resolve_source
from vtol_cosim.components.swap import Replacement, replace_components
from vtol_cosim.errors import (
    ConfigurationError,
    Interrupted,
    NativeExit,
    OutputError,
    VtolCosimError,
    one_line,
)
from vtol_cosim.master import kept
from vtol_cosim.master.algorithms import CouplingAlgorithm, GaussSeidel, Jacobi
from vtol_cosim.master.checkpoint import (
    CheckpointSession,
    open_session,
    require_state_support,
    system_identity,
)
from vtol_cosim.master.checkpoint_file import Checkpoint, identity_hash
from vtol_cosim.master.checkpoint_header import COUNTERS
from vtol_cosim.master.coupling_settings import ADAPTIVE, CouplingSettings
from vtol_cosim.master.execution import Execution, ExecutionReport, Observer
from vtol_cosim.master.parallel.partition import FreeCpus
from vtol_cosim.master.process_guard import OwnProcess, end_process, exits_refused, native_exits_caught
from vtol_cosim.master.registry import make_algorithm
from vtol_cosim.master.time_grid import TimeGrid
from vtol_cosim.outputs.files import EarlierRun, claimed_folder, write_atomic
from vtol_cosim.outputs.mat_file import write_mat
from vtol_cosim.outputs.recorders import CsvSink, MemorySink, Sink, outputs_read
from vtol_cosim.outputs.recorders import Result as Recording
from vtol_cosim.plan.checks import Override, Problem
from vtol_cosim.plan.experiment import agreed_fmu_step
from vtol_cosim.plan.fmu_contents import check_fmu_contents
from vtol_cosim.plan.memory import check_memory
from vtol_cosim.plan.model_description import read_fmu_info
from vtol_cosim.plan.resolve import SIGNAL_TYPES, Plan, make_plan
from vtol_cosim.session import Session
from vtol_cosim.ssp.archive import unpack_budget
from vtol_cosim.ssp.reader import KeptArchive, System, open_system
from vtol_cosim.ssp.schema import require_schema_valid
from vtol_cosim.study.envelope import Envelope, flight_limits
from vtol_cosim.study.summary import FlightSummary, is_flight, summarize

if TYPE_CHECKING:
    import pandas

__all__ = ["Result", "Simulation", "SimulationState", "open_source", "run"]

DEFAULT_STEP = 0.01
FMU_STEP = "the FMUs' DefaultExperiment stepSize"  # where a step without an SSD step comes from
PLOT_FILES = ("trajectory_3d.png", "altitude.png", "attitude.png", "wind.png", "mass_inertia.png")
RUN_FILES = ("results.csv", "results.mat", "summary.json", *PLOT_FILES)  # what a run may write
UNFINISHED = (
    json.dumps(
        {
            "failure": "the run did not end: its process was ended during the flight where nothing "
            "could keep the results (an FMU's native code calling _exit() or abort(), a crash, SIGKILL); "
            "results.csv holds the complete rows written before that",
            "type": "Unfinished",
        },
        indent=2,
    )
    + "\n"
).encode("utf-8")  # summary.json while a run flies: whatever ends its process, the folder says so


@dataclass(frozen=True)
class Outputs:
    """Which files a run writes into its output folder."""

    csv: bool = True
    mat: bool = True
    summary: bool = True
    plots: bool = True


@dataclass(frozen=True)
class ScenarioSpec:
    """One flight to run.

    `source` is a scenario name (a folder of ssp/scenarios/) or a path to an .ssp, an unpacked
    folder or an .ssd. `stop_time`/`step_size` default to the SSD's DefaultExperiment (step 10 ms
    if it gives none). `seed` sets every component's Integer parameter `seed`.
    `processes`: 1 (the default, as a campaign keeps every core busy with flights), 2 (Jacobi on
    x86-64 only: a second process steps `worker_components`, or the best split of the SSD's
    step costs) or "auto" (2 where that pays, see master/parallel/). Results are the same either way.
    """

    source: str | Path
    out_dir: Path | None = None
    stop_time: float | None = None
    step_size: float | None = None
    algorithm: str = "jacobi"
    overrides: tuple[Override, ...] = ()
    seed: int | None = None
    outputs: Outputs = field(default_factory=Outputs)
    keep_result: bool = True
    processes: int | str = 1
    worker_components: tuple[str, ...] | None = None
    coupling: CouplingSettings = field(default_factory=CouplingSettings)
    checkpoints: tuple[tuple[float, Path], ...] = ()  # (time, file) of each checkpoint to write
    resume_from: Path | None = None  # a checkpoint file this run continues (docs/checkpoints.md)
    keep_instances: bool = False  # leave the FMU instances to the session's next run (kept.py)
    record: tuple[str, ...] | None = None  # the columns recorded (None: every output; not with checkpoints)
    # {"Controller": "my.fmu"} or {"Controller": ("my.fmu", {"theta": "pitch"})} (contract name:
    # the FMU's): fly these FMUs in those components' places, each checked against its component's
    # contract first (docs/components.md)
    replace: Mapping[str, str | Path | Replacement | tuple[str | Path, Mapping[str, str]]] = field(
        default_factory=dict
    )
    envelope: Envelope = field(default_factory=Envelope)  # a flight leaving it is lost (study/envelope.py)
    solver_tolerance: float | None = None  # model-exchange FMUs: the solver's relative tolerance


@dataclass(frozen=True)
class RunResult:
    """What a run gives back: its summary (flights only), the recorded result, timings and files."""

    spec: ScenarioSpec
    scenario: str
    grid: TimeGrid
    report: ExecutionReport
    summary: FlightSummary | None
    result: Recording | None
    files: tuple[Path, ...]
    warnings: tuple[Problem, ...]


def seed_overrides(system: System, seed: int) -> tuple[Override, ...]:
    """`seed` applied to every component with an Integer parameter the system calls `seed` (a
    swapped-in FMU's by its contract's name)."""
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigurationError(f"must be an integer, not {seed!r}", element="seed")
    overrides = []
    for component in system.components:
        info = read_fmu_info(component.fmu_path)
        variable = info.variables.get(component.variable_of("seed"))  # FMI 3.0: any integer type
        if (
            variable is not None
            and variable.causality == "parameter"
            and info.variable_type(variable) == "Integer"
        ):
            overrides.append(Override(component.name, "seed", seed, given_as=f"seed={seed}"))
    if not overrides:
        raise ConfigurationError("no component has an Integer parameter 'seed'", element="seed")
    return tuple(overrides)


def _time(value: object, element: str) -> float:
    """A time in seconds given to the spec, or a ConfigurationError naming where it came from."""
    try:
        return float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ConfigurationError(f"not a number: {value!r}", element=element) from None


def time_grid(system: System, spec: ScenarioSpec) -> TimeGrid:
    """Start, stop and step from the spec or the SSD, checked by TimeGrid with the place each came from."""
    experiment = system.default_experiment
    ssd = system.display(system.ssd_path)
    places = {"start": {"file": ssd, "element": "ssd:DefaultExperiment startTime"}}
    if spec.stop_time is not None:
        stop, places["stop"] = _time(spec.stop_time, "stop"), {"element": "stop"}
    elif experiment.stop_time is not None:
        stop, places["stop"] = (
            experiment.stop_time,
            {"file": ssd, "element": "ssd:DefaultExperiment stopTime"},
        )
    else:
        raise ConfigurationError(
            "no stop time: give one, or a DefaultExperiment stopTime in the SSD", file=ssd, element="stop"
        )
    if spec.step_size is not None:
        step, places["step"] = _time(spec.step_size, "step"), {"element": "step"}
    elif experiment.step_size is not None:
        step, places["step"] = (
            experiment.step_size,
            {"file": ssd, "element": "osp:FixedStepAlgorithm baseStepSize"},
        )
    elif (agreed := agreed_fmu_step(system)) is not None:  # no SSD step: the FMUs' own, if they agree
        step, places["step"] = agreed, {"file": ssd, "element": FMU_STEP}
    else:
        step, places["step"] = DEFAULT_STEP, {"element": "step"}
    # too many steps: blame what the user gave (a stop with the SSD's step is too long, not the step)
    given_stop = spec.stop_time is not None and spec.step_size is None
    places["steps"] = places["stop"] if given_stop else places["step"]
    return TimeGrid(experiment.start_time, stop, step, places)


Supervisor = Callable[[Execution, Callable[[BaseException], None]], AbstractContextManager[None]]
"""What runs around an execution (the command line's signal handling, cli_interrupts.guard_run):
given the execution and a function that writes what it recorded (for a run stopped at once)."""


def run_scenario(
    spec: ScenarioSpec,
    progress: Callable[[float], None] | None = None,
    observers: Sequence[Observer] = (),
    supervise: Supervisor | None = None,
    session: Session | None = None,
) -> RunResult:
    """Run one flight; raises a VtolCosimError (after writing what it has) if it cannot be completed.

    Checked before anything runs, each error naming its place: the source, the SSD and .ssv files
    against the SSP XSD, the FMUs, the whole configuration with the overrides and seed, the times,
    what the FMU files hold (fmu_contents.py), the memory the results need, the output folder
    (locked for the run; the files of an earlier run in it are removed: a run owns its folder,
    unless the run is refused before it flies, which puts them back). An interruption
    (KeyboardInterrupt, or `Interrupted` from an observer) writes the results up to there and
    raises `Interrupted`. `observers` are called with t after every communication point;
    `supervise` wraps the flight (see `Supervisor`). `session`: what the run shares with the
    caller's other runs (session.py: kept instances, unpacked FMUs, the plot process, the CPU
    window); default a fresh one, closed when the run ends.
    """
    if session is None:
        with Session() as own:
            return run_scenario(spec, progress, observers, supervise, own)
    if spec.record is not None and (spec.checkpoints or spec.resume_from is not None):
        raise ConfigurationError(
            "a checkpoint holds every output: record them all with checkpoints", element="record"
        )
    spec = one_process_for_checkpoints(spec)
    kept_archive = session.archive if spec.keep_instances else None
    with open_source(spec.source, replace=spec.replace, archive=kept_archive) as system, ExitStack() as stack:
        cpus_free = FreeCpus(session.cpu.others_busy)  # measured once: the early algorithm's, the run's
        algorithm = _early_algorithm(system, spec, stack, cpus_free)
        grid, plan = checked_plan(system, spec)
        out = None if spec.out_dir is None else Path(os.path.abspath(spec.out_dir))
        checkpointing = open_session(
            plan, grid, spec.algorithm, spec.checkpoints, spec.resume_from, spec.keep_instances,
            spec.coupling.extrapolation, (out, RUN_FILES),
        )  # fmt: skip
        if algorithm is None:  # what could not be made before the checks fails here, in their order
            algorithm = _algorithm(spec, grid, cpus_free)
        earlier = None
        if out is not None:
            earlier = stack.enter_context(claimed_folder(out, RUN_FILES))
        return _execute(
            spec,
            plan,
            grid,
            system.name,
            progress,
            algorithm,
            session,
            checkpointing,
            earlier,
            observers,
            supervise,
        )


def checked_plan(system: System, spec: ScenarioSpec) -> tuple[TimeGrid, Plan]:
    """The run's time grid and plan, every check made in its order: the SSD and .ssv files against
    the SSP XSD, the times, the configuration with the overrides and seed, what the FMU files hold
    and the memory the results need."""
    require_schema_valid(system)
    grid = time_grid(system, spec)
    overrides = spec.overrides + (seed_overrides(system, spec.seed) if spec.seed is not None else ())
    plan = make_plan(system, overrides, spec.solver_tolerance)
    flight_limits(plan, spec.envelope)  # inconsistent rotor limits refused before anything flies
    check_fmu_contents(plan, grid)
    check_memory(plan, shortest_steps(spec, grid))
    return grid, plan


@contextmanager
def open_source(
    source: str | Path, replace: Mapping[str, Any] | None = None, *, archive: KeptArchive | None = None
) -> Iterator[System]:
    """The system of `source` (a scenario name, an .ssp, an SSD folder or an .ssd) while the context
    lasts: the one step that turns what the caller names into a `System` (a scenario is built first
    if its archive is missing or stale), its unpacking counted against one budget (archive.py).
    `replace` flies other FMUs in some components' places, each checked against its component's
    contract first (components/swap.py, docs/components.md). `archive`: an .ssp stays unpacked in
    it for the next open with it (a session's, reader.py)."""
    path = resolve_source(source)
    with unpack_budget(), open_system(path, archive) as system:
        yield replace_components(system, replace or {})


def shortest_steps(spec: ScenarioSpec, grid: TimeGrid) -> TimeGrid:
    """The grid of the shortest steps the run may take: its own, or for `adaptive` one of its min
    step (made as a grid is, so at most MAX_STEPS of them: the step limit and the memory check
    bound an adaptive run's steps too, and a `--min-step 1e-320` is refused, not an overflow)."""
    if spec.algorithm != ADAPTIVE:
        return grid
    min_step = spec.coupling.for_run(spec.algorithm, grid.step).step_control.min_step or grid.step
    given = spec.coupling.step_control.min_step is not None
    place = {"element": "--min-step"} if given else grid.places.get("step", {"element": "--step"})
    return TimeGrid(grid.start, grid.stop, min(min_step, grid.step), {"step": place, "steps": place})


def one_process_for_checkpoints(spec: ScenarioSpec) -> ScenarioSpec:
    """A run with checkpoints steps every FMU in this process ("auto" becomes 1, 2 is refused)."""
    if not (spec.checkpoints or spec.resume_from is not None) or str(spec.processes) == "1":
        return spec
    if str(spec.processes) == "2":
        raise ConfigurationError("checkpoints need the FMUs in one process (1)", element="processes")
    return replace(spec, processes=1)


def _algorithm(spec: ScenarioSpec, grid: TimeGrid, cpus_free: FreeCpus | None = None) -> CouplingAlgorithm:
    coupling = spec.coupling.for_run(spec.algorithm, grid.step)
    return make_algorithm(
        spec.algorithm, grid.steps, spec.processes, spec.worker_components, coupling, cpus_free
    )


def _early_algorithm(
    system: System, spec: ScenarioSpec, stack: ExitStack, cpus_free: FreeCpus
) -> CouplingAlgorithm | None:
    """The run's algorithm, made before the checks and started early (a second process starts
    then, so that its start-up overlaps them); freed with `stack` (the run frees it first when it
    gets that far). None if it cannot be made yet: the checks then fail first, in their order."""
    try:
        algorithm = _algorithm(spec, time_grid(system, spec), cpus_free)
    except ConfigurationError:
        return None
    stack.enter_context(algorithm)
    algorithm.start_early()
    return algorithm


def _kept_instances(
    spec: ScenarioSpec,
    plan: Plan,
    grid: TimeGrid,
    algorithm: CouplingAlgorithm,
    checkpointing: CheckpointSession | None,
    pool: kept.KeptPool,
) -> tuple[kept.KeptInstances | None, str | None]:
    """The FMU instances an earlier run of the session kept (in `pool`) that this run takes (kept.py), and,
    for a run from the start that keeps its own (no checkpoints), the key they are kept under and
    reset for (None: a run that cannot, kept.reset_key; or one that keeps none)."""
    if checkpointing is not None:
        return checkpointing.adopt(plan, grid, pool), None
    if not spec.keep_instances:
        return None, None
    key = kept.reset_key(plan, algorithm, outputs_read(plan, spec.record, recording=True))
    return (None if key is None else pool.take(key)), key


def _execute(
    spec: ScenarioSpec,
    plan: Plan,
    grid: TimeGrid,
    scenario: str,
    progress: Callable[[float], None] | None,
    algorithm: CouplingAlgorithm,
    session: Session,
    checkpointing: CheckpointSession | None = None,
    earlier: EarlierRun | None = None,
    observers: Sequence[Observer] = (),
    supervise: Supervisor | None = None,
) -> RunResult:
    """Fly and write the outputs. Refused before it flew (bad input met once the FMUs are up: a
    checkpoint whose changed parameters act before it), a run writes nothing and `earlier` puts the
    earlier run's files back: bad input loses nothing."""
    out_dir = None if spec.out_dir is None else Path(os.path.abspath(spec.out_dir))  # whatever an FMU's cwd
    memory = MemorySink() if checkpointing is None else checkpointing.memory
    sinks: list[Sink] = [memory]
    files: list[Path] = []
    if out_dir is not None and spec.outputs.csv:
        sinks.append(CsvSink(out_dir / "results.csv"))
        files.append(out_dir / "results.csv")

    try:
        instances, reset_key = _kept_instances(spec, plan, grid, algorithm, checkpointing, session.kept)
        execution = Execution(
            plan,
            grid,
            algorithm,
            sinks,
            progress,
            instances,
            spec.record,
            reset=reset_key is not None,
            folders=session.folders,
        )
    except ConfigurationError:  # the algorithm's own checks against the plan (an --extrapolate name)
        if earlier is not None:
            earlier.restore()
        raise
    execution.observers.extend(observers)
    failure: BaseException | None = None
    started = time.perf_counter()

    def flight_summary(
        result: Recording, failure: BaseException | None, wall_time: float
    ) -> FlightSummary | None:
        if not (is_flight(result) and len(result.time)):
            return None
        return summarize(
            result,
            plan.events,
            scenario=scenario,
            algorithm=spec.algorithm,
            step_size=grid.step,
            stop_time=grid.stop,
            wall_time=wall_time,
            failure=None if failure is None else failure_text(failure),
            warnings=tuple(str(w) for w in plan.warnings),
            limits=flight_limits(plan, spec.envelope),
        )

    def keep_recorded(stopped: BaseException) -> None:
        """Close the recording and write what it holds (the run is being stopped at once)."""
        execution.recorder.close()
        recorded, report = memory.result(), execution.report
        if len(recorded.time):
            report.end_time, report.communication_points = float(recorded.time[-1]), len(recorded.time)
        if out_dir is not None:
            summary = flight_summary(recorded, stopped, time.perf_counter() - started)
            _write_outputs(spec.outputs, out_dir, recorded, summary, stopped, report, session)

    def exiting(status: int) -> None:
        """An FMU's native code calls exit(status): keep what is recorded, then end the run failed."""
        ended = NativeExit(status, execution.recorder.last_time)
        try:
            keep_recorded(ended)
        finally:
            end_process(ended)

    if out_dir is not None and spec.outputs.summary:
        with suppress(OutputError):  # a disk too full for it fails the run's own files, named then
            write_atomic(out_dir / "summary.json", UNFINISHED)  # replaced or removed when the run ends
    own = OwnProcess()
    try:
        with ExitStack() as guard:
            if supervise is not None:
                guard.enter_context(supervise(execution, keep_recorded))
            guard.enter_context(_working_directory_kept())
            guard.enter_context(exits_refused())
            guard.enter_context(native_exits_caught(exiting))
            report = _fly(execution, checkpointing, instances, session.kept, reset_key)
    except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001 - recorded, then raised again below
        failure = error
        report = execution.report
        report.wall_time = time.perf_counter() - started
    own.guard()  # a copy an FMU forked as it was terminated or freed writes nothing (process_guard.py)
    if isinstance(failure, KeyboardInterrupt):
        failure = Interrupted(
            getattr(failure, "signal_number", signal.SIGINT),
            report.end_time if report.communication_points else None,
        )
    result = memory.result()
    summary = flight_summary(result, failure, report.wall_time)
    refused = (
        isinstance(failure, ConfigurationError) and report.end_time == grid.start and not report.grid_steps
    )
    if refused and earlier is not None:
        earlier.restore()
    elif out_dir is not None:
        written, output_error = _write_outputs(
            spec.outputs, out_dir, result, summary, failure, report, session
        )
        files += written
        failure = failure or output_error
    if failure is not None:
        raise failure
    return RunResult(
        spec,
        scenario,
        grid,
        report,
        summary,
        result if spec.keep_result else None,
        tuple(files),
        plan.warnings,
    )


def _fly(
    execution: Execution,
    checkpointing: CheckpointSession | None,
    instances: kept.KeptInstances | None,
    pool: kept.KeptPool,
    reset_key: str | None = None,
) -> ExecutionReport:
    """`execution.run()`, with the kept instances and the checkpoints clients of its calls: with
    `checkpointing` (checkpoint.py) see `_fly_checkpointed`; without, a run with a `reset_key`
    keeps its instances under it in `pool` for the session's next run from the start (kept.py) if
    it ended well."""
    if checkpointing is None and reset_key is None:
        return execution.run()
    started = time.perf_counter()
    execution.initialize()
    try:
        if checkpointing is not None:
            _fly_checkpointed(execution, checkpointing, instances, pool)
        else:
            execution.advance()
            if execution.report.ended is None and reset_key is not None:
                owner = execution.release_instances()
                pool.keep(
                    kept.KeptInstances(reset_key, execution.buffers, execution.slaves, np.zeros(0), owner)
                )
    finally:
        execution.close()
    execution.report.wall_time = time.perf_counter() - started
    return execution.report


def _fly_checkpointed(
    execution: Execution,
    checkpointing: CheckpointSession,
    instances: kept.KeptInstances | None,
    pool: kept.KeptPool,
) -> None:
    """Continue the checkpoint `checkpointing` resumes once the FMUs are up (`instances`: the kept
    ones the execution took, if any), stop at each save on the way, and keep the instances in `pool`
    for the session's next run if `checkpointing` asks and the run ended well."""
    report = execution.report
    start_row = None  # the outputs at the start, as the next run that takes these instances checks them
    if checkpointing.keep:
        start_row = checkpointing.start_row(execution) if instances is None else instances.start_row
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite outputs are the run's to report
        if checkpointing.resume is not None:
            checkpointing.restore(execution, execution.slaves, execution.adopted)
    for t in checkpointing.times:
        if t > report.end_time:
            execution.advance(t)
            if report.ended or report.end_time != t:
                break
            checkpointing.save(execution, execution.slaves, t)
    else:
        execution.advance()
    if checkpointing.keep and report.ended is None:
        owner = execution.release_instances()
        checkpointing.keep_instances(execution, execution.slaves, start_row, owner, pool)


@contextmanager
def _working_directory_kept() -> Iterator[None]:
    """Restore the working directory after the run: fmpy changes into an FMU's binaries folder to
    load it and stays there when the load fails; that folder is removed with the FMU's files, and
    every later relative path (the output folder, the next FMU) would then fail."""
    cwd = os.getcwd()
    try:
        yield
    finally:
        os.chdir(cwd)


def failure_text(failure: BaseException) -> str:
    """How summary.json states a failure: our errors and interruptions as they are, others as internal."""
    if isinstance(failure, (VtolCosimError, Interrupted)):
        return str(failure)
    return one_line(f"internal error: {type(failure).__name__}: {failure}")


def failure_record(failure: BaseException, report: ExecutionReport) -> dict[str, object]:
    """The failure as summary.json holds it for a run that is not a flight."""
    record: dict[str, object] = {"failure": failure_text(failure), "type": type(failure).__name__}
    for key in ("component", "call", "time", "file", "element", "variable"):
        value = getattr(failure, key, None)
        if value is not None:
            record[key] = value
    record["end_time"] = report.end_time if report.communication_points else None
    record["communication_points"] = report.communication_points
    return record


def _write_outputs(
    outputs: Outputs,
    out_dir: Path,
    result: Recording,
    summary: FlightSummary | None,
    failure: BaseException | None,
    report: ExecutionReport,
    session: Session,
) -> tuple[list[Path], OutputError | None]:
    """Write the run's files (the plots by the session's plot process); one that cannot be written
    (a full disk) does not stop the others. Returns the files written and the first OutputError met."""
    files: list[Path] = []
    errors: list[OutputError] = []

    def attempt(write: Callable[[], Path | list[Path]]) -> None:
        try:
            written = write()
        except OutputError as error:
            errors.append(error)
            return
        files.extend(written if isinstance(written, list) else [written])

    plotting = None
    if outputs.plots and summary is not None and failure is None:
        from vtol_cosim.study.plots import write_flight_plots

        plotting = write_flight_plots(result, summary, out_dir, session.plots)  # drawn meanwhile
    if outputs.mat and len(result.time):
        attempt(lambda: write_mat(result, out_dir / "results.mat"))
    if outputs.summary and summary is not None:
        attempt(lambda: summary.write(out_dir / "summary.json"))
    elif outputs.summary and failure is not None:
        text = json.dumps(failure_record(failure, report), indent=2, allow_nan=False) + "\n"
        attempt(lambda: write_atomic(out_dir / "summary.json", text.encode("utf-8")))
    elif outputs.summary:  # it ended and has nothing to say: the mark of an unfinished run goes
        (out_dir / "summary.json").unlink(missing_ok=True)
    if plotting is not None:
        attempt(plotting.wait)
    return files, (errors[0] if errors else None)


# -- the public API ------------------------------------------------------------------------------
Parameters = Mapping[str, "str | float | int | bool"]


def parameter_overrides(parameters: Parameters | None) -> tuple[Override, ...]:
    """`{"Component.variable": value}` as overrides, each named as given (`parameters['Wind.W20']`)."""
    if parameters is None:
        return ()
    if not isinstance(parameters, Mapping):
        raise ConfigurationError(
            f"must be a mapping of 'Component.variable' to a value, not {type(parameters).__name__}",
            element="parameters",
        )
    overrides = []
    for name, value in parameters.items():
        component, dot, variable = str(name).partition(".")
        if not isinstance(name, str) or not dot or not component or not variable:
            raise ConfigurationError(f"{name!r}: expected 'Component.variable'", element="parameters")
        if not isinstance(value, (str, float, int)):  # bool is an int
            raise ConfigurationError(
                f"not a number, boolean or string: {value!r}", element=f"parameters[{name!r}]"
            )
        overrides.append(Override(component, variable, value, given_as=f"parameters[{name!r}]"))
    return tuple(overrides)


@dataclass(frozen=True)
class Result:
    """What `run` gives back: the recording (every output at every communication point), the
    execution's report, the flight summary (VTOL flights only, else None), the configuration's
    warnings and the files written (with `out`)."""

    scenario: str
    recording: Recording
    report: ExecutionReport
    summary: FlightSummary | None
    warnings: tuple[Problem, ...]
    files: tuple[Path, ...]

    @property
    def time(self) -> np.ndarray:
        """The communication points [s]."""
        return self.recording.time

    @property
    def columns(self) -> tuple[str, ...]:
        """`Component.variable` of each recorded output, as results.csv orders them."""
        return self.recording.columns

    @property
    def values(self) -> np.ndarray:
        """One row per communication point, one column per entry of `columns`."""
        return self.recording.values

    def __getitem__(self, name: str) -> np.ndarray:
        """One column by `Component.variable` (or "time")."""
        return self.recording[name]

    def to_pandas(self) -> pandas.DataFrame:
        """A DataFrame indexed by `time`, one column per `Component.variable`: results.csv's values."""
        return self.recording.to_pandas()


def _spec(
    source: str | Path,
    stop: float | None,
    step: float | None,
    parameters: Parameters | None,
    seed: int | None,
    algorithm: str,
    **fields: Any,
) -> ScenarioSpec:
    if not isinstance(algorithm, str):
        raise ConfigurationError(f"must be a name, not {algorithm!r}", element="algorithm")
    return ScenarioSpec(
        source,
        stop_time=stop,
        step_size=step,
        algorithm=algorithm,
        overrides=parameter_overrides(parameters),
        seed=seed,
        **fields,
    )


def run(
    source: str | Path,
    *,
    stop: float | None = None,
    step: float | None = None,
    parameters: Parameters | None = None,
    seed: int | None = None,
    algorithm: str = "jacobi",
    out: str | Path | None = None,
    plots: bool = True,
    processes: int | str = 1,
    coupling: CouplingSettings | None = None,
    observers: Sequence[Observer] = (),
    replace: Mapping[str, Any] | None = None,
    session: Session | None = None,
) -> Result:
    """Run `source` (a scenario name, an .ssp, an SSD folder or an .ssd) to its stop time.

    `stop`/`step` [s] default to the SSD's DefaultExperiment (step 10 ms if it gives none);
    `parameters` set values on top of the SSD's (`{"Wind.W20": 15.4}`); `seed` sets every
    component's Integer parameter `seed`; `algorithm` is "jacobi", "gauss-seidel" or "adaptive"
    (`coupling`: extrapolation and step control); `processes` 1, 2 or "auto" (the results are the
    same). With `out`, the folder gets what `vtol-cosim run --out` writes (results.csv, results.mat,
    summary.json and, with `plots`, the plots). `observers` are called with t after every
    communication point. `replace` flies your FMUs in some components' places, each checked against
    its component's contract first: `{"Controller": "mine.fmu"}`, or `{"Controller": ("mine.fmu",
    {"theta": "pitch"})}` where your names differ (contract name: yours; docs/components.md).
    `session`: a `vtol_cosim.Session` the run shares with your other runs (its plot process, so
    that matplotlib starts once); default a fresh one, closed when the run ends.
    Bad input raises a ConfigurationError naming the argument (`step: ...`).
    """
    spec = _spec(
        source,
        stop,
        step,
        parameters,
        seed,
        algorithm,
        out_dir=None if out is None else Path(out),
        outputs=Outputs(plots=plots),
        processes=processes,
        coupling=CouplingSettings() if coupling is None else coupling,
        replace=replace or {},
    )
    flown = run_scenario(spec, observers=observers, session=session)
    assert flown.result is not None  # keep_result
    return Result(flown.scenario, flown.result, flown.report, flown.summary, flown.warnings, flown.files)


SimulationState = Checkpoint
"""The whole system at one communication point, as `Simulation.export_state` gives it: every FMU's
serialised state, the signal buffers, the execution's counters, the rows recorded up to it and what
fixed the run (`identity`). It is a checkpoint (checkpoint_file.py): `write_checkpoint(path, state)`
saves it, `read_checkpoint(path)` reads it back, and `vtol-cosim run --checkpoint-at` writes one
that `import_state` takes."""


class Simulation:
    """A co-simulation run step by step, as libcosim's execution and fmpy's FMU loop are:

        with Simulation("calm", stop=10.0) as sim:
            sim.initialize()
            sim.simulate_until(5.0)
            altitude = sim.get("Plant.z")

    `initialize()` loads and initialises the FMUs (the constructor only reads and checks the
    system); `step()` goes to the next communication point, `simulate_until(t)` to t; `time` is the
    last point reached. Stepped to T, the recording is `run(stop=T)`'s bit for bit. The arguments
    are `run`'s (one process; `session` too: its FMU folders are then the session's, else the
    simulation's own); the FMUs are freed by `close()` or at the end of the `with`.
    """

    def __init__(
        self,
        source: str | Path,
        *,
        stop: float | None = None,
        step: float | None = None,
        parameters: Parameters | None = None,
        seed: int | None = None,
        algorithm: str = "jacobi",
        coupling: CouplingSettings | None = None,
        replace: Mapping[str, Any] | None = None,
        session: Session | None = None,
    ) -> None:
        spec = _spec(
            source,
            stop,
            step,
            parameters,
            seed,
            algorithm,
            coupling=CouplingSettings() if coupling is None else coupling,
            replace=replace or {},
        )
        self._stack = ExitStack()
        try:
            if session is None:
                session = self._stack.enter_context(Session())  # the simulation's own, closed last
            system = self._stack.enter_context(open_source(spec.source, replace=spec.replace))
            grid, plan = checked_plan(system, spec)
            self._memory = MemorySink()
            coupled = _algorithm(spec, grid, FreeCpus(session.cpu.others_busy))
            self._execution = Execution(plan, grid, coupled, [self._memory], folders=session.folders)
            self._stack.callback(self._execution.close)  # before the system's files go
        except BaseException:
            self._stack.close()
            raise
        self.scenario = system.name
        self._values = _value_slots(self._execution)
        self._closed = False

    def __enter__(self) -> Simulation:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Free every FMU instance and the system's files; closing twice does nothing."""
        self._closed = True
        self._stack.close()

    @property
    def grid(self) -> TimeGrid:
        """Start, stop and step [s] of the run."""
        return self._execution.grid

    @property
    def time(self) -> float:
        """The last communication point reached [s] (the start until `initialize()`)."""
        execution = self._execution
        return execution.report.end_time if execution.initialized else execution.grid.start

    @property
    def report(self) -> ExecutionReport:
        """What the execution did so far: points, grid steps, where the time went, who ended it."""
        return self._execution.report

    @property
    def result(self) -> Recording:
        """Every output recorded so far, one row per communication point."""
        self._execution.recorder.flush()
        return self._memory.result()

    def add_observer(self, callback: Observer) -> None:
        """Call `callback(t)` after every communication point from now on (the start included, if
        added before `initialize()`); an exception it raises stops the simulation there."""
        if not callable(callback):
            raise ConfigurationError(f"not callable: {callback!r}", element="callback")
        self._execution.observers.append(callback)

    def initialize(self) -> None:
        """Load, instantiate and initialise every FMU; the simulation is then at the start time."""
        if self._closed:
            raise RuntimeError("the simulation is closed")
        with _working_directory_kept():
            self._execution.initialize()

    def step(self) -> float:
        """Go to the next communication point (a grid point, or an event time before it); returns it."""
        execution = self._require_initialized()
        following = next(iter(execution.points_between(self.time)), None)
        if following is None:
            raise ConfigurationError(f"the simulation is at its stop time {execution.grid.stop:g} s")
        self._advance(following[0])
        return self.time

    def simulate_until(self, t: float) -> float:
        """Go to the last communication point at or before `t` [s] (not after the stop); returns it."""
        execution = self._require_initialized()
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t):
            raise ConfigurationError(f"must be a finite number of seconds, not {t!r}", element="t")
        if not self.time <= t <= execution.grid.stop:
            raise ConfigurationError(
                f"{t:g} s is not between the time {self.time:g} s and the stop {execution.grid.stop:g} s",
                element="t",
            )
        self._advance(t)
        return self.time

    @property
    def ended(self) -> str | None:
        """Which FMU ended the simulation, when and how (FMI's terminate), or None: then `time` is
        the last point and `step`/`simulate_until` refuse to go on."""
        return self._execution.report.ended

    def _advance(self, until: float) -> None:
        execution = self._execution
        if execution.report.ended is not None:
            raise RuntimeError(f"the simulation has ended: {execution.report.ended}")
        if execution.algorithm.name == "adaptive" and until < execution.grid.stop:
            raise ConfigurationError(
                "adaptive chooses its own communication points: simulate_until(stop) only",
                element="algorithm",
            )
        execution.advance(until)

    def get(self, name: str) -> float | int | bool:
        """The value of output or connected input `name` ("Component.variable") at `time` (from the
        start on: observers called during `initialize()` may read it too)."""
        if self._closed or not self._execution.report.communication_points:
            raise RuntimeError("call initialize() first")
        if name not in self._values:
            raise ConfigurationError(
                f"no output or connected input {name!r} (Component.variable)", element="name"
            )
        slot = self._values[name]
        value = slot.buffer[slot.position].item()
        return bool(value) if slot.type_name == "Boolean" else value

    def set(self, name: str, value: float | int | bool | str) -> None:
        """Set `name` ("Component.variable": a tunable parameter or an input no connection feeds)
        from the next step on; FMI's rules decide what may be set (a one-line error otherwise)."""
        execution = self._require_initialized()
        component, dot, variable = str(name).partition(".")
        if not dot or component not in {c.name for c in execution.plan.components}:
            raise ConfigurationError(f"no component variable {name!r} (Component.variable)", element="name")
        slot = self._values.get(name)
        if slot is not None and slot.connected_input:
            raise ConfigurationError(
                f"{name!r} is a connected input: the master sets it from its connection every step",
                element="name",
            )
        execution.slaves[execution.plan.index(component)].set_value(variable, value, self.time)

    def export_state(self) -> SimulationState:
        """The whole system at `time` (see `SimulationState`); jacobi or gauss-seidel, every FMU able
        to serialise its state (canGetAndSetFMUstate, canSerializeFMUstate)."""
        execution = self._stateful()
        report = execution.report
        t = self.time
        return Checkpoint(
            self._identity(),
            t,
            {name: getattr(report, name) for name in COUNTERS},
            {slave.name: slave.serialize_state(t) for slave in execution.slaves},
            {k: v.copy() for k, v in execution.buffers.outputs.items()},
            {k: v.copy() for k, v in execution.buffers.inputs.items()},
            self._rows(),
        )

    def import_state(self, state: SimulationState) -> None:
        """Put the whole system back to `state`, exported from a `Simulation` of this system (the
        same SSD, FMUs, start, step and algorithm) or written by `vtol-cosim run --checkpoint-at`;
        the recording becomes the state's, and the simulation goes on from its time."""
        execution = self._stateful()
        fits = isinstance(state, Checkpoint) and state.system_hash == identity_hash(self._identity())
        fits = fits and sorted(state.states) == sorted(slave.name for slave in execution.slaves)
        fits = fits and all(
            getattr(state, kind).get(t, np.zeros(0)).shape == values.shape
            for kind in ("outputs", "inputs")
            for t, values in getattr(execution.buffers, kind).items()
        )
        if not fits or state.rows.shape[1:] != (len(execution.plan.columns) + 1,):
            raise ConfigurationError("not a state of this system", element="state")
        if not execution.grid.start <= state.time <= execution.grid.stop:
            raise ConfigurationError(f"{state.time:g} s is outside this run", element="state")
        for slave in execution.slaves:
            slave.restore_state(state.states[slave.name], state.time)
        for kind in ("outputs", "inputs"):
            for t, values in getattr(state, kind).items():
                getattr(execution.buffers, kind)[t][:] = values
        execution.recorder.flush()
        self._memory.open(execution.plan.columns)
        self._memory.write(state.rows)
        report = execution.report
        for name, value in state.counters.items():
            setattr(report, name, value)
        report.end_time, report.ended = state.time, None

    def _identity(self) -> dict[str, Any]:
        execution = self._execution
        return system_identity(execution.plan, execution.grid, execution.algorithm.name)

    def _rows(self) -> np.ndarray:
        """Every row recorded so far (column 0 the time)."""
        self._execution.recorder.flush()
        return self._memory.rows()

    def _require_initialized(self) -> Execution:
        if not self._execution.initialized:
            raise RuntimeError("call initialize() first")
        return self._execution

    def _stateful(self) -> Execution:
        execution = self._require_initialized()
        if type(execution.algorithm) not in (Jacobi, GaussSeidel):
            raise ConfigurationError(
                f"{execution.algorithm.name} with extrapolation or step control keeps a history besides the "
                "FMUs' states: export and import need plain jacobi or gauss-seidel",
                element="algorithm",
            )
        require_state_support(execution.plan, element=None)
        return execution


@dataclass(frozen=True)
class ValueSlot:
    """Where one output or connected input lives in a run's signal buffers."""

    buffer: np.ndarray
    position: int
    type_name: str
    connected_input: bool


def _value_slots(execution: Execution) -> dict[str, ValueSlot]:
    """Each output and connected input of the run by "Component.variable"."""
    plan, buffers = execution.plan, execution.buffers
    slots: dict[str, ValueSlot] = {}
    for t in SIGNAL_TYPES:
        for k, component in enumerate(plan.components):
            for i, variable in enumerate(component.inputs[t]):
                position = int(plan.input_offsets[t][k]) + i
                slots[f"{component.name}.{variable}"] = ValueSlot(buffers.inputs[t], position, t, True)
            for i, variable in enumerate(component.outputs[t]):
                position = int(buffers.output_position[t][plan.output_offsets[t][k] + i])
                slots[f"{component.name}.{variable}"] = ValueSlot(buffers.outputs[t], position, t, False)
    return slots
