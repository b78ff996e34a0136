"""What runs share beyond one run, owned by one object passed explicitly: a `Session`.

A run of the master needs, besides its own plan and FMU instances, a few things that pay to
share between the runs of one user of the library (libcosim's execution is handed them too, never
finding them in globals):

- `kept`: the FMU instances a run left for the next one (master/kept.py, a campaign's flights);
- `folders`: the folders FMU files are unpacked in, one per distinct file (ssp/archive.py);
- `archive`: the .ssp archive kept unpacked for the next open of it (ssp/reader.py);
- `plots`: the plot process, started once and reused by later flights (study/plot_process.py);
- `cpu`: the window over which other work's CPU load is measured (cpu_load.py), which
  `processes="auto"` and the plots' fork go by.

Whoever runs owns one: the command line one per command, a campaign's flight process one for its
life, `vtol_cosim.run` and `Simulation` the one given as `session=` or else a fresh one closed when
the call (or the simulation) ends. Two sessions share nothing; `close()` (or the end of a `with`)
frees what a session holds: the kept instances, then the unpacked folders, then the plot process.
Its parts are made when first asked for, so a session that never plots starts no plot process and
imports nothing of the study. Not a session's: the Python modules pythonfmu FMUs loaded
(plan/fmu_contents.py), which are the interpreter's (`sys.modules`) whatever the session.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, TypeVar

from vtol_cosim.cpu_load import CpuWindow

if TYPE_CHECKING:
    from vtol_cosim.master.kept import KeptPool
    from vtol_cosim.ssp.archive import UnpackedFmus
    from vtol_cosim.ssp.reader import KeptArchive
    from vtol_cosim.study.plot_process import Plotter

__all__ = ["Session"]

T = TypeVar("T")


class Session:
    """The state a user's runs share (see the module docstring); `cpu`: the CPU window (default:
    none measured, the load average stands in; the command line starts one first thing)."""

    def __init__(self, cpu: CpuWindow | None = None) -> None:
        self.cpu = CpuWindow() if cpu is None else cpu
        self._lock = threading.Lock()  # the parts are made once, also by runs in threads of one session
        self._parts: dict[str, Any] = {}

    def __enter__(self) -> Session:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _part(self, name: str, make: Callable[[], T]) -> T:
        with self._lock:
            if name not in self._parts:
                self._parts[name] = make()
            part: T = self._parts[name]
            return part

    @property
    def kept(self) -> KeptPool:
        """The FMU instances kept for the session's next run."""
        from vtol_cosim.master.kept import KeptPool

        return self._part("kept", KeptPool)

    @property
    def folders(self) -> UnpackedFmus:
        """The folders the session's FMU files are unpacked in."""
        from vtol_cosim.ssp.archive import UnpackedFmus

        return self._part("folders", UnpackedFmus)

    @property
    def archive(self) -> KeptArchive:
        """The .ssp archive kept unpacked for the session's next run of it."""
        from vtol_cosim.ssp.reader import KeptArchive

        return self._part("archive", KeptArchive)

    @property
    def plots(self) -> Plotter:
        """The session's plot process (started when a flight first needs it)."""
        from vtol_cosim.study.plot_process import Plotter

        return self._part("plots", lambda: Plotter(self.cpu.others_busy))

    def close(self) -> None:
        """Free what the session holds: its kept instances (first: they use the folders), unpacked
        folders and archive, its plot process (once it has drawn what it was given). Close the
        `Simulation`s that use it first: their folders go too. Closing twice does nothing; a closed
        session may be used again (it starts empty)."""
        with self._lock:
            parts, self._parts = self._parts, {}
        if "kept" in parts:
            parts["kept"].release()
        for name in ("folders", "archive", "plots"):
            if name in parts:
                parts[name].close()
