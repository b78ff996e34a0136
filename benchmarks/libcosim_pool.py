"""What a user writes to fly a campaign with libcosim: a process pool, a fresh process per flight.

    python benchmarks/libcosim_pool.py ARCHIVE.ssp --stop 300 --workers 2 --seeds 12,34,56

Each flight is `CosimExecution.from_ssp_file` with the flight's seed given to every slave's
Integer variable `seed`, then `simulate_until(stop)`; nothing is recorded. The pool has `--workers`
processes and replaces each after one flight (`maxtasksperchild=1`). Prints one line: the wall
time from the pool's creation to the last flight's end [s] and the flights. campaign_throughput.py
runs it side by side with our campaign runner.
"""

from __future__ import annotations

import argparse
import multiprocessing
import time

from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level

NANOSECONDS = 1_000_000_000


def fly(archive: str, seed: int, stop: float) -> float:
    """One flight in this pool process; its wall time [s]."""
    started = time.perf_counter()
    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(archive)
    for slave in execution.slave_infos():
        for variable in execution.slave_variables(slave.index):
            if variable.name == b"seed":
                execution.integer_initial_value(slave.index, variable.reference, seed)
    if not execution.simulate_until(round(stop * NANOSECONDS)):
        raise RuntimeError(f"libcosim failed the flight of seed {seed}")
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("archive")
    parser.add_argument("--stop", type=float, default=300.0)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seeds", required=True, help="comma-separated: one flight per seed")
    args = parser.parse_args()
    seeds = [int(word) for word in args.seeds.split(",")]
    started = time.perf_counter()
    with multiprocessing.Pool(args.workers, maxtasksperchild=1) as pool:
        pool.starmap(fly, [(args.archive, seed, args.stop) for seed in seeds], chunksize=1)
    print(f"wall {time.perf_counter() - started:.3f} flights {len(seeds)}")


if __name__ == "__main__":
    main()
