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
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from vtol_cosim.campaign.branching import BranchingPool
from vtol_cosim.campaign.run import CampaignResult, PreparedCampaign, prepare_campaign, run_campaign
from vtol_cosim.campaign.runner import Backend, DaskCluster, LocalPool
from vtol_cosim.campaign.spec import Variation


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
    parser.add_argument("--repeat", type=int, default=1, help="--branching: both modes this many times")
    args = parser.parse_args()
    if args.branching:
        for workers in args.workers or [1]:
            compare_branching(args.scenario, 300.0 if args.stop is None else args.stop, workers, args.repeat)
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
