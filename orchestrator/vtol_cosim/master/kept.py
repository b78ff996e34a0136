"""FMU instances kept alive in a process from one run to the next: one that continues a checkpoint,
or one that flies from the start after resetting them.

A branching campaign flies many runs of one system in each worker process, nearly all of them
continuing a checkpoint (campaign/branching.py). Unpacking, instantiating and initialising the
FMUs, then terminating and freeing them, is a fixed cost of every run (about 45 ms of the 70 ms a
run of five FMUs costs besides its steps): as much as 8 s of flight. A run that asks to keep its
instances (`ScenarioSpec.keep_instances`) leaves them here, stepped to its end, when it ends
well; the next run in the process that continues a checkpoint of the same system takes them
instead of making new ones, and sets every FMU's saved state into them (an FMU state is the
FMU's whole state, FMI 2.0 section 2.1.8, FMI 3.0 section 2.2.6.5). "The same system" is the key
`checkpoint.instance_key` makes: the same SSD and FMU files, start, stop, step and algorithm, and
the same values of every parameter but the tunable event times, which the restore sets.

A run from the start without checkpoints that keeps its instances (a plain Monte Carlo flight,
campaign/flight.py) takes kept ones of `reset_key` instead: the same SSD and FMU files under the
same names, the same outputs read and the same algorithm. It terminates and resets each
(fmi2Reset, fmi3Reset: the instance is as just instantiated) and initialises them as new ones,
setting every parameter and start value again; so it saves unpacking, loading and instantiating.

A `KeptPool` keeps one set (the last one); it is freed when another is kept, when a run cannot
use it, and when the pool is released. Each `vtol_cosim.Session` owns one pool (a campaign's
flight process one session): what one session kept, no other session takes.
"""

from __future__ import annotations

import json
import threading
from contextlib import ExitStack
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from vtol_cosim.ssp.archive import file_identity

if TYPE_CHECKING:
    from vtol_cosim.master.routing import ReadWhole, SignalBuffers
    from vtol_cosim.master.slave import Slave
    from vtol_cosim.plan.resolve import Plan


@dataclass
class KeptInstances:
    """Initialised FMU instances, the buffers their calls are bound to, their outputs at the start
    (a recorded row, no time) and the stack that frees them."""

    key: str
    buffers: SignalBuffers
    slaves: list[Slave]
    start_row: np.ndarray
    owner: ExitStack


class KeptPool:
    """The one set of instances kept for the next run of a session (see the module docstring)."""

    def __init__(self) -> None:
        self._kept: KeptInstances | None = None
        self._lock = threading.Lock()  # runs in threads of one session hand the one set over whole

    @property
    def kept(self) -> KeptInstances | None:
        """The instances kept now, if any (still the pool's)."""
        return self._kept

    def _swap(self, instances: KeptInstances | None) -> KeptInstances | None:
        with self._lock:
            kept, self._kept = self._kept, instances
        return kept

    def keep(self, instances: KeptInstances) -> None:
        """Keep `instances` for the next run (freeing those kept before)."""
        before = self._swap(instances)
        if before is not None:
            before.owner.close()

    def take(self, key: str) -> KeptInstances | None:
        """The kept instances if they were made for `key` (the caller then owns them); else None,
        and whatever was kept is freed."""
        kept = self._swap(None)
        if kept is not None and kept.key != key:
            kept.owner.close()
            kept = None
        return kept

    def release(self) -> None:
        """Free the kept instances, if any."""
        kept = self._swap(None)
        if kept is not None:
            kept.owner.close()


def reset_key(plan: Plan, algorithm: object, read_all: tuple[ReadWhole, ...]) -> str | None:
    """What kept instances must have been made for to serve a run from the start after a reset
    (see the module docstring); None if this run's cannot be: not plain Jacobi or Gauss-Seidel in
    one process (others own more than the slaves), or an FMI 1.0 FMU (no reset to an instantiated
    state)."""
    from vtol_cosim.master.algorithms import GaussSeidel, Jacobi

    if type(algorithm) not in (Jacobi, GaussSeidel) or any(
        c.info.fmi_version == "1.0" for c in plan.components
    ):
        return None
    files = [[c.name, str(c.info.path), list(file_identity(c.info.path))] for c in plan.components]
    ssd = plan.system.ssd_path
    name = type(algorithm).__name__
    return json.dumps(["reset", str(ssd), list(file_identity(ssd)), name, list(read_all), files])
