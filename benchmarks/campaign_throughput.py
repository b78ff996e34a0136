"""Campaign throughput: flights per second against the number of workers, locally and on Dask.

    python benchmarks/campaign_throughput.py                     # 1, 2 and 4 local workers
    python benchmarks/campaign_throughput.py --workers 1,2 --dask --stop 60 --per-worker 6

For each worker count W it flies a fresh campaign of W x per-worker short flights (seeds only,
nothing varied) into a temporary folder and prints, per W: the campaign's wall time (flight
processes started, flights, runs.parquet written; plots off), flights per second, the speed-up
over one worker, and the mean wall time of a flight inside its process (it grows once W exceeds
the cores: the flights then share them). With --dask the same on a `distributed.LocalCluster` of
W single-threaded worker processes on loopback (its start-up not counted).

    python benchmarks/campaign_throughput.py --branching            # 25 flights of 300 s
    python benchmarks/campaign_throughput.py --branching --stop 60  # the same sweep in 60 s flights

--branching flies one sweep of release times and orders twice, side by side: every flight from 0
(LocalPool), then shared prefixes flown once and continued from checkpoints (BranchingPool,
campaign/branching.py), and prints both throughputs, their ratio and whether the rows are equal
(all but wall_time); --repeat N flies both N times, alternating, and gives the ratio of the total
wall times. The sweep: both release times over 6/12 .. 10/12 of the stop time (150, 175,
200, 225, 250 s of a 300 s flight), 5 x 5 flights, one seed, on --workers (default 1) workers.

    python benchmarks/campaign_throughput.py --versus          # 8 flights of 300 s, 2 workers, 3 rounds
    python benchmarks/campaign_throughput.py --versus --stop 60 --repeat 2

--versus flies the same flights (seeds 0 .. N-1 of campaign seed 0, --flights N, default 8) four
ways, interleaved (each round in another order), and prints for each the median and range of the
wall time, flights per second and CPU seconds per flight: `vtol-cosim campaign --no-plots` on
--workers local workers (default 2), the same command on a loopback Dask cluster of as many
single-thread worker processes that this script starts on 127.0.0.1, a new one for each round
(its start-up not counted), once with Dask's defaults and once as docs/campaign.md's recipe
starts one (the scheduler preloaded: the flight processes up before the command; the workers'
profiler off), and the libcosim pool of
benchmarks/libcosim_pool.py (a fresh process per flight, nothing recorded). Walls are whole
programs, from the start of the process to its end: interpreter, imports, flights, rows. CPU is
every process's user + system time: the program and its descendants (rusage), for Dask also the
cluster's processes and this one, where the scheduler runs. Every mode runs its processes as
after a pip install (`as_installed`).

    python benchmarks/campaign_throughput.py --scale                  # 1000 flights of 30 s, 2 workers

--scale flies --flights (default 1000) flights of --stop (default 30 s) on --workers (default 2)
local workers into a temporary folder and prints, after 100 flights and at the end, the flights
done, the flights per second so far, the peak RSS of the campaign's process (the runner), that
of each worker's flight process alive then (VmHWM; a worker's process is replaced every 50
flights) and the range of the peaks of every flight process so far (read every 0.2 s), and at
the end the size of runs.parquet and whether it has a row per flight.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from vtol_cosim.build.source import resolve_source
from vtol_cosim.campaign.branching import BranchingPool
from vtol_cosim.campaign.outcome import Outcome
from vtol_cosim.campaign.run import CampaignResult, PreparedCampaign, prepare_campaign, run_campaign
from vtol_cosim.campaign.runner import Backend, DaskCluster, LocalPool
from vtol_cosim.campaign.spec import Flight, Variation, flight_seed

LIBCOSIM_POOL = Path(__file__).with_name("libcosim_pool.py")
PRELOAD = "vtol_cosim.campaign.dask_worker"  # a scheduler preload: see dask_worker.py
COMMAND = "import sys; from vtol_cosim.cli import main; sys.exit(main())"


def measure(scenario: str, flights: int, stop: float, backend: Backend) -> tuple[float, float]:
    """(campaign wall time, mean in-process flight wall time) of one fresh campaign [s]."""
    wall, result = timed_campaign(prepare_campaign(scenario, flights, stop_time=stop), backend)
    return wall, float(result.table["wall_time"].to_numpy().mean())


def timed_campaign(prepared: PreparedCampaign, backend: Backend) -> tuple[float, CampaignResult]:
    """One fresh campaign in a temporary folder, and its wall time [s]; every flight must end ok."""
    with tempfile.TemporaryDirectory(prefix="vtol_bench_") as out:
        started = time.perf_counter()
        result = run_campaign(prepared, Path(out), backend, say=lambda _: None, plots=False)
        wall = time.perf_counter() - started
    flights = prepared.campaign.runs * prepared.campaign.combinations
    if result.counts["ok"] != flights:
        raise RuntimeError(f"{backend.description}: {flights - result.counts['ok']} flights did not end ok")
    return wall, result


def release_sweep(stop: float) -> tuple[Variation, ...]:
    """Both release times over 6/12 .. 10/12 of the stop time: 5 x 5 times and orders."""
    times = ",".join(f"{stop * k / 12:g}" for k in range(6, 11))
    return tuple(
        Variation.parse(f"PayloadRelease.{p}={times}") for p in ("t_release_left", "t_release_right")
    )


def compare_branching(scenario: str, stop: float, workers: int, repeat: int = 1) -> None:
    """The sweep flown from 0 and branched, side by side (`repeat` times, alternating, so that a
    change of the machine's load shows as a spread); the rows must be equal."""
    prepared = prepare_campaign(scenario, 1, variations=release_sweep(stop), stop_time=stop)
    flights = prepared.campaign.combinations
    print(f"{scenario}, {flights} flights of {stop:g} s (release sweep), {workers} worker(s)")
    print(f"{'mode':10s} {'wall [s]':>9s} {'flights/s':>10s} {'continued':>10s} {'ratio':>6s}")
    tables, walls = [], {"from 0": 0.0, "branching": 0.0}
    for _ in range(repeat):
        rates = []
        for mode, backend in (("from 0", LocalPool(workers)), ("branching", BranchingPool(workers))):
            wall, result = timed_campaign(prepared, backend)
            tables.append(result.table.drop(["wall_time"]).sort_by("run_id"))
            walls[mode] += wall
            rates.append(flights / wall)
            continued = getattr(backend, "resumed", 0)
            ratio = f"{rates[1] / rates[0]:5.2f}x" if len(rates) == 2 else ""
            print(f"{mode:10s} {wall:9.2f} {rates[-1]:10.3f} {continued:10d} {ratio:>6s}")
    equal = all(table.equals(tables[0]) for table in tables)
    print(f"branching / from 0: {walls['from 0'] / walls['branching']:.2f}x; rows equal: {equal}")


def dask_backend(workers: int):
    from distributed import LocalCluster

    cluster = LocalCluster(
        n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    )
    return cluster, DaskCluster(cluster.scheduler_address)


def worker_counts(text: str) -> list[int]:
    """`--workers`: positive integers, comma-separated (argparse says what is wrong in one line)."""
    try:
        counts = [int(word) for word in text.split(",")]
    except ValueError:
        counts = []
    if not counts or min(counts) < 1:
        raise argparse.ArgumentTypeError(f"expected worker counts like 1,2,4, not {text!r}")
    return counts


# -- --versus: our campaign, on Dask, and the libcosim pool, side by side ------------------------
def run_program(argv: list[str]) -> tuple[float, float]:
    """(wall [s], CPU [s] of the program and its reaped descendants) of one program that must succeed."""
    before = children_cpu()
    started = time.perf_counter()
    process = subprocess.run(argv, capture_output=True)
    wall = time.perf_counter() - started
    if process.returncode != 0:
        raise RuntimeError(f"{argv[:5]} failed ({process.returncode}): {process.stderr.decode()[-500:]}")
    return wall, children_cpu() - before


def children_cpu() -> float:
    """User + system time of this process's reaped children and their reaped descendants [s]."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def tree_cpu() -> float:
    """User + system time of this process, its live descendants and its and their reaped ones [s]."""
    import psutil

    me = psutil.Process()
    total = 0.0
    for process in [me, *me.children(recursive=True)]:
        try:
            times = process.cpu_times()
        except psutil.NoSuchProcess:
            continue
        total += times.user + times.system + times.children_user + times.children_system
    return total


class Contender:
    """One way of flying the flights: `fly()` -> (wall, CPU) [s]."""

    def __init__(self, name: str, fly: Callable[[], tuple[float, float]]) -> None:
        self.name, self.fly = name, fly
        self.walls: list[float] = []
        self.cpus: list[float] = []


def versus(scenario: str, flights: int, stop: float, workers: int, repeat: int) -> None:
    """The three ways side by side (see the module docstring)."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    logging.getLogger("distributed.nanny").setLevel(logging.ERROR)  # "Restarting worker" each round
    archive = str(resolve_source(scenario))
    seeds = [flight_seed(0, i) for i in range(flights)]
    base = [sys.executable, "-c", COMMAND, "campaign", scenario, "--runs", str(flights),
            "--stop", f"{stop:g}", "--no-plots"]  # fmt: skip
    libcosim = [sys.executable, str(LIBCOSIM_POOL), archive, "--stop", f"{stop:g}", "--workers", str(workers),
                "--seeds", ",".join(map(str, seeds))]  # fmt: skip

    def program(argv: list[str]) -> Callable[[], tuple[float, float]]:
        def fly() -> tuple[float, float]:
            with tempfile.TemporaryDirectory(prefix="vtol_bench_") as out:
                return run_program([a.replace("{out}", out) for a in argv])

        return fly

    def on_dask(as_recipe: bool) -> Callable[[], tuple[float, float]]:
        def fly() -> tuple[float, float]:
            """On a new cluster (its start-up not counted): Dask's defaults, cold workers; or as
            docs/campaign.md's recipe starts one: the scheduler preloaded (the workers' flight
            processes start as they join, dask_worker.py), the workers' profiler off (cluster.py)."""
            # cluster.WORKER_ENVIRONMENT's setting, as a key (dask.config.set replaces nested dicts)
            settings = {"distributed.worker.profile.enabled": False} if as_recipe else {}
            with dask.config.set(settings):  # what the nannies give their workers
                cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, scheduler_kwargs={"preload": [PRELOAD] if as_recipe else []},
                )  # fmt: skip
            try:
                if as_recipe:  # their flight processes ready, as they are once a cluster has run a while
                    with Client(cluster.scheduler_address, set_as_default=False) as client:
                        client.run(wait_for_flight_processes)
                before = tree_cpu()  # the cluster's processes are this one's children
                wall, _ = program([*base, "--out", "{out}", "--scheduler", cluster.scheduler_address])()
                return wall, tree_cpu() - before
            finally:
                cluster.close()

        return fly

    contenders = [
        Contender(
            f"ours, {workers} local workers", program([*base, "--out", "{out}", "--workers", str(workers)])
        ),
        Contender(f"ours, Dask on 127.0.0.1 ({workers} x 1 thread)", on_dask(False)),
        Contender(f"ours, Dask as the recipe ({workers} x 1 thread)", on_dask(True)),
        Contender(f"libcosim pool ({workers} processes)", program(libcosim)),
    ]
    print(f"{scenario}: {flights} flights of {stop:g} s (seeds 0..{flights - 1} of campaign seed 0), "
          f"{repeat} rounds, interleaved; load average before: {os.getloadavg()[0]:.2f}")  # fmt: skip
    for round_ in range(repeat):
        order = contenders[round_ % len(contenders) :] + contenders[: round_ % len(contenders)]
        for contender in order:
            wall, cpu = contender.fly()
            contender.walls.append(wall)
            contender.cpus.append(cpu)
            rate, per_flight = flights / wall, cpu / flights
            print(f"  round {round_ + 1}: {contender.name}: {wall:.2f} s, {rate:.3f} flights/s, "
                  f"{per_flight:.3f} CPU s/flight")  # fmt: skip
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    print(f"{'':44s} {'wall [s]':>18s} {'flights/s':>20s} {'CPU s/flight':>20s}")
    for c in contenders:
        rates = [flights / w for w in c.walls]
        per = [cpu / flights for cpu in c.cpus]
        print(f"{c.name:44s} {spread(c.walls):>18s} {spread(rates, 3):>20s} {spread(per, 3):>20s}")
    local, on_cluster, recipe, pool = (statistics.median(c.walls) for c in contenders)
    print(f"ours local / libcosim pool, flights/s (medians): {pool / local:.3f}")
    print(f"Dask / local, wall (medians): {on_cluster / local:.3f}; as the recipe: {recipe / local:.3f}")


def wait_for_flight_processes(dask_worker, timeout: float = 60.0) -> None:
    """On a Dask worker: until each flight process its plugin started has loaded (answers a call)."""
    from vtol_cosim.campaign.dask_worker import PLUGIN_NAME

    for host in dask_worker.plugins[PLUGIN_NAME]._fresh:
        host.call(os.getpid, timeout=timeout)


def spread(values: list[float], digits: int = 2) -> str:
    """'median [min-max]'."""
    return f"{statistics.median(values):.{digits}f} [{min(values):.{digits}f}-{max(values):.{digits}f}]"


# -- --scale: memory and throughput over a long campaign -------------------------------------------
class MemoryWatch:
    """Peak RSS of this process and of each of its descendants (VmHWM), read every `period` s."""

    def __init__(self, period: float = 0.2) -> None:
        self.period = period
        self.peaks: dict[int, int] = {}  # pid -> peak RSS [kB] of a flight process
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._watch, daemon=True)

    def __enter__(self) -> MemoryWatch:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()

    def _watch(self) -> None:
        import psutil

        me = psutil.Process()
        while not self._stop.wait(self.period):
            for child in me.children(recursive=True):
                peak = vm_hwm(child.pid)
                if peak is not None:
                    self.peaks[child.pid] = max(peak, self.peaks.get(child.pid, 0))

    @staticmethod
    def alive() -> list[int]:
        """The peak RSS [kB] of each flight process alive now (one per worker)."""
        import psutil

        peaks = (vm_hwm(child.pid) for child in psutil.Process().children(recursive=True))
        return [peak for peak in peaks if peak is not None]

    @staticmethod
    def runner_peak() -> int:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux


def vm_hwm(pid: int) -> int | None:
    """A process's peak RSS [kB] so far (Linux), None once it is gone."""
    try:
        with open(f"/proc/{pid}/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


class Counted:
    """A backend that calls `milestone(done)` after each outcome."""

    def __init__(self, backend: Backend, milestone: Callable[[int], None]) -> None:
        self.backend, self.milestone = backend, milestone
        self.description = backend.description

    def outcomes(self, flights: Sequence[Flight], archive: Path) -> Iterator[Outcome]:
        for done, outcome in enumerate(self.backend.outcomes(flights, archive), start=1):
            yield outcome
            self.milestone(done)

    def close(self) -> None:
        self.backend.close()


def scale(scenario: str, flights: int, stop: float, workers: int) -> None:
    """A long campaign's throughput and memory (see the module docstring)."""
    prepared = prepare_campaign(scenario, flights, stop_time=stop)
    print(f"{scenario}: {flights} flights of {stop:g} s on {workers} local workers; "
          f"load average before: {os.getloadavg()[0]:.2f}")  # fmt: skip
    started = time.perf_counter()
    with MemoryWatch() as watch, tempfile.TemporaryDirectory(prefix="vtol_scale_") as out:

        def milestone(done: int) -> None:
            if done not in (100, flights):
                return
            rate = done / (time.perf_counter() - started)
            peaks = sorted(watch.peaks.values()) or [0]
            runner = watch.runner_peak() / 1024
            now = ", ".join(f"{peak / 1024:.0f}" for peak in watch.alive())
            print(f"  {done:5d} flights, {rate:.2f} flights/s: runner peak RSS {runner:.0f} MB; workers' "
                  f"flight processes now, peak RSS: {now or '-'} MB; {len(watch.peaks)} flight processes so "
                  f"far, each peak RSS {peaks[0] / 1024:.0f}-{peaks[-1] / 1024:.0f} MB")  # fmt: skip

        backend = Counted(LocalPool(workers), milestone)
        result = run_campaign(prepared, Path(out), backend, say=lambda _: None, plots=False)
        runs = Path(out) / "runs.parquet"
        print(f"runs.parquet: {runs.stat().st_size / 1024:.0f} kB, {result.table.num_rows} rows "
              f"({result.counts['ok']} ok); load average after: {os.getloadavg()[0]:.2f}")  # fmt: skip


def as_installed() -> None:
    """Run every process as after a pip install in a user's shell: our modules' bytecode written
    (what pip does at install, and any first run) and PYTHONDONTWRITEBYTECODE, which some sandboxes
    and CI set (this project's machine does), left out of the environment every process started
    from here inherits (the Dask clusters' too). Otherwise every process compiles those of our
    modules that have no bytecode yet from source (measured: 0.2 s of a campaign's start), which
    libcosim's pool, loading no module of ours, never pays."""
    import compileall

    import vtol_cosim

    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    compileall.compile_dir(Path(vtol_cosim.__file__).parent, quiet=1)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="simultaneous")
    parser.add_argument("--stop", type=float, help="flight length [s] (default 30; --branching: 300)")
    parser.add_argument("--per-worker", type=int, default=8, help="flights per worker (default 8)")
    parser.add_argument(
        "--workers", type=worker_counts, help="worker counts, comma-separated (default 1,2,4; --branching: 1)"
    )
    parser.add_argument("--dask", action="store_true", help="also on a loopback Dask cluster")
    parser.add_argument("--branching", action="store_true", help="a release sweep, branched and not")
    parser.add_argument(
        "--repeat", type=int, help="--branching: both modes this many times (1); --versus: rounds (3)"
    )
    parser.add_argument("--versus", action="store_true", help="ours local, on Dask and a libcosim pool")
    parser.add_argument("--scale", action="store_true", help="a long campaign's memory and throughput")
    parser.add_argument("--flights", type=int, help="--versus: flights (8); --scale: flights (1000)")
    args = parser.parse_args()
    as_installed()
    if args.versus or args.scale:
        workers = (args.workers or [2])[0]
        if args.versus:
            stop = 300.0 if args.stop is None else args.stop
            versus(args.scenario, args.flights or 8, stop, workers, args.repeat or 3)
        else:
            scale(args.scenario, args.flights or 1000, 30.0 if args.stop is None else args.stop, workers)
        return
    if args.branching:
        for workers in args.workers or [1]:
            compare_branching(
                args.scenario, 300.0 if args.stop is None else args.stop, workers, args.repeat or 1
            )
        return
    args.stop = 30.0 if args.stop is None else args.stop
    counts = args.workers or [1, 2, 4]
    print(f"{args.scenario}, flights of {args.stop:g} s, {args.per_worker} per worker")
    print(f"{'backend':8s} {'workers':>7s} {'flights':>7s} {'wall [s]':>9s} {'flights/s':>10s} "
          f"{'speed-up':>9s} {'s/flight in process':>20s}")  # fmt: skip
    for kind in ("local", "dask") if args.dask else ("local",):
        base = None
        for workers in counts:
            flights = workers * args.per_worker
            cluster = None
            if kind == "local":
                backend = LocalPool(workers)
            else:
                cluster, backend = dask_backend(workers)
            try:
                wall, per_flight = measure(args.scenario, flights, args.stop, backend)
            finally:
                backend.close()
                if cluster is not None:
                    cluster.close()
            rate = flights / wall
            base = base or rate
            print(f"{kind:8s} {workers:7d} {flights:7d} {wall:9.2f} {rate:10.2f} {rate / base:9.2f} "
                  f"{per_flight:20.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
