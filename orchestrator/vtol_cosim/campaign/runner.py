"""Where a campaign's flights run: local worker processes (the default) or a Dask cluster.

Both backends give every worker its own flight process (host.py) and run every flight with the
same function (flight.fly) on the same archive bytes, so a flight gives the same figures on
either. A backend yields the flights' outcomes as they finish, in any order.

- `LocalPool(workers)`: one scheduling thread and one flight process per worker, started at the
  first flight or earlier (`start_early`). Flights read a private copy of the archive taken when
  the campaign starts.
- `DaskCluster(address)`: one task per flight on an existing `distributed` cluster. The archive is
  sent once to every worker (workers need vtol-cosim installed, not the client's files); each
  flight runs in a flight process of the worker's, one per thread flying at once, so a Dask worker
  with several threads runs that many flights at once, and a flight that crashes takes only its
  process. Connecting starts as many flight processes on every worker as it has threads, so that
  they load while the campaign is prepared and its archive sent.
"""

from __future__ import annotations

import hashlib
import math
import os
import queue
import shutil
import tempfile
import time
import uuid
from collections.abc import Callable, Generator, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol, TypeVar
from urllib.parse import urlsplit

from vtol_cosim.campaign.host import (
    RECYCLE_AFTER,
    ByName,
    FlightHost,
    HostDied,
    HostError,
    HostTimedOut,
    InSession,
    close_all,
)
from vtol_cosim.campaign.outcome import CRASHED, TIMEOUT, Outcome
from vtol_cosim.errors import ConfigurationError

if TYPE_CHECKING:
    from vtol_cosim.campaign.spec import Flight

T = TypeVar("T")
CONNECT_TIMEOUT = 10.0
PROBE_TIMEOUT = 2.0


class Backend(Protocol):
    """Runs flights and yields their outcomes as they finish; closing the generator stops them."""

    description: str

    def outcomes(self, flights: Sequence[Flight], archive: Path) -> Generator[Outcome, None, None]: ...

    def close(self) -> None: ...


def default_workers() -> int:
    """The CPUs this process may use."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def single_spaced(text: str) -> str:
    """`text` with every run of whitespace (line breaks too) as one space: a readable cell of
    runs.parquet's error column (errors.one_line escapes control characters instead)."""
    return " ".join(text.split())


FLY = ByName("vtol_cosim.campaign.flight", "fly")  # imported in the flight process only


def fly_in_host(
    host: FlightHost,
    flight: Flight,
    archive: str,
    timeout: float | None = None,
    via: Callable[..., Outcome] = FLY,
    *extra: Any,
) -> Outcome:
    """One flight in the host's process, `via(flight, archive, *extra, session=...)` (`fly` by
    default) in the process's session; a process that dies makes a `crashed` outcome, one killed
    after `timeout` seconds a `timeout` outcome."""
    started = time.perf_counter()
    try:
        return host.call(InSession(via), flight, archive, *extra, timeout=timeout)
    except HostTimedOut as error:
        return Outcome(flight.run_id, TIMEOUT, None, single_spaced(str(error)), time.perf_counter() - started)
    except (HostDied, HostError) as error:
        return Outcome(flight.run_id, CRASHED, None, single_spaced(str(error)), time.perf_counter() - started)


class LocalPool:
    """`workers` flight processes on this machine, fed by as many threads (which only wait on pipes)."""

    def __init__(
        self, workers: int | None = None, recycle_after: int = RECYCLE_AFTER, timeout: float | None = None
    ) -> None:
        self.workers = default_workers() if workers is None else workers
        if self.workers < 1:
            raise ConfigurationError(f"--workers {self.workers}: must be at least 1")
        self.recycle_after = recycle_after
        self.timeout = check_timeout(timeout)
        self.description = f"{self.workers} local worker process{'es' if self.workers > 1 else ''}"
        self._started: list[FlightHost] = []

    def start_early(self) -> None:
        """Start the flight processes now, so that they load while the campaign is being prepared."""
        while len(self._started) < self.workers:
            self._started.append(FlightHost(self.recycle_after))
            self._started[-1].start()

    def outcomes(self, flights: Sequence[Flight], archive: Path) -> Generator[Outcome, None, None]:
        if not flights:
            return
        with tempfile.TemporaryDirectory(prefix="vtol_campaign_") as folder:
            yield from self._fly(flights, _snapshot(archive, Path(folder)))

    def _fly(self, flights: Sequence[Flight], archive: Path) -> Iterator[Outcome]:
        count = min(self.workers, len(flights))
        started, self._started = self._started, []
        close_all(started[count:])
        hosts = started[:count] + [FlightHost(self.recycle_after) for _ in range(count - len(started))]
        yield from on_hosts(flights, hosts, lambda host, f: fly_in_host(host, f, str(archive), self.timeout))

    def close(self) -> None:
        """Stop the flight processes started early and not used; nothing else outlives `outcomes`."""
        started, self._started = self._started, []
        close_all(started)


def on_hosts(
    items: Sequence[T],
    hosts: list[FlightHost],
    fly_one: Callable[[FlightHost, T], Outcome],
    wait: Callable[[T], None] = lambda item: None,
    stopping: Callable[[], None] = lambda: None,
) -> Iterator[Outcome]:
    """Each item flown by `fly_one` on whichever host is idle (one thread per host, fed in order,
    each first calling `wait(item)`), outcomes yielded as they finish; every host is closed at
    the end, interrupted first if the iterator is closed early (after `stopping()`)."""
    idle: queue.SimpleQueue[FlightHost] = queue.SimpleQueue()
    for host in hosts:
        idle.put(host)

    def one(item: T) -> Outcome:
        wait(item)
        host = idle.get()
        try:
            return fly_one(host, item)
        finally:
            idle.put(host)

    pool = ThreadPoolExecutor(len(hosts), thread_name_prefix="vtol-flight")
    finished = False
    try:
        for future in as_completed([pool.submit(one, item) for item in items]):
            yield future.result()
        finished = True
    finally:
        pool.shutdown(wait=False, cancel_futures=True)
        stopping()
        if not finished:
            for host in hosts:
                host.interrupt()
        close_all(hosts)
        pool.shutdown(wait=True)


def _snapshot(archive: Path, folder: Path) -> Path:
    """A private copy of an .ssp archive, so that a rebuild during the campaign cannot mix models
    (a folder or an .ssd is used where it is)."""
    if not archive.is_file() or archive.suffix != ".ssp":
        return archive
    return Path(shutil.copy2(archive, folder / archive.name))


def check_timeout(timeout: float | None) -> float | None:
    """A per-flight --timeout: None (no limit) or a positive, finite number of seconds."""
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ConfigurationError(
            f"must be a positive number of seconds, not {timeout:g}", element="--timeout"
        )
    return timeout


def check_scheduler_address(address: str) -> None:
    """A one-line error unless `address` looks like PROTOCOL://HOST:PORT with a protocol Dask knows."""
    from distributed.comm.registry import backends

    place = {"element": f"--scheduler {address}"}
    parts = urlsplit(address)
    try:
        port = parts.port
    except ValueError:
        port = None
    if parts.scheme not in backends or not parts.hostname or port is None:
        raise ConfigurationError(
            "expected PROTOCOL://HOST:PORT, e.g. tcp://127.0.0.1:8786 "
            f"(protocols: {', '.join(sorted(backends))})",
            **place,
        )


def probe_scheduler(address: str, timeout: float = PROBE_TIMEOUT) -> None:
    """A one-line ConfigurationError unless a Dask scheduler answers at `address` within `timeout`.

    Dask's own connect and handshake, bounded as a whole (the handshake's read has no time limit of
    its own) and with whatever it raises caught: another protocol's bytes read as a Dask frame
    length ask numpy for exabytes (MemoryError). No Client is made before this passes, so a failed
    one cannot print a traceback from its `__del__` later.
    """
    import asyncio

    from distributed.comm import connect

    async def handshake() -> None:  # connecting gives up first, so that a refusal says so
        comm = await asyncio.wait_for(connect(address, timeout=0.8 * timeout), timeout)
        await comm.close()

    place = {"element": f"--scheduler {address}"}
    try:
        asyncio.run(handshake())
    except asyncio.TimeoutError:
        raise ConfigurationError(f"no Dask scheduler answered within {timeout:g} s", **place) from None
    except OSError as error:  # refused, unreachable, closed at once
        root: BaseException = error
        while root.__cause__ is not None:
            root = root.__cause__
        reason = str(error) if root is error else f"{error} ({type(root).__name__}: {root})"
        raise ConfigurationError(f"cannot connect: {single_spaced(reason)}", **place) from None
    except Exception:  # noqa: BLE001 - anything else: what listens there is not a scheduler
        raise ConfigurationError(
            "something listens there, but it does not answer as a Dask scheduler", **place
        ) from None


class DaskCluster:
    """Flights as tasks on the `distributed` cluster whose scheduler listens at `address`."""

    def __init__(
        self,
        address: str,
        timeout: float = CONNECT_TIMEOUT,
        recycle_after: int = RECYCLE_AFTER,
        flight_timeout: float | None = None,
    ) -> None:
        self.flight_timeout = check_timeout(flight_timeout)
        check_scheduler_address(address)
        probe_scheduler(address, min(timeout, PROBE_TIMEOUT))
        from distributed import Client

        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError) as error:
            raise ConfigurationError(f"cannot connect: {error}", element=f"--scheduler {address}") from None
        self.address = address
        self.recycle_after = recycle_after
        threads = self.client.nthreads()
        if not threads:
            self.client.close()
            raise ConfigurationError("the cluster has no workers", element=f"--scheduler {address}")
        self.description = (
            f"the Dask cluster at {address} ({len(threads)} workers, {sum(threads.values())} threads)"
        )
        from vtol_cosim.campaign.dask_worker import FlightProcesses

        try:  # every worker, and those that join later, start their flight processes now (the
            # plugin is idempotent: where an earlier campaign or the scheduler's preload registered
            # it, the workers keep the flight processes they have, see dask_worker.py)
            self.client.register_plugin(FlightProcesses(recycle_after))
        except Exception:  # noqa: BLE001, S110 - a worker that cannot: its flights say why
            pass

    def outcomes(self, flights: Sequence[Flight], archive: Path) -> Generator[Outcome, None, None]:
        from distributed import as_completed as dask_completed

        if not flights:
            return
        if not archive.is_file():
            raise ConfigurationError(
                "a Dask campaign needs an .ssp archive (a folder or an .ssd cannot be sent to the workers)",
                file=archive,
            )
        data = archive.read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        [shipped] = self.client.scatter([data], broadcast=True, hash=False)
        command = uuid.uuid4().hex[:8]  # keys of one command: a cancelled earlier one cannot collide
        futures = {
            self.client.submit(
                fly_on_dask_worker,
                flight,
                shipped,
                digest,
                self.recycle_after,
                self.flight_timeout,
                key=f"vtol-flight-{flight.run_id}-{command}",
                retries=0,
            ): flight
            for flight in flights
        }
        try:
            for future in dask_completed(list(futures), loop=self.client.loop):
                flight = futures[future]
                if future.status == "finished":
                    yield future.result()
                else:
                    message = single_spaced(f"Dask: {future.exception()}")
                    yield Outcome(flight.run_id, CRASHED, None, message, 0.0)
                future.release()
        finally:
            self.client.cancel([f for f in futures if not f.done()])
            self.client.cancel([shipped])

    def close(self) -> None:
        self.client.close()


# -- in the Dask worker processes -----------------------------------------------------------------
def fly_on_dask_worker(
    flight: Flight, data: bytes, digest: str, recycle_after: int, timeout: float | None = None
) -> Outcome:
    """A Dask task: one flight in an idle flight process of the worker (one per thread flying), which
    the worker's `FlightProcesses` plugin owns (dask_worker.py)."""
    from vtol_cosim.campaign.dask_worker import worker_processes

    processes = worker_processes()
    host = processes.take(digest, recycle_after)
    try:
        return fly_in_host(host, flight, str(processes.archive(data, digest)), timeout)
    finally:
        processes.give_back(digest, host)
