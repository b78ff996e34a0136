"""What a Dask worker process keeps for a campaign's flights: its flight processes and its copies
of the archives, owned by a worker plugin (`FlightProcesses`) that Dask gives each worker, never
by module globals. Imported only where `distributed` is (the workers and a Dask campaign's client).

A flight process flies one archive only (its FMUs' modules stay loaded): idle ones of another
archive are closed when a flight of a new one needs one. The plugin starts one flight process per
thread of the worker when it is set up (so that they load while the client prepares the campaign)
and closes them, and removes the archive copies, when the worker tears it down.

The plugin is idempotent: the scheduler keeps the first registration and gives it to every worker
that joins; later campaigns' registrations change nothing, so their flights find the flight
processes of the earlier ones, FMUs loaded for the same archive. A scheduler started with
`--preload vtol_cosim.campaign.dask_worker` (`dask_setup`) registers it itself, so the workers
start their flight processes as they join, before any campaign.
"""

from __future__ import annotations

import shutil
import tempfile
import threading
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin, get_worker

from vtol_cosim.campaign.host import RECYCLE_AFTER, FlightHost, close_all
from vtol_cosim.errors import ConfigurationError

PLUGIN_NAME = "vtol-flight-processes"


class FlightProcesses(WorkerPlugin):
    """A worker's flight processes and archive copies (see the module docstring)."""

    name = PLUGIN_NAME
    idempotent = True  # read by Client.register_plugin: see the module docstring

    def __init__(self, recycle_after: int) -> None:
        self._empty(recycle_after)

    def _empty(self, recycle_after: int) -> None:
        self.recycle_after = recycle_after
        self._lock = threading.Lock()
        self._fresh: list[FlightHost] = []  # flight processes that have flown nothing yet
        self._idle: dict[str, list[FlightHost]] = {}  # archive digest -> its flight processes not flying
        self._archives: dict[str, Path] = {}
        self._folders: list[Path] = []

    def __getstate__(self) -> dict[str, Any]:  # sent to each worker before `setup`: settings only
        return {"recycle_after": self.recycle_after}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self._empty(state["recycle_after"])

    def setup(self, worker: Any) -> None:
        """Start a flight process per thread of the worker."""
        with self._lock:
            for _ in range(worker.state.nthreads):
                self._fresh.append(FlightHost(self.recycle_after))
                self._fresh[-1].start()

    def teardown(self, worker: Any) -> None:
        """Close every flight process and remove the archive copies."""
        with self._lock:
            hosts = self._fresh + [host for idle in self._idle.values() for host in idle]
            self._fresh, self._idle, self._archives = [], {}, {}
            folders, self._folders = self._folders, []
        close_all(hosts)
        for folder in folders:
            shutil.rmtree(folder, ignore_errors=True)

    def archive(self, data: bytes, digest: str) -> Path:
        """The archive as a file of this worker process (written once per archive)."""
        with self._lock:
            path = self._archives.get(digest)
            if path is None:
                folder = Path(tempfile.mkdtemp(prefix="vtol_campaign_"))
                self._folders.append(folder)
                path = folder / f"{digest[:16]}.ssp"
                path.write_bytes(data)
                self._archives[digest] = path
            return path

    def take(self, digest: str, recycle_after: int) -> FlightHost:
        """An idle flight process that has flown this archive, else a fresh one (those idle of
        other archives are closed), replaced after `recycle_after` flights (the campaign's)."""
        with self._lock:
            others = [self._idle.pop(d) for d in [d for d in self._idle if d != digest]]
            idle = self._idle.get(digest) or self._fresh
            host = idle.pop() if idle else None
        for hosts in others:
            close_all(hosts)
        if host is None:
            return FlightHost(recycle_after)
        host.recycle_after = recycle_after
        return host

    def give_back(self, digest: str, host: FlightHost) -> None:
        """`host` is idle again, having flown this archive."""
        with self._lock:
            self._idle.setdefault(digest, []).append(host)


def worker_processes() -> FlightProcesses:
    """The plugin of the worker this task runs on."""
    plugin = get_worker().plugins[PLUGIN_NAME]
    assert isinstance(plugin, FlightProcesses)  # registered under its name by DaskCluster
    return plugin


async def dask_setup(scheduler: Any) -> None:
    """`dask scheduler --preload vtol_cosim.campaign.dask_worker`: the scheduler registers the
    plugin at its start, and every worker starts its flight processes as it joins. A worker's
    preload is refused: a plugin a worker added itself would be replaced, flight processes and
    all, by the scheduler's at the first campaign."""
    from distributed import Scheduler
    from distributed.protocol.pickle import dumps

    if not isinstance(scheduler, Scheduler):
        raise ConfigurationError(
            f"{__name__} is a scheduler's preload (dask scheduler --preload {__name__}), not a "
            f"{type(scheduler).__name__}'s: the workers get their flight processes from the scheduler"
        )
    plugin = dumps(FlightProcesses(RECYCLE_AFTER))
    await scheduler.register_worker_plugin(None, plugin, PLUGIN_NAME, idempotent=True)
