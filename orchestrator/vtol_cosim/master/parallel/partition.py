"""How many processes a run uses, and which components the worker process steps.

Two processes pay only for Jacobi (Gauss-Seidel steps one FMU after another by nature), on
x86-64 (the spin barriers of jacobi.py rely on its total store order) with two CPUs for this
process, and only for runs long enough to earn back the worker's start-up (`MIN_STEPS`); "auto"
takes two only while other work leaves them free (cpu_load.py), as two processes waiting on
each other at every step on a busy machine run several times slower than one.
"""

from __future__ import annotations

import os
import platform
from collections.abc import Callable
from dataclasses import dataclass, field

from vtol_cosim.cpu_load import load_average
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.plan.resolve import SIGNAL_TYPES, Plan

PROCESS_CHOICES = ("1", "2", "auto")
MIN_STEPS = 5000  # auto: fewer steps than this run in one process (see docs/performance.md)
MIN_FREE_CPUS = 1.5  # auto: two processes only while others leave this much of the CPUs free
MAIN_OVERHEAD_US = 6.0  # the main's own work a step besides its FMUs (docs/performance.md)
EXHAUSTIVE_UP_TO = 12


def _cpus() -> int:
    """The CPUs this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no sched_getaffinity (macOS)
        return os.cpu_count() or 1


def parallel_supported() -> bool:
    """x86-64 and at least two CPUs this process may run on."""
    return platform.machine().lower() in ("x86_64", "amd64") and _cpus() >= 2


@dataclass
class FreeCpus:
    """The CPUs free for one run: those this process may run on less those busy with other work,
    measured when first asked and the same for every later question of the run (the early worker
    and the run agree); a new run measures anew. `busy` measures the others' load (the session's
    `CpuWindow.others_busy`; default the load average; a test gives its own)."""

    busy: Callable[[], float] | None = None
    _free: float | None = field(default=None, init=False, repr=False)

    def __call__(self) -> float:
        if self._free is None:
            self._free = _cpus() - (self.busy or load_average)()
        return self._free


# Why an algorithm other than plain Jacobi steps its FMUs in one process (the refusal says it).
ONE_PROCESS_ONLY = {
    "gauss-seidel": "steps one FMU after another",
    "adaptive": "saves and restores every FMU's state around each step, in one process",
    "jacobi with extrapolation": "keeps the inputs' history in one process",
}


def resolve_processes(
    processes: int | str, algorithm: str, steps: int, cpus_free: FreeCpus | None = None
) -> int:
    """1 or 2 from `processes` (1, 2 or "auto"); a ConfigurationError for what cannot be done.
    `cpus_free`: the run's measure of free CPUs ("auto"; default: measured now)."""
    text = str(processes)
    if isinstance(processes, bool) or text not in PROCESS_CHOICES:
        raise ConfigurationError(f"must be 1, 2 or auto, not {processes!r}", element="processes")
    if text == "auto":
        # two busy processes on a machine already busy wait on each other at every step (5 times slower)
        worth_it = algorithm == "jacobi" and steps >= MIN_STEPS and parallel_supported()
        free = cpus_free or FreeCpus()
        return 2 if worth_it and free() >= MIN_FREE_CPUS else 1  # the CPUs asked only then
    if text == "2" and algorithm != "jacobi":
        why = ONE_PROCESS_ONLY.get(algorithm, "runs in one process")
        raise ConfigurationError(
            f"2 processes need the jacobi algorithm ({algorithm} {why})", element="processes"
        )
    if text == "2" and platform.machine().lower() not in ("x86_64", "amd64"):
        raise ConfigurationError(
            f"2 processes need an x86-64 machine, not {platform.machine()}", element="processes"
        )
    return int(text)


def estimated_cost(plan: Plan, k: int) -> float:
    """A component's cost per step [us]: its SSD step-cost hint (`vc:StepCost`), else a rough guess
    from what a modelDescription shows: 8 us for the doStep and 1 us per value moved."""
    hint = plan.system.components[k].step_cost
    if hint is not None:
        return hint
    component = plan.components[k]
    values = sum(len(component.outputs[t]) + len(component.inputs[t]) for t in SIGNAL_TYPES)
    return 8.0 + values


def worker_share(plan: Plan, names: tuple[str, ...] | None = None) -> tuple[int, ...]:
    """Indices of the components the worker steps: `names` if given, else the split that makes the
    slower side fastest, the main side carrying `MAIN_OVERHEAD_US` a step on top (its time grid,
    finiteness check and recording). Exhaustive up to `EXHAUSTIVE_UP_TO` components (2^(n-1)
    splits), longest-processing-time-first beyond."""
    known = [c.name for c in plan.components]
    if names is not None:
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigurationError(
                f"no component {unknown[0]!r} (components: {', '.join(known)})", element="worker_components"
            )
        share = tuple(sorted({known.index(n) for n in names}))
        if not share or len(share) == len(known):
            raise ConfigurationError(
                "the worker must get some but not all components", element="worker_components"
            )
        return share
    if len(known) < 2:
        raise ConfigurationError("2 processes need at least two components", element="processes")
    costs = [estimated_cost(plan, k) for k in range(len(known))]
    if len(known) <= EXHAUSTIVE_UP_TO:
        return _best_split(costs)
    return _longest_first(costs)


def _slowest_side(costs: list[float], worker: tuple[int, ...]) -> float:
    on_worker = sum(costs[k] for k in worker)
    return max(MAIN_OVERHEAD_US + sum(costs) - on_worker, on_worker)


def _best_split(costs: list[float]) -> tuple[int, ...]:
    """The worker share minimising the slower side; ties go to the smaller worker share."""
    n = len(costs)
    splits = (tuple(k for k in range(n) if mask >> k & 1) for mask in range(1, 2**n - 1))
    return min(splits, key=lambda worker: (_slowest_side(costs, worker), len(worker), worker))


def _longest_first(costs: list[float]) -> tuple[int, ...]:
    loads = [MAIN_OVERHEAD_US, 0.0]  # main, worker
    worker: list[int] = []
    for k in sorted(range(len(costs)), key=lambda k: (-costs[k], k)):
        side = 0 if loads[0] <= loads[1] else 1
        loads[side] += costs[k]
        if side:
            worker.append(k)
    return tuple(sorted(worker))
