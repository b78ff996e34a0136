"""The programmatic entry point: `run_scenario(ScenarioSpec(...)) -> RunResult`.

A campaign worker calls it with `out_dir=None` (nothing written, summary returned); the command
line calls it with an output folder and a progress callback. Parameter values come only from the
FMUs' defaults, the SSD's .ssv bindings and the spec's overrides.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from vtol_cosim.build.source import resolve_source
from vtol_cosim.errors import ConfigurationError, Interrupted, OutputError, VtolCosimError, one_line
from vtol_cosim.master.algorithms import CouplingAlgorithm, make_algorithm
from vtol_cosim.master.checkpoint import CheckpointSession, open_session
from vtol_cosim.master.coupling_settings import CouplingSettings
from vtol_cosim.master.execution import Execution, ExecutionReport, TimeGrid
from vtol_cosim.master.interrupts import deferred_interrupts, exit_now, raise_if_interrupted
from vtol_cosim.outputs.files import EarlierRun, claimed_folder, write_atomic
from vtol_cosim.outputs.mat_file import write_mat
from vtol_cosim.outputs.recorders import CsvSink, MemorySink, Result, Sink
from vtol_cosim.plan.checks import Override, Problem
from vtol_cosim.plan.experiment import agreed_fmu_step
from vtol_cosim.plan.fmu_contents import check_fmu_contents
from vtol_cosim.plan.memory import check_memory
from vtol_cosim.plan.model_description import read_fmu_info
from vtol_cosim.plan.resolve import Plan, make_plan
from vtol_cosim.ssp.archive import unpack_budget
from vtol_cosim.ssp.reader import System, open_system
from vtol_cosim.ssp.schema import require_schema_valid
from vtol_cosim.study.summary import FlightSummary, is_flight, summarize

DEFAULT_STEP = 0.01
FMU_STEP = "the FMUs' DefaultExperiment stepSize"  # where a step without an SSD step comes from
PLOT_FILES = ("trajectory_3d.png", "altitude.png", "attitude.png", "wind.png", "mass_inertia.png")
RUN_FILES = ("results.csv", "results.mat", "summary.json", *PLOT_FILES)  # what a run may write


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
    keep_instances: bool = False  # with checkpoints: leave the FMU instances to the next run (kept.py)
    solver_tolerance: float | None = None  # model-exchange FMUs: the solver's relative tolerance


@dataclass(frozen=True)
class RunResult:
    """What a run gives back: its summary (flights only), the recorded result, timings and files."""

    spec: ScenarioSpec
    scenario: str
    grid: TimeGrid
    report: ExecutionReport
    summary: FlightSummary | None
    result: Result | None
    files: tuple[Path, ...]
    warnings: tuple[Problem, ...]


def seed_overrides(system: System, seed: int) -> tuple[Override, ...]:
    """`seed` applied to every component with an Integer parameter called `seed`."""
    if isinstance(seed, bool) or not isinstance(seed, int):
        raise ConfigurationError(f"seed must be an integer, not {seed!r}", element="--seed")
    overrides = []
    for component in system.components:
        info = read_fmu_info(component.fmu_path)
        variable = info.variables.get("seed")  # FMI 3.0: any of its integer types, SSP's Integer
        if (
            variable is not None
            and variable.causality == "parameter"
            and info.variable_type(variable) == "Integer"
        ):
            overrides.append(Override(component.name, "seed", seed, given_as=f"--seed {seed}"))
    if not overrides:
        raise ConfigurationError("no component has an Integer parameter 'seed'", element="--seed")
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
        stop, places["stop"] = _time(spec.stop_time, "--stop"), {"element": "--stop"}
    elif experiment.stop_time is not None:
        stop, places["stop"] = (
            experiment.stop_time,
            {"file": ssd, "element": "ssd:DefaultExperiment stopTime"},
        )
    else:
        raise ConfigurationError("no stop time: give --stop or a DefaultExperiment stopTime", file=ssd)
    if spec.step_size is not None:
        step, places["step"] = _time(spec.step_size, "--step"), {"element": "--step"}
    elif experiment.step_size is not None:
        step, places["step"] = (
            experiment.step_size,
            {"file": ssd, "element": "osp:FixedStepAlgorithm baseStepSize"},
        )
    elif (agreed := agreed_fmu_step(system)) is not None:  # no SSD step: the FMUs' own, if they agree
        step, places["step"] = agreed, {"file": ssd, "element": FMU_STEP}
    else:
        step, places["step"] = DEFAULT_STEP, {"element": "--step"}
    # too many steps: blame what the user gave (a --stop with the SSD's step is too long, not the step)
    given_stop = spec.stop_time is not None and spec.step_size is None
    places["steps"] = places["stop"] if given_stop else places["step"]
    return TimeGrid(experiment.start_time, stop, step, places)


def run_scenario(spec: ScenarioSpec, progress: Callable[[float], None] | None = None) -> RunResult:
    """Run one flight; raises a VtolCosimError (after writing what it has) if it cannot be completed.

    Checked before anything runs, each error naming its place: the source, the SSD and .ssv files
    against the SSP XSD, the FMUs, the whole configuration with the overrides and seed, the times,
    what the FMU files hold (fmu_contents.py), the memory the results need, the output folder
    (locked for the run; the files of an earlier run in it are removed: a run owns its folder,
    unless the run is refused before it flies, which puts them back). Ctrl-C during the run
    stops it at the next communication point: results are written up to there and `Interrupted`
    (a KeyboardInterrupt) is raised; if an FMU's step does not return within a second, the process
    writes what it has and exits (interrupts.py).
    """
    path = resolve_source(spec.source)
    spec = one_process_for_checkpoints(spec)
    with unpack_budget(), open_system(path, spec.keep_instances) as system, ExitStack() as stack:
        algorithm = _early_algorithm(system, spec, stack)
        require_schema_valid(system)
        grid = time_grid(system, spec)
        overrides = spec.overrides + (seed_overrides(system, spec.seed) if spec.seed is not None else ())
        plan = make_plan(system, overrides, spec.solver_tolerance)
        check_fmu_contents(plan, grid)
        check_memory(plan, grid)
        session = open_session(
            plan, grid, spec.algorithm, spec.checkpoints, spec.resume_from, spec.keep_instances
        )
        if algorithm is None:  # what could not be made before the checks fails here, in their order
            algorithm = _algorithm(spec, grid)
        earlier = None
        if spec.out_dir is not None:
            earlier = stack.enter_context(claimed_folder(Path(os.path.abspath(spec.out_dir)), RUN_FILES))
        return _execute(spec, plan, grid, system.name, progress, algorithm, session, earlier)


def one_process_for_checkpoints(spec: ScenarioSpec) -> ScenarioSpec:
    """A run with checkpoints steps every FMU in this process ("auto" becomes 1, 2 is refused)."""
    if not (spec.checkpoints or spec.resume_from is not None) or str(spec.processes) == "1":
        return spec
    if str(spec.processes) == "2":
        raise ConfigurationError(
            "checkpoints need the FMUs in one process (--processes 1)", element="--processes"
        )
    return replace(spec, processes=1)


def _algorithm(spec: ScenarioSpec, grid: TimeGrid) -> CouplingAlgorithm:
    coupling = spec.coupling.for_step(grid.step)
    return make_algorithm(spec.algorithm, grid.steps, spec.processes, spec.worker_components, coupling)


def _early_algorithm(system: System, spec: ScenarioSpec, stack: ExitStack) -> CouplingAlgorithm | None:
    """The run's algorithm, made before the checks and started early (a second process starts
    then, so that its start-up overlaps them); freed with `stack` (the run frees it first when it
    gets that far). None if it cannot be made yet: the checks then fail first, in their order."""
    try:
        algorithm = _algorithm(spec, time_grid(system, spec))
    except ConfigurationError:
        return None
    stack.enter_context(algorithm)
    algorithm.start_early()
    return algorithm


def _execute(
    spec: ScenarioSpec,
    plan: Plan,
    grid: TimeGrid,
    scenario: str,
    progress: Callable[[float], None] | None,
    algorithm: CouplingAlgorithm,
    session: CheckpointSession | None = None,
    earlier: EarlierRun | None = None,
) -> RunResult:
    """Fly and write the outputs. Refused before it flew (bad input met once the FMUs are up: a
    checkpoint whose changed parameters act before it), a run writes nothing and `earlier` puts the
    earlier run's files back: bad input loses nothing."""
    out_dir = None if spec.out_dir is None else Path(os.path.abspath(spec.out_dir))  # whatever an FMU's cwd
    memory = MemorySink() if session is None else session.memory
    sinks: list[Sink] = [memory]
    files: list[Path] = []
    if out_dir is not None and spec.outputs.csv:
        sinks.append(CsvSink(out_dir / "results.csv"))
        files.append(out_dir / "results.csv")

    def tick(t: float) -> None:
        raise_if_interrupted(t)
        if progress is not None:
            progress(t)

    try:
        execution = Execution(plan, grid, algorithm, sinks, tick, session)
    except ConfigurationError:  # the algorithm's own checks against the plan (an --extrapolate name)
        if earlier is not None:
            earlier.restore()
        raise
    failure: BaseException | None = None
    started = time.perf_counter()

    def overdue(signal_number: int) -> None:
        """An FMU's step does not return after a signal: keep what is recorded, then end the process."""
        try:
            execution.recorder.close()
            recorded, report = memory.result(), execution.report
            if len(recorded.time):
                report.end_time, report.communication_points = float(recorded.time[-1]), len(recorded.time)
            stopped = Interrupted(signal_number, execution.recorder.last_time)
            if out_dir is not None:
                _write_outputs(spec.outputs, out_dir, recorded, None, stopped, report)
        finally:
            exit_now(signal_number, execution.recorder.last_time)

    try:
        with deferred_interrupts(overdue), _working_directory_kept():
            report = execution.run()
    except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001 - recorded, then raised again below
        failure = error
        report = execution.report
        report.wall_time = time.perf_counter() - started
    if isinstance(failure, KeyboardInterrupt):
        failure = Interrupted(
            getattr(failure, "signal_number", signal.SIGINT),
            report.end_time if report.communication_points else None,
        )
    result = memory.result()
    summary = None
    if is_flight(result) and len(result.time):
        summary = summarize(
            result,
            plan.events,
            scenario=scenario,
            algorithm=spec.algorithm,
            step_size=grid.step,
            stop_time=grid.stop,
            wall_time=report.wall_time,
            failure=None if failure is None else failure_text(failure),
            warnings=tuple(str(w) for w in plan.warnings),
        )
    refused = (
        isinstance(failure, ConfigurationError) and report.end_time == grid.start and not report.grid_steps
    )
    if refused and earlier is not None:
        earlier.restore()
    elif out_dir is not None:
        written, output_error = _write_outputs(spec.outputs, out_dir, result, summary, failure, report)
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


def failure_record(failure: BaseException, report: ExecutionReport) -> dict:
    """The failure as summary.json holds it for a run that is not a flight."""
    record: dict = {"failure": failure_text(failure), "type": type(failure).__name__}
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
    result: Result,
    summary: FlightSummary | None,
    failure: BaseException | None,
    report: ExecutionReport,
) -> tuple[list[Path], OutputError | None]:
    """Write the run's files; one that cannot be written (a full disk) does not stop the others.
    Returns the files written and the first OutputError met."""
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

        plotting = write_flight_plots(result, summary, out_dir)  # drawn in its own process meanwhile
    if outputs.mat and len(result.time):
        attempt(lambda: write_mat(result, out_dir / "results.mat"))
    if outputs.summary and summary is not None:
        attempt(lambda: summary.write(out_dir / "summary.json"))
    elif outputs.summary and failure is not None:
        text = json.dumps(failure_record(failure, report), indent=2, allow_nan=False) + "\n"
        attempt(lambda: write_atomic(out_dir / "summary.json", text.encode("utf-8")))
    if plotting is not None:
        attempt(plotting.wait)
    return files, (errors[0] if errors else None)
