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
from typing import TYPE_CHECKING

from vtol_cosim.cpu_load import CpuWindow

if TYPE_CHECKING:
    from vtol_cosim.master.kept import KeptPool
    from vtol_cosim.ssp.archive import UnpackedFmus
    from vtol_cosim.ssp.reader import KeptArchive
    from vtol_cosim.study.plot_process import Plotter

__all__ = ["Session"]


class Session:
    """The state a user's runs share (see the module docstring); `cpu`: the CPU window (default:
    none measured, the load average stands in; the command line starts one first thing)."""

    def __init__(self, cpu: CpuWindow | None = None) -> None:
        self.cpu = CpuWindow() if cpu is None else cpu
        self._lock = threading.Lock()  # the parts are made once, also by runs in threads of one session
        self._kept: KeptPool | None = None
        self._folders: UnpackedFmus | None = None
        self._archive: KeptArchive | None = None
        self._plots: Plotter | None = None

    def __enter__(self) -> Session:  # noqa: PYI034 - Python 3.10 has no typing.Self
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def kept(self) -> KeptPool:
        """The FMU instances kept for the session's next run."""
        with self._lock:
            if self._kept is None:
                from vtol_cosim.master.kept import KeptPool

                self._kept = KeptPool()
            return self._kept

    @property
    def folders(self) -> UnpackedFmus:
        """The folders the session's FMU files are unpacked in."""
        with self._lock:
            if self._folders is None:
                from vtol_cosim.ssp.archive import UnpackedFmus

                self._folders = UnpackedFmus()
            return self._folders

    @property
    def archive(self) -> KeptArchive:
        """The .ssp archive kept unpacked for the session's next run of it."""
        with self._lock:
            if self._archive is None:
                from vtol_cosim.ssp.reader import KeptArchive

                self._archive = KeptArchive()
            return self._archive

    @property
    def plots(self) -> Plotter:
        """The session's plot process (started when a flight first needs it)."""
        with self._lock:
            if self._plots is None:
                from vtol_cosim.study.plot_process import Plotter

                self._plots = Plotter(self.cpu.others_busy)
            return self._plots

    def close(self) -> None:
        """Free what the session holds: its kept instances, unpacked folders and archive, its plot
        process (once it has drawn what it was given). Closing twice does nothing; a closed session
        may be used again (it starts empty)."""
        with self._lock:
            kept, folders, archive, plots = self._kept, self._folders, self._archive, self._plots
            self._kept = self._folders = self._archive = self._plots = None
        if kept is not None:
            kept.release()  # first: the instances use the folders
        if folders is not None:
            folders.close()
        if archive is not None:
            archive.close()
        if plots is not None:
            plots.close()
