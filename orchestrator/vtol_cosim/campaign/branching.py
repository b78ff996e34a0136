"""Flights that share a prefix fly it once: a campaign as a tree of flights continued from checkpoints.

Two flights of a campaign fly the same prefix when they have the same seed and the same values
of every parameter that is not an event time, up to the first event time at which they differ:
until then no release they differ in has happened. So flight B can continue a checkpoint that
flight A writes at the last grid point before that time (master/checkpoint.py), and the result
is bit-identical to flying B from 0 (the checkpoint checks it, flying again the components whose
parameters differ). The flights are placed one by one, latest events first; each continues the
flight placed before it with which it shares the longest prefix (or flies from 0 if it shares
none), and every flight writes the checkpoints its children continue.

`BranchingPool` flies such a tree on local worker processes: a flight waits until the flight
it continues has written its checkpoint (or ended); one whose checkpoint cannot be continued
(its parent failed, say) flies from 0, so every flight gives the outcome it gives alone.
"""

from __future__ import annotations

import math
import tempfile
import threading
import time
from collections.abc import Generator, Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from vtol_cosim.api import ScenarioSpec, run_scenario, time_grid
from vtol_cosim.campaign.flight import NOTHING_WRITTEN
from vtol_cosim.campaign.host import RECYCLE_AFTER, FlightHost
from vtol_cosim.campaign.outcome import FAILED, OK, Outcome
from vtol_cosim.campaign.runner import _snapshot, check_timeout, fly_in_host, on_hosts
from vtol_cosim.campaign.spec import Flight
from vtol_cosim.cli_interrupts import guard_run
from vtol_cosim.errors import ConfigurationError, VtolCosimError
from vtol_cosim.master.checkpoint import require_state_support
from vtol_cosim.plan.resolve import make_plan
from vtol_cosim.session import Session
from vtol_cosim.ssp.reader import open_system

POLL = 0.1  # s between looks for a parent's checkpoint


@dataclass(frozen=True)
class Branch:
    """A flight, the flight whose checkpoint it continues (None: from 0) at `resume_at`, and the
    times of the checkpoints it writes for the flights continuing it."""

    flight: Flight
    parent: str | None = None
    resume_at: float | None = None
    saves: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if (self.parent is None) != (self.resume_at is None):
            raise ValueError(
                f"a branch continues a parent at a time, or neither: {self.parent!r}, {self.resume_at!r}"
            )

    @property
    def resume(self) -> tuple[str, float] | None:
        """(the parent, the checkpoint time) this flight continues, or None: it flies from 0."""
        if self.parent is None or self.resume_at is None:
            return None
        return self.parent, self.resume_at


@dataclass(frozen=True)
class BranchOutcome(Outcome):
    """An outcome, and the checkpoint time the flight continued from (None: it flew from 0)."""

    resumed_at: float | None = None


@dataclass(frozen=True)
class _Prefix:
    """What decides a flight's prefix: seed and non-event values (`key`) and its event times."""

    key: tuple
    events: dict[str, float]


def _prefixes(
    flights: Sequence[Flight], archive: Path
) -> tuple[dict[str, _Prefix], float, float, float] | None:
    """Each flight's prefix, and the grid's start, step and stop; None if an FMU cannot save its state."""
    with open_system(archive) as system:
        step = flights[0].settings.step_size
        grid = time_grid(system, ScenarioSpec(archive, stop_time=flights[0].stop_time, step_size=step))
        plan = make_plan(system, flights[0].settings.overrides)  # the campaign's --set values
        try:
            require_state_support(plan)
        except ConfigurationError:  # e.g. a swapped-in FMU without canSerializeFMUstate
            return None
        base = {f"{e.component}.{e.parameter}": e.time for e in plan.events}
        event_names = {f"{c.name}.{p}" for c in system.components for p in c.event_parameters}
    prefixes = {}
    for flight in flights:
        events = dict(base)
        others = []
        for name, value in flight.values:
            if name in event_names:
                events[name] = float(value)
            else:
                others.append((name, value))
        prefixes[flight.run_id] = _Prefix((flight.seed, tuple(sorted(others))), events)
    return prefixes, grid.start, grid.step, grid.stop


def _shared_until(a: _Prefix, b: _Prefix, start: float, step: float, stop: float) -> float | None:
    """The last grid point before the first event time at which a and b differ (None: no prefix).
    An event at or after the stop time does not happen in the run: no difference."""
    if a.key != b.key:
        return None
    differing = [
        first
        for n in a.events.keys() | b.events.keys()
        if a.events.get(n) != b.events.get(n)
        and (first := min(a.events.get(n, math.inf), b.events.get(n, math.inf))) < stop
    ]
    if not differing:
        return None  # the same flight twice: nothing to share that a checkpoint would save
    first = min(differing)
    n = math.ceil((first - start) / step - 1e-9) - 1
    return start + n * step if n >= 1 else None


def plan_branches(flights: Sequence[Flight], archive: Path) -> list[Branch]:
    """The flights as a tree, each parent before its children (see the module docstring)."""
    if not flights:
        return []
    found = _prefixes(flights, archive)
    if found is None:  # no checkpoints: each flight flies from 0, the same rows
        return [Branch(f) for f in flights]
    prefixes, start, step, stop = found

    def lateness(flight: Flight) -> list[float]:
        return sorted(prefixes[flight.run_id].events.values(), reverse=True)

    placed: list[Flight] = []
    parents: dict[str, tuple[str, float] | None] = {}
    for flight in sorted(flights, key=lateness, reverse=True):
        best: tuple[float, str] | None = None
        for other in placed:
            shared = _shared_until(prefixes[other.run_id], prefixes[flight.run_id], start, step, stop)
            if shared is not None and (best is None or shared > best[0]):
                best = (shared, other.run_id)
        parents[flight.run_id] = None if best is None else (best[1], best[0])
        placed.append(flight)
    saves: dict[str, set[float]] = {}
    for resume in parents.values():
        if resume is not None:
            saves.setdefault(resume[0], set()).add(resume[1])
    branches = []
    for f in placed:
        parent, at = parents[f.run_id] or (None, None)
        branches.append(Branch(f, parent, at, tuple(sorted(saves.get(f.run_id, ())))))
    return branches


def checkpoint_file(folder: Path, run_id: str, at: float) -> Path:
    return folder / f"{run_id}-{at!r}.vck"


def fly_branch(
    flight: Flight, archive: str, branch: Branch, folder: str, session: Session | None = None
) -> Outcome:
    """One flight of the tree in the current process: continued from its parent's checkpoint if it
    can be, else from 0; either way it writes its children's checkpoints. Its FMU instances stay
    alive in `session` (the flight process's) for its next flight, which continues a checkpoint in
    them (master/kept.py)."""
    started = time.perf_counter()
    spec = ScenarioSpec(
        Path(archive),
        stop_time=flight.stop_time,
        overrides=flight.overrides(),
        seed=flight.seed,
        outputs=NOTHING_WRITTEN,
        keep_result=False,
        **flight.settings.spec_fields(),
        checkpoints=tuple((t, checkpoint_file(Path(folder), flight.run_id, t)) for t in branch.saves),
        keep_instances=True,
    )
    attempts = [spec]
    if branch.resume is not None:
        resume = checkpoint_file(Path(folder), *branch.resume)
        attempts.insert(0, replace(spec, resume_from=resume))
    error: Exception | None = None
    for attempt in attempts:
        resumed_at = branch.resume_at if attempt.resume_from is not None else None
        try:
            # SIGINT: stop at the next point
            run = run_scenario(attempt, supervise=guard_run, session=session)
        except VtolCosimError as failure:
            error = failure
            continue
        except Exception as failure:  # noqa: BLE001 - whatever stops a flight is recorded
            error = failure
            continue
        if run.summary is None:
            message = "not a flight: the system has no Plant and Trajectory outputs to summarise"
            return Outcome(flight.run_id, FAILED, None, message, time.perf_counter() - started)
        wall = time.perf_counter() - started
        return BranchOutcome(flight.run_id, OK, run.summary, None, wall, resumed_at)
    message = str(error) if isinstance(error, VtolCosimError) else f"{type(error).__name__}: {error}"
    return Outcome(flight.run_id, FAILED, None, message, time.perf_counter() - started)


def by_readiness(branches: list[Branch]) -> list[Branch]:
    """The branches in the order they can start: flights from 0 first, then by the checkpoint time
    they continue. At equal paces every flight reaches a time T of the flight at the same moment,
    so a child can start when T is reached whichever parent writes it; a free worker then takes
    the flight that can start soonest (in the placing order, latest releases first, it would wait
    for the root's latest checkpoint). A child's checkpoint is after the one its parent continued
    (master/checkpoint.py refuses any other), so parents still come first."""
    return sorted(branches, key=lambda branch: -math.inf if branch.resume_at is None else branch.resume_at)


class BranchingPool:
    """`workers` local flight processes flying a campaign as a tree of checkpoints (`plan_branches`)."""

    def __init__(
        self, workers: int = 1, recycle_after: int = RECYCLE_AFTER, timeout: float | None = None
    ) -> None:
        if workers < 1:
            raise ConfigurationError(f"--workers {workers}: must be at least 1")
        self.workers = workers
        self.recycle_after = recycle_after
        self.timeout = check_timeout(timeout)
        plural = "es" if workers > 1 else ""
        self.description = f"{workers} local worker process{plural}, shared prefixes flown once"
        self.resumed = 0  # flights that continued a checkpoint, over every `outcomes` call

    def outcomes(self, flights: Sequence[Flight], archive: Path) -> Generator[Outcome, None, None]:
        if not flights:
            return
        with tempfile.TemporaryDirectory(prefix="vtol_branches_") as folder:
            snapshot = _snapshot(archive, Path(folder))
            yield from self._fly(plan_branches(flights, snapshot), snapshot, folder)

    def _fly(self, branches: list[Branch], archive: Path, folder: str) -> Iterator[Outcome]:
        branches = by_readiness(branches)
        hosts = [FlightHost(self.recycle_after) for _ in range(min(self.workers, len(branches)))]
        ended = {b.flight.run_id: threading.Event() for b in branches}

        def wait(branch: Branch) -> None:
            """Until the parent has written this flight's checkpoint (renamed into place whole) or ended;
            the branches come parents first, so a parent is flying or done."""
            if branch.resume is None:
                return
            parent, at = branch.resume
            ready = checkpoint_file(Path(folder), parent, at)
            while not ended[parent].wait(POLL) and not ready.exists():
                pass

        def fly_one(host: FlightHost, branch: Branch) -> Outcome:
            try:
                return fly_in_host(
                    host, branch.flight, str(archive), self.timeout, fly_branch, branch, folder
                )
            finally:
                ended[branch.flight.run_id].set()

        def stopping() -> None:
            for event in ended.values():
                event.set()

        for outcome in on_hosts(branches, hosts, fly_one, wait, stopping):
            self.resumed += getattr(outcome, "resumed_at", None) is not None
            yield outcome

    def close(self) -> None:
        """Nothing outlives `outcomes`."""
