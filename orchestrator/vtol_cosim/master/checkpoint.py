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

A run may instead take the FMU instances an earlier run in the process kept (kept.py): then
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

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.master import kept
from vtol_cosim.master.algorithms import gauss_seidel_order
from vtol_cosim.master.checkpoint_file import COUNTERS, Checkpoint, identity_hash
from vtol_cosim.master.routing import Router, SignalBuffers
from vtol_cosim.master.slave import Slave
from vtol_cosim.outputs.recorders import MemorySink
from vtol_cosim.plan.checks import start_value
from vtol_cosim.plan.resolve import SIGNAL_TYPES, ComponentPlan, Plan

STATELESS_ALGORITHMS = ("jacobi", "gauss-seidel")  # nothing kept between steps but the buffers

if TYPE_CHECKING:
    from vtol_cosim.master.execution import Execution, TimeGrid


def _file_digest(path: Path) -> str:
    """SHA-256 of an FMU file (of its modelDescription.xml for an unpacked FMU folder)."""
    path = Path(path)
    data = (path / "modelDescription.xml").read_bytes() if path.is_dir() else path.read_bytes()
    return hashlib.sha256(data).hexdigest()


def system_identity(plan: Plan, grid: TimeGrid, algorithm: str) -> dict:
    """What fixes a run's prefix: the SSD's bytes, each FMU (GUID, file hash), start, step, algorithm;
    and, under "parameters", every component's parameter values (a branch may change some)."""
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
        "parameters": {c.name: [[n, v] for n, v in c.parameters] for c in plan.components},
    }


def require_state_support(plan: Plan) -> None:
    """A one-line refusal unless every FMU can get, set and serialise its state."""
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
                element="--checkpoint-at/--from",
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
        raise ConfigurationError(
            "the checkpoint is of another system: its SSD differs from this one", **place
        )
    for key, option in (("start", "start time"), ("step", "--step"), ("algorithm", "--algorithm")):
        if saved[key] != identity[key]:
            raise ConfigurationError(
                f"the checkpoint was taken with {option} {saved[key]}, this run has {identity[key]}", **place
            )
    raise ConfigurationError("the checkpoint is of another system", **place)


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
    leave the FMU instances to the next run in this process when this one ends well (kept.py)."""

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

    def adopt(self, plan: Plan, grid: TimeGrid) -> kept.KeptInstances | None:
        """The kept instances, if this run continues a checkpoint with them: made for this system
        (`instance_key`), their outputs at the start the checkpoint's, and no component to fly
        again (that needs an instance at the start). Else None: the run makes its own. Only a run
        that keeps its instances takes kept ones."""
        if self.resume is None or not self.keep:
            return None
        changed = self._changed(plan)
        if changed.keys() - self._tuned(plan, changed, grid):
            return None
        instances = kept.take(self.instance_key(plan, grid))
        if instances is not None and not _same_bits(instances.start_row, self.resume.rows[0, 1:]):
            instances.owner.close()
            return None
        return instances

    def keep_instances(self, execution: Execution, slaves: list[Slave], start_row, owner) -> None:
        """Leave the run's instances (freed by `owner`) to the next run in this process."""
        key = self.instance_key(execution.plan, execution.grid)
        kept.keep(kept.KeptInstances(key, execution.buffers, slaves, start_row, owner))

    @staticmethod
    def start_row(execution: Execution) -> np.ndarray:
        """The outputs in the buffers as a recorded row (no time): after initialisation, row 0's."""
        return _RowLayout(execution.plan, execution.buffers).read()

    # -- continuing ------------------------------------------------------------------------------
    def restore(self, execution: Execution, slaves: list[Slave], adopted: bool = False) -> None:
        """Continue from `resume` (see the module docstring): after the FMUs are initialised, or
        with instances `adopt` gave (`adopted`: not initialised by this run, their start checked)."""
        checkpoint, plan = self.resume, execution.plan
        rows, buffers = checkpoint.rows, execution.buffers
        fits = rows.shape == (checkpoint.counters["communication_points"], len(plan.columns) + 1) and all(
            getattr(checkpoint, kind).get(t, np.zeros(0)).shape == getattr(buffers, kind)[t].shape
            for kind in ("outputs", "inputs")
            for t in SIGNAL_TYPES
        )
        if not fits or sorted(checkpoint.states) != sorted(c.name for c in plan.components):
            raise ConfigurationError("damaged checkpoint: it does not fit the system", file=self.source)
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
            self._fly_again(execution, slaves[k], k, layout)
        for k, slave in enumerate(slaves):
            if k not in changed or k in tuned:
                slave.restore_state(checkpoint.states[slave.name], checkpoint.time)
        for k in sorted(tuned):
            values = dict(plan.components[k].parameters)
            for name in changed[k]:
                slaves[k].set_value(name, _value(plan.components[k], values, name), checkpoint.time)
        for kind in ("outputs", "inputs"):
            for t, values in getattr(checkpoint, kind).items():
                getattr(execution.buffers, kind)[t][:] = values
        execution.recorder.replay(rows if adopted else rows[1:])  # row 0: recorded when initialised
        report = execution.report
        report.grid_steps = checkpoint.counters["grid_steps"]
        report.communication_points = checkpoint.counters["communication_points"]
        report.end_time = checkpoint.time
        if adopted:
            report.initialization_iterations = checkpoint.counters["initialization_iterations"]

    def _changed(self, plan: Plan) -> dict[int, list[str]]:
        """Components whose parameters differ from the checkpoint's, with the names that differ."""
        saved = self.resume.identity["parameters"]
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
        after = self.resume.time + 1e-9 * grid.step
        saved = self.resume.identity["parameters"]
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
        plan, buffers, rows = execution.plan, execution.buffers, self.resume.rows
        gauss_seidel = execution.algorithm.name == "gauss-seidel"
        router = Router(plan, buffers, into=(k,))
        route = (lambda: router.route_into(k)) if gauss_seidel else router.route_all
        order = gauss_seidel_order(plan.system) if gauss_seidel else []
        earlier = tuple(order[: order.index(k)]) if gauss_seidel else ()
        has_inputs = any(len(names) for names in plan.components[k].inputs.values())
        outputs = layout.of(k)
        flown = [np.zeros((len(rows), slots.size)) for _, slots, _ in outputs]  # what k gives, per type
        for i in range(len(rows) - 1):
            t, t_next = float(rows[i, 0]), float(rows[i + 1, 0])
            if has_inputs:
                layout.write(rows[i, 1:])
                if earlier:
                    layout.write(rows[i + 1, 1:], earlier)
                route()
                slave.set_inputs(t)
            slave.do_step(t, t_next - t)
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
                    f"checkpoint at {self.resume.time:g} s; only what takes effect after it may change",
                    file=self.source,
                )


def open_session(
    plan: Plan,
    grid: TimeGrid,
    algorithm: str,
    save_at: tuple[tuple[float, Path], ...],
    resume_from: Path | None,
    keep: bool = False,
) -> CheckpointSession | None:
    """The run's checkpoints, all checked before anything runs: None when it has none.

    `save_at`: (time, file) of each checkpoint to write; `resume_from`: a checkpoint file to continue;
    `keep`: leave the FMU instances to the next run in this process (kept.py).
    """
    if not save_at and resume_from is None:
        return None
    from vtol_cosim.master.checkpoint_file import read_checkpoint, write_checkpoint
    from vtol_cosim.master.execution import event_points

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
    identity = system_identity(plan, grid, algorithm)
    resume = None
    if resume_from is not None:
        resume = read_checkpoint(resume_from)
        check_resumable(resume, identity, grid, str(resume_from))
    events = event_points(plan, grid)
    saves = []
    for value, path in save_at:
        t = communication_point(value, grid, events, "--checkpoint-at")
        if resume is not None and t <= resume.time:
            raise ConfigurationError(
                f"{t:g} s is not after the checkpoint this run continues ({resume.time:g} s)",
                element="--checkpoint-at",
            )
        if not Path(path).absolute().parent.is_dir():
            raise ConfigurationError("its folder does not exist", file=str(path), element="--checkpoint-out")
        saves.append((t, lambda checkpoint, path=path: write_checkpoint(path, checkpoint)))
    saves.sort(key=lambda save: save[0])
    source = "--from" if resume_from is None else str(resume_from)
    return CheckpointSession(identity, MemorySink(), tuple(saves), resume, source, keep)
