"""Checkpoints of a run and runs continued from them, bit-identical to the uninterrupted flight.

A checkpoint at communication point T holds what the rest of the run depends on: every FMU's
serialised state, the signal buffers, the execution's counters and every row recorded up to T
(Jacobi and Gauss-Seidel keep nothing else between steps: zero-order hold). Its file format is in
checkpoint_file.py; docs/checkpoints.md is the user's guide.

Continuing (`--from`): the run instantiates and initialises every FMU as an uninterrupted run
would, checks that the system, its FMUs, the start, the step and the algorithm are the
checkpoint's and that its communication points up to T are the checkpoint's, then sets each FMU's
state and the buffers, hands the recorded rows to the recorders and flies on from T.

What may change (branching): any parameter whose component's outputs up to T stay the same bit
for bit, such as a release time after T, and the stop time (after T). A tunable parameter that the
SSD marks as an event time, after T both in the checkpoint and in this run, is set after the
component's saved state (the prefix does not depend on an event still ahead). A component with any
other change is not given its saved state: it is flown alone again from the start to T with the
parameters of this run, its inputs routed from the recorded outputs exactly as the master routed
them, and every output it gives is compared, bit for bit, with the recording. So its state at T
is the state an uninterrupted flight with these parameters has, and the others' inputs were the
same; an output that differs refuses the run with one line naming the component, its changed
parameters and the time. Everything else (SSD, FMU files, start, step, algorithm) is the
checkpoint's or the run is refused. Two processes (`--processes 2`) are refused with checkpoints.

A run may instead take the FMU instances an earlier run of its session kept (kept.py): then
nothing is instantiated or initialised, the instances' outputs at the start must be the
checkpoint's, and every FMU gets its saved state.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vtol_cosim.errors import ConfigurationError, FmuError
from vtol_cosim.master import kept
from vtol_cosim.master.algorithms import FlatStep, gauss_seidel_order, raise_if_ended
from vtol_cosim.master.checkpoint_file import Checkpoint, identity_hash
from vtol_cosim.master.checkpoint_header import COUNTERS
from vtol_cosim.master.extrapolation import ExtrapolationSettings
from vtol_cosim.master.routing import Router, SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.outputs.files import check_file_path
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.checks import start_value
from vtol_cosim.plan.resolve import SIGNAL_TYPES, ComponentPlan, Plan

STATELESS_ALGORITHMS = ("jacobi", "gauss-seidel")  # nothing kept between steps but the buffers

if TYPE_CHECKING:
    from vtol_cosim.master.execution import Execution
    from vtol_cosim.master.time_grid import TimeGrid


def _file_digest(path: Path) -> str:
    """SHA-256 of an FMU file (of its modelDescription.xml for an unpacked FMU folder)."""
    path = Path(path)
    data = (path / "modelDescription.xml").read_bytes() if path.is_dir() else path.read_bytes()
    return hashlib.sha256(data).hexdigest()


def system_identity(
    plan: Plan, grid: TimeGrid, algorithm: str, extrapolation: ExtrapolationSettings | None = None
) -> dict:
    """What fixes a run's prefix: the SSD's bytes, each FMU (GUID, file hash), start, step, algorithm
    and its input extrapolation (None: none); and, under "parameters", every component's parameter
    values (a branch may change some)."""
    settings = extrapolation if extrapolation is not None and extrapolation.active else None
    return {
        "ssd_sha256": hashlib.sha256(Path(plan.system.ssd_path).read_bytes()).hexdigest(),
        "components": [
            {
                "name": c.name,
                "guid": c.info.description.guid or c.info.description.instantiationToken,
                "fmu_sha256": _file_digest(c.info.path),
            }
            for c in plan.components
        ],
        "start": grid.start,
        "step": grid.step,
        "algorithm": algorithm,
        "extrapolation": None
        if settings is None
        else [settings.order, settings.lead, [[i.name, i.order, i.lead] for i in settings.per_input]],
        "parameters": {c.name: [[n, v] for n, v in c.parameters] for c in plan.components},
    }


def require_state_support(plan: Plan, element: str | None = "--checkpoint-at/--from") -> None:
    """A one-line refusal (naming `element`) unless every FMU can get, set and serialise its state."""
    for c in plan.components:
        capabilities = c.info.capabilities(c.interface)  # co-simulation's or model exchange's (issue 25)
        if c.info.fmi_version == "1.0" or not (
            capabilities is not None
            and capabilities.canGetAndSetFMUstate
            and capabilities.canSerializeFMUstate
        ):
            raise ConfigurationError(
                f"{c.name} ({Path(c.info.path).name}) cannot serialise its FMU state "
                "(canGetAndSetFMUstate and canSerializeFMUstate must be true): no checkpoint possible",
                element=element,
            )


def communication_point(value: float, grid: TimeGrid, events: list[float], element: str) -> float:
    """`value` as the communication point it names (a grid point or an event time strictly inside the run)."""
    tolerance = 1e-9 * grid.step
    if not grid.start + tolerance < value < grid.stop - tolerance:
        raise ConfigurationError(
            f"{value:g} s is not inside the run ({grid.start:g} s to {grid.stop:g} s)", element=element
        )
    n = round((value - grid.start) / grid.step)
    candidates = [grid.point(n), *events]
    point = next((p for p in candidates if abs(p - value) <= tolerance), None)
    if point is None:
        raise ConfigurationError(
            f"{value:g} s is not a communication point (every {grid.step:g} s from {grid.start:g} s, "
            "or an event time)",
            element=element,
        )
    return point


def check_resumable(checkpoint: Checkpoint, identity: dict, grid: TimeGrid, source: str) -> None:
    """A one-line refusal naming the first thing that differs between the checkpoint and this run."""
    place = {"file": source}
    saved = checkpoint.identity
    if checkpoint.system_hash == identity_hash(identity):
        if not checkpoint.time < grid.stop:
            raise ConfigurationError(
                f"the checkpoint is at {checkpoint.time:g} s, not before the stop time {grid.stop:g} s",
                **place,
            )
        return
    names = [c["name"] for c in identity["components"]]
    saved_names = [c["name"] for c in saved["components"]]
    if saved_names != names:
        raise ConfigurationError(
            f"the checkpoint is of another system (components {', '.join(saved_names)}, "
            f"not {', '.join(names)})",
            **place,
        )
    for before, now in zip(saved["components"], identity["components"]):
        if before != now:
            raise ConfigurationError(
                f"the checkpoint is of another system: {now['name']}'s FMU is not the one it was taken with",
                **place,
            )
    if saved["ssd_sha256"] != identity["ssd_sha256"]:
        what = _ssd_difference(saved, identity)
        raise ConfigurationError(
            f"the checkpoint is of another system: its SSD differs from this one ({what})", **place
        )
    options = (
        ("start", "start time"),
        ("step", "--step"),
        ("algorithm", "--algorithm"),
        ("extrapolation", "input extrapolation (order, lead, per input)"),
    )
    for key, option in options:
        if saved[key] != identity[key]:
            before, now = ("none" if v is None else v for v in (saved[key], identity[key]))
            raise ConfigurationError(
                f"the checkpoint was taken with {option} {before}, this run has {now}", **place
            )
    raise ConfigurationError("the checkpoint is of another system", **place)


def _ssd_difference(saved: dict, identity: dict) -> str:
    """What differs between two systems of the same components and FMUs: the first parameter value
    (a scenario's parameter set), else what the SSD holds besides (connections, units, names)."""
    for component, now in identity["parameters"].items():
        before = {name: value for name, value in saved["parameters"].get(component, [])}
        here = {name: value for name, value in now}
        for name in sorted(before.keys() | here.keys()):
            if before.get(name) != here.get(name):
                return (
                    f"parameter {component}.{name}: {_bound(before, name)} in the checkpoint, "
                    f"{_bound(here, name)} here"
                )
    return "same components, FMUs and parameter values: its connections, units or names differ"


def _bound(values: dict, name: str) -> str:
    return repr(values[name]) if name in values else "not set"


class _RowLayout:
    """Where each recorded column lives in the output buffers (the recorder gathers them, routing.py)."""

    def __init__(self, plan: Plan, buffers: SignalBuffers) -> None:
        self._segments = []  # per type: buffer, buffer positions of its columns, first column, offsets
        first = 0
        for t in SIGNAL_TYPES:
            buffer = buffers.outputs[t]
            self._segments.append((buffer, buffers.output_position[t], first, plan.output_offsets[t]))
            first += len(buffer)

    def write(self, row: np.ndarray, components: tuple[int, ...] | None = None) -> None:
        """Put a recorded row (no time) into the buffers: every component's outputs, or those listed."""
        for buffer, position, first, offsets in self._segments:
            if components is None:
                buffer[position] = row[first : first + len(buffer)]
            for k in components or ():
                buffer[position[offsets[k] : offsets[k + 1]]] = row[
                    first + offsets[k] : first + offsets[k + 1]
                ]

    def read(self) -> np.ndarray:
        """The outputs in the buffers as a recorded row (no time): what `write` puts there."""
        return np.concatenate(
            [buffer[position].astype(np.float64) for buffer, position, _, _ in self._segments]
        )

    def of(self, k: int) -> list[tuple[np.ndarray, np.ndarray, slice]]:
        """Component k's outputs per type: the buffer, their positions in it, their recorded columns."""
        return [
            (buffer, position[offsets[k] : offsets[k + 1]], slice(first + offsets[k], first + offsets[k + 1]))
            for buffer, position, first, offsets in self._segments
            if offsets[k + 1] > offsets[k]
        ]

    def same(self, row: np.ndarray, k: int) -> bool:
        """Whether component k's outputs in the buffers are the row's, bit for bit."""
        return all(_same_bits(buffer[slots], row[columns]) for buffer, slots, columns in self.of(k))


def _value(component: ComponentPlan, values: dict, name: str) -> float | int | bool | str | None:
    """A parameter's value in `values` (bound ones), else the FMU's start value."""
    return values[name] if name in values else start_value(component.info, name)


def _tunable_event(plan: Plan, k: int, name: str) -> bool:
    """Whether parameter `name` of component k is tunable and an event time of the SSD."""
    variable = plan.components[k].info.variables.get(name)
    return (
        variable is not None
        and (variable.causality, variable.variability) == ("parameter", "tunable")
        and name in plan.system.components[k].event_parameters
    )


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit (so -0.0 is not 0.0), values of any type compared as the float64 a recording holds."""
    a, b = np.ascontiguousarray(a, np.float64), np.ascontiguousarray(b, np.float64)
    return bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


@dataclass
class CheckpointSession:
    """What one run does with checkpoints: `saves` (time, where the checkpoint goes) in time order,
    and `resume`, the checkpoint it continues. `memory` is the run's in-memory recording. `keep`:
    leave the FMU instances to the session's next run when this one ends well (kept.py)."""

    identity: dict
    memory: MemorySink
    saves: tuple[tuple[float, Callable[[Checkpoint], object]], ...] = ()
    resume: Checkpoint | None = None
    source: str = "--from"
    keep: bool = False

    @property
    def times(self) -> tuple[float, ...]:
        return tuple(t for t, _ in self.saves)

    def save(self, execution: Execution, slaves: list[Slave], t: float) -> None:
        """The system at communication point t, handed to the save's destination."""
        execution.recorder.flush()
        report = execution.report
        checkpoint = Checkpoint(
            self.identity,
            t,
            {name: getattr(report, name) for name in COUNTERS},
            {slave.name: slave.serialize_state(t) for slave in slaves},
            {k: v.copy() for k, v in execution.buffers.outputs.items()},
            {k: v.copy() for k, v in execution.buffers.inputs.items()},
            self.memory.rows(),
            _history(execution),
        )
        dict(self.saves)[t](checkpoint)

    # -- FMU instances kept from the run before (kept.py) ----------------------------------------
    def instance_key(self, plan: Plan, grid: TimeGrid) -> str:
        """What instances must have been made for to serve this run: the system (its hash), the stop
        time and every parameter value but the tunable event times."""
        fixed = [
            [c.name, [[n, v] for n, v in c.parameters if not _tunable_event(plan, k, n)]]
            for k, c in enumerate(plan.components)
        ]
        return json.dumps([identity_hash(self.identity), grid.stop, fixed])

    def adopt(self, plan: Plan, grid: TimeGrid, pool: kept.KeptPool) -> kept.KeptInstances | None:
        """The kept instances, if this run continues a checkpoint with them: made for this system
        (`instance_key`), their outputs at the start the checkpoint's, and no component to fly
        again (that needs an instance at the start). Else None: the run makes its own. Only a run
        that keeps its instances takes kept ones (from `pool`, its session's)."""
        if self.resume is None or not self.keep:
            return None
        changed = self._changed(plan)
        if changed.keys() - self._tuned(plan, changed, grid):
            return None
        instances = pool.take(self.instance_key(plan, grid))
        if instances is not None and not _same_bits(instances.start_row, self._continued().rows[0, 1:]):
            instances.owner.close()
            return None
        return instances

    def keep_instances(
        self, execution: Execution, slaves: list[Slave], start_row, owner, pool: kept.KeptPool
    ) -> None:
        """Leave the run's instances (freed by `owner`) to the next run of the session (in `pool`)."""
        key = self.instance_key(execution.plan, execution.grid)
        pool.keep(kept.KeptInstances(key, execution.buffers, slaves, start_row, owner))

    @staticmethod
    def start_row(execution: Execution) -> np.ndarray:
        """The outputs in the buffers as a recorded row (no time): after initialisation, row 0's."""
        return _RowLayout(execution.plan, execution.buffers).read()

    # -- continuing ------------------------------------------------------------------------------
    def restore(self, execution: Execution, slaves: list[Slave], adopted: bool = False) -> None:
        """Continue from `resume` (see the module docstring): after the FMUs are initialised, or
        with instances `adopt` gave (`adopted`: not initialised by this run, their start checked)."""
        checkpoint, plan = self._continued(), execution.plan
        rows = checkpoint.rows
        layout = _RowLayout(plan, execution.buffers)
        points = [t for t, _ in execution.points_between(execution.grid.start, checkpoint.time)]
        if points != rows[1:, 0].tolist():
            raise ConfigurationError(
                f"this run's communication points up to {checkpoint.time:g} s are not the checkpoint's "
                "(an event time changed before it)",
                file=self.source,
            )
        changed = self._changed(plan)
        for k, slave in enumerate(slaves):
            if not adopted and not layout.same(rows[0, 1:], k):
                why = f"its changed parameters ({', '.join(changed[k])})" if k in changed else "a change"
                raise ConfigurationError(
                    f"{slave.name}'s outputs at the start differ from the checkpoint's: {why} "
                    f"take effect before the checkpoint at {checkpoint.time:g} s",
                    file=self.source,
                )
        tuned = self._tuned(plan, changed, execution.grid)
        for k in changed.keys() - tuned:
            _refuse_extrapolated(execution, k, changed[k], self.source)
            self._fly_again(execution, slaves[k], k, layout)
        restored = [k for k in range(len(slaves)) if k not in changed or k in tuned]
        held = {
            k: {} if adopted else _parameters_held(plan.components[k], slaves[k], checkpoint.time)
            for k in restored
        }
        for k, slave in enumerate(slaves):
            if k not in changed or k in tuned:
                try:
                    slave.restore_state(checkpoint.states[slave.name], checkpoint.time)
                except FmuError as error:  # a state the FMU cannot read: the file's fault, refused
                    raise ConfigurationError(
                        f"{slave.name} cannot take its saved state: {error}", file=self.source
                    ) from None
        for k in sorted(tuned):
            values = dict(plan.components[k].parameters)
            for name in changed[k]:
                value = _value(plan.components[k], values, name)
                if value is None:  # never: `_tuned` took only numbers
                    raise ConfigurationError(f"{slaves[k].name}.{name} has no value to set", file=self.source)
                slaves[k].set_value(name, value, checkpoint.time)
        for k in restored:
            expected = {**held[k], **dict(plan.components[k].parameters)}
            _check_parameters(plan.components[k], slaves[k], expected, checkpoint.time, self.source)
        for kind in ("outputs", "inputs"):
            for t, values in getattr(checkpoint, kind).items():
                getattr(execution.buffers, kind)[t][:] = values
        extrapolator = getattr(execution.algorithm, "extrapolator", None)
        if extrapolator is not None:
            times, inputs = checkpoint.history
            extrapolator.restore((tuple(times.tolist()), tuple(row.copy() for row in inputs)))
        execution.recorder.replay(rows if adopted else rows[1:])  # row 0: recorded when initialised
        report = execution.report
        report.grid_steps = checkpoint.counters["grid_steps"]
        report.communication_points = checkpoint.counters["communication_points"]
        report.end_time = checkpoint.time
        if adopted:
            report.initialization_iterations = checkpoint.counters["initialization_iterations"]

    def _continued(self) -> Checkpoint:
        """The checkpoint this run continues (asked for only by a run that continues one)."""
        if self.resume is None:
            raise ConfigurationError("there is no checkpoint to continue", file=self.source)
        return self.resume

    def _changed(self, plan: Plan) -> dict[int, list[str]]:
        """Components whose parameters differ from the checkpoint's, with the names that differ."""
        saved = self._continued().identity["parameters"]
        changed = {}
        for k, c in enumerate(plan.components):
            before = {n: v for n, v in saved.get(c.name, [])}
            now = {n: v for n, v in c.parameters}
            names = sorted(n for n in before.keys() | now.keys() if before.get(n) != now.get(n))
            if names:
                changed[k] = names
        return changed

    def _tuned(self, plan: Plan, changed: dict[int, list[str]], grid: TimeGrid) -> set[int]:
        """The changed components whose changes can be set after their saved states instead of flying
        them again: each changed parameter is a tunable event time (`_tunable_event`) whose value in
        the checkpoint and in this run both lie after the checkpoint (so its event is after it: the
        prefix does not depend on it, and the FMU takes the new value for the rest)."""
        checkpoint = self._continued()
        after = checkpoint.time + 1e-9 * grid.step
        saved = checkpoint.identity["parameters"]
        tuned = set()
        for k, names in changed.items():
            component = plan.components[k]
            before, now = dict(saved.get(component.name, [])), dict(component.parameters)
            values = [_value(component, v, n) for n in names for v in (before, now)]
            if all(_tunable_event(plan, k, n) for n in names) and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and v > after for v in values
            ):
                tuned.add(k)
        return tuned

    def _fly_again(self, execution: Execution, slave: Slave, k: int, layout: _RowLayout) -> None:
        """Fly component k alone over the recorded prefix, checking every output against the recording."""
        checkpoint = self._continued()
        plan, buffers, rows = execution.plan, execution.buffers, checkpoint.rows
        gauss_seidel = execution.algorithm.name == "gauss-seidel"
        router = Router(plan, buffers, into=(k,))
        route = (lambda: router.route_into(k)) if gauss_seidel else router.route_all
        order = gauss_seidel_order(plan.system) if gauss_seidel else []
        earlier = tuple(order[: order.index(k)]) if gauss_seidel else ()
        has_inputs = any(len(names) for names in plan.components[k].inputs.values())
        outputs = layout.of(k)
        flown = [np.zeros((len(rows), slots.size)) for _, slots, _ in outputs]  # what k gives, per type
        kernel = FlatStep([slave])  # the algorithms' set/step kernel; every output read, to compare
        for i in range(len(rows) - 1):
            t, t_next = float(rows[i, 0]), float(rows[i + 1, 0])
            if has_inputs:
                layout.write(rows[i, 1:])
                if earlier:
                    layout.write(rows[i + 1, 1:], earlier)
                route()
            kernel.set_and_step(t, t_next - t)
            raise_if_ended(kernel.ended)
            slave.get_all_outputs(t_next)
            for values, (buffer, slots, _) in zip(flown, outputs):
                values[i + 1] = buffer[slots]
        for values, (_, _, columns) in zip(flown, outputs):
            recorded = np.ascontiguousarray(rows[1:, 1:][:, columns])
            differ = np.flatnonzero((values[1:].view(np.uint64) != recorded.view(np.uint64)).any(axis=1))
            if len(differ):
                at = rows[differ[0] + 1, 0]
                raise ConfigurationError(
                    f"{slave.name}'s outputs differ from the checkpoint's at t = {at:.9g} s: "
                    f"its changed parameters ({', '.join(self._changed(plan)[k])}) take effect before the "
                    f"checkpoint at {checkpoint.time:g} s; only what takes effect after it may change",
                    file=self.source,
                )


_COMPARED = {"Real": float, "Float64": float, "Integer": int, "Int32": int, "Boolean": bool}


def _compared(component: ComponentPlan) -> list[tuple[str, type]]:
    """The parameters compared after a restore: Real, Integer and Boolean ones of 64-bit or C-int type."""
    info = component.info
    kinds = [
        (n, _COMPARED.get(info.native_type(v)))
        for n, v in info.variables.items()
        if v.causality == "parameter"
    ]
    return [(name, kind) for name, kind in kinds if kind is not None]


def _parameters_held(component: ComponentPlan, slave: Slave, t: float) -> dict:
    """What the FMU, initialised by this run, holds for each compared parameter."""
    return {name: slave.get_value(name, t) for name, _ in _compared(component)}


def _check_parameters(component: ComponentPlan, slave: Slave, expected: dict, t: float, source: str) -> None:
    """A one-line refusal unless every compared parameter the restored FMU holds is `expected` (this
    run's: bound, or what the FMU held once this run initialised it): a saved state carries the
    parameters it was saved with, so a checkpoint whose listed parameters are not those (forged,
    whatever its checksum says) would fly them without a word."""
    for name, kind in _compared(component):
        if name not in expected:
            continue
        held = slave.get_value(name, t)
        if kind(held) != kind(expected[name]):
            raise ConfigurationError(
                f"{component.name}'s saved state holds {name} = {held!r}, this run {expected[name]!r}: "
                "the checkpoint's parameters are not those its states were saved with",
                file=source,
            )


def _history(execution: Execution) -> tuple[np.ndarray, np.ndarray]:
    """The input extrapolation's history (extrapolated_jacobi.py), empty without one."""
    extrapolator = getattr(execution.algorithm, "extrapolator", None)
    if extrapolator is None:
        return np.zeros(0), np.zeros((0, 0))
    times, inputs = extrapolator.state()
    return np.array(times, dtype=np.float64), np.array(inputs, dtype=np.float64)


def _refuse_extrapolated(execution: Execution, k: int, names: list[str], source: str) -> None:
    """A component flown again gets the recorded outputs routed as they were, not the predictions
    of an input extrapolation: one with an extrapolated input is refused, not flown wrongly."""
    extrapolator = getattr(execution.algorithm, "extrapolator", None)
    offsets = execution.plan.input_offsets["Real"]
    if extrapolator is not None and extrapolator.orders[offsets[k] : offsets[k + 1]].any():
        raise ConfigurationError(
            f"{execution.plan.components[k].name}'s changed parameters ({', '.join(names)}) would have "
            "it flown again over the prefix, which cannot be done with its inputs extrapolated",
            file=source,
        )


def open_session(
    plan: Plan,
    grid: TimeGrid,
    algorithm: str,
    save_at: tuple[tuple[float, Path], ...],
    resume_from: Path | None,
    keep: bool = False,
    extrapolation: ExtrapolationSettings | None = None,
    out: tuple[Path | None, tuple[str, ...]] = (None, ()),
) -> CheckpointSession | None:
    """The run's checkpoints, all checked before anything runs: None when it has none.

    `save_at`: (time, file) of each checkpoint to write; `resume_from`: a checkpoint file to continue;
    `keep`: leave the FMU instances to the session's next run (kept.py); `extrapolation`:
    the run's input extrapolation (its history is saved and restored with the rest); `out`: the
    run's output folder and the files it writes there (a checkpoint may not be one).
    """
    if not save_at and resume_from is None:
        return None
    from vtol_cosim.master.checkpoint_file import read_checkpoint, write_checkpoint
    from vtol_cosim.master.time_grid import event_points

    if algorithm not in STATELESS_ALGORITHMS:
        raise ConfigurationError(
            f"checkpoints work with {' and '.join(STATELESS_ALGORITHMS)}, not {algorithm}",
            element="--algorithm",
        )
    if plan.output_offsets["String"][-1]:
        raise ConfigurationError(
            "a checkpoint holds no String signals: a system with String connections cannot use one",
            element="--checkpoint-at" if save_at else "--from",
        )
    require_state_support(plan)
    identity = system_identity(plan, grid, algorithm, extrapolation)
    resume = None
    if resume_from is not None:
        resume = read_checkpoint(resume_from)
        check_resumable(resume, identity, grid, str(resume_from))
        check_fits(resume, plan, str(resume_from))
    events = event_points(plan, grid)
    saves = []
    for value, path in save_at:
        t = communication_point(value, grid, events, "--checkpoint-at")
        if resume is not None and t <= resume.time:
            raise ConfigurationError(
                f"{t:g} s is not after the checkpoint this run continues ({resume.time:g} s)",
                element="--checkpoint-at",
            )
        check_file_path(Path(path), "--checkpoint-out", *out)
        saves.append((t, lambda checkpoint, path=path: write_checkpoint(path, checkpoint)))
    saves.sort(key=lambda save: save[0])
    source = "--from" if resume_from is None else str(resume_from)
    return CheckpointSession(identity, MemorySink(), tuple(saves), resume, source, keep)


def check_fits(checkpoint: Checkpoint, plan: Plan, source: str) -> None:
    """A one-line refusal unless the checkpoint's recording and buffers have this system's shapes
    and its states are its components' (checkpoint_file.py checked that it is whole and well-formed)."""
    sizes = {"outputs": plan.output_offsets, "inputs": plan.input_offsets}
    fits = checkpoint.rows.shape[1] == len(plan.columns) + 1 and all(
        getattr(checkpoint, kind)[t].shape == (sizes[kind][t][-1],) for kind in sizes for t in SIGNAL_TYPES
    )
    history = checkpoint.history[1]
    fits = fits and (not len(history) or history.shape[1] == plan.input_offsets["Real"][-1])
    if not fits or sorted(checkpoint.states) != sorted(c.name for c in plan.components):
        raise ConfigurationError("damaged checkpoint: it does not fit the system", file=source)
