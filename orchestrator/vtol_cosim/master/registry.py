"""The registry of coupling algorithms: each name, what the command line's help says of it, and the
factory that makes it; nothing else (the algorithms are in algorithms.py, adaptive.py,
extrapolated_jacobi.py and parallel/, imported only when one is made, so that the command line
can list the names without importing numpy)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from vtol_cosim.errors import ConfigurationError

if TYPE_CHECKING:
    from vtol_cosim.master.algorithms import CouplingAlgorithm
    from vtol_cosim.master.coupling_settings import CouplingSettings
    from vtol_cosim.master.parallel.partition import FreeCpus


@dataclass(frozen=True)
class Request:
    """What a run asks of its algorithm: its grid steps, the processes (1, 2 or "auto"), the
    worker's components (or None), the coupling settings (extrapolation, step control) and its
    measure of free CPUs (or None: measured when asked)."""

    steps: int
    processes: int | str
    worker_components: tuple[str, ...] | None
    coupling: CouplingSettings
    cpus_free: FreeCpus | None

    def processes_for(self, algorithm: str) -> int:
        """1 or 2 for `algorithm`, or a ConfigurationError (master/parallel/partition.py)."""
        from vtol_cosim.master.parallel.partition import resolve_processes

        return resolve_processes(self.processes, algorithm, self.steps, self.cpus_free)


Factory = Callable[[Request], "CouplingAlgorithm"]


@dataclass(frozen=True)
class Registered:
    """An algorithm of the registry: what the command line's help says of it, and its factory."""

    summary: str
    make: Factory


def _jacobi(request: Request) -> CouplingAlgorithm:
    """Jacobi in this process, or over two (`processes`: see master/parallel/partition.py); with
    extrapolated inputs (extrapolated_jacobi.py) in one process."""
    from vtol_cosim.master.algorithms import Jacobi
    from vtol_cosim.master.parallel.jacobi import ParallelJacobi

    if request.coupling.extrapolation.active:
        from vtol_cosim.master.extrapolated_jacobi import ExtrapolatedJacobi

        request.processes_for("jacobi with extrapolation")
        return ExtrapolatedJacobi(request.coupling.extrapolation)
    if request.processes_for("jacobi") == 2:
        return ParallelJacobi(request.worker_components)
    return Jacobi()


def _gauss_seidel(request: Request) -> CouplingAlgorithm:
    """Gauss-Seidel, always in one process (its FMUs step one after another: 2 is refused)."""
    from vtol_cosim.master.algorithms import GaussSeidel

    if request.coupling.extrapolation.active:
        raise ConfigurationError("input extrapolation needs jacobi or adaptive", element="algorithm")
    request.processes_for("gauss-seidel")
    return GaussSeidel()


def _adaptive(request: Request) -> CouplingAlgorithm:
    """Extrapolated Jacobi with error-controlled steps and rollback (adaptive.py), in one process."""
    from vtol_cosim.master.adaptive import AdaptiveJacobi

    request.processes_for("adaptive")
    return AdaptiveJacobi(request.coupling)


ALGORITHMS: dict[str, Registered] = {
    "jacobi": Registered("all FMUs from the same inputs", _jacobi),
    "gauss-seidel": Registered("in graph order", _gauss_seidel),
    "adaptive": Registered("jacobi with error-controlled steps and rollback", _adaptive),
}


def make_algorithm(
    name: str,
    steps: int,
    processes: int | str = 1,
    worker_components: tuple[str, ...] | None = None,
    coupling: CouplingSettings | None = None,
    cpus_free: FreeCpus | None = None,
) -> CouplingAlgorithm:
    """A new algorithm `name` for a run of `steps` grid steps; a ConfigurationError for an unknown
    name or options it cannot honour. `coupling`: extrapolation and step control (default: none,
    zero-order hold); `cpus_free`: what "auto" processes go by (default: measured when asked)."""
    registered = ALGORITHMS.get(name)
    if registered is None:
        known = " or ".join(ALGORITHMS)
        raise ConfigurationError(f"unknown algorithm {name!r} ({known})", element="algorithm")
    if coupling is None:
        from vtol_cosim.master.coupling_settings import CouplingSettings

        coupling = CouplingSettings()
    return registered.make(Request(steps, processes, worker_components, coupling, cpus_free))
