"""`vtol-cosim campaign`: many flights of one scenario, on local processes or a Dask cluster.

`register(subparsers)` adds the subcommand to the main parser; its handler raises the project's
errors (a ConfigurationError for bad input), which the main command prints as one line. Exit code
0 when every flight has its final row (ok or failed), 1 when some crashed or timed out (flown again
next time).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from vtol_cosim.cli_coupling import add_flight_options, coupling_settings
from vtol_cosim.cli_types import ascii_float, ascii_int
from vtol_cosim.components.options import add_replace_options, swapped_source
from vtol_cosim.errors import ConfigurationError
from vtol_cosim.wording import counted

if TYPE_CHECKING:
    import pyarrow as pa

    from vtol_cosim.campaign.runner import Backend
    from vtol_cosim.campaign.spec import FlightSettings

EXIT_INCOMPLETE = 1

EPILOG = """\
A campaign flies N seeds for every combination of the --vary values (their cartesian product).
Flight i of every combination flies the seed SeedSequence(S).spawn(...)[i] derives from --seed S,
whatever the worker count; a flight's run id hashes (scenario, seed, varied values, stop time).

examples:
  vtol-cosim campaign simultaneous --runs 20 --out camp/mc
      20 turbulence seeds of the study's first flight on every CPU of this machine
  vtol-cosim campaign simultaneous --runs 10 --vary Wind.W20=7.72,15.4,23.2 --out camp/w20
      light, moderate and severe turbulence, 10 seeds each (30 flights)
  vtol-cosim campaign staggered --runs 5 --vary PayloadRelease.t_release_right=60,100,140 \\
      --stop 230 --workers 2 --out camp/timing
  vtol-cosim campaign simultaneous --runs 500 --scheduler tcp://10.0.0.5:8786 --out camp/big
      on a running Dask cluster (dask scheduler; dask worker tcp://10.0.0.5:8786 --nthreads 1)

DIR gets runs.parquet (one row per flight: run id, seed, varied values, excursion and recovery
at each release, tracking RMSE, peak attitude, wall time, status and error), campaign.json and
PNG plots. Rows are written as flights finish; the same command again flies only what is
missing. A failed flight is a row with its error and does not stop the campaign.
"""


def register(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add `campaign` to the main command's subparsers."""
    parser = subparsers.add_parser(
        "campaign",
        help="run many flights (seeds x swept parameters) in parallel into runs.parquet",
        description="Run a Monte Carlo campaign or a parameter sweep of one scenario (name or .ssp path).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("scenario", metavar="SCENARIO|PATH")
    parser.add_argument(
        "--runs", type=ascii_int, required=True, metavar="N", help="seeds per combination of varied values"
    )
    parser.add_argument(
        "--seed",
        type=ascii_int,
        default=0,
        metavar="S",
        help="campaign seed the flight seeds derive from (default 0)",
    )
    parser.add_argument(
        "--vary",
        action="append",
        default=[],
        metavar="Component.parameter=v1,v2,...",
        help="sweep a parameter over these values (repeatable: the cartesian product is flown)",
    )
    where = parser.add_mutually_exclusive_group()
    where.add_argument(
        "--workers", type=ascii_int, metavar="W", help="local worker processes (default: the CPU count)"
    )
    where.add_argument(
        "--scheduler", metavar="tcp://HOST:PORT", help="run on the Dask cluster of this scheduler instead"
    )
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    add_flight_options(parser, "every flight")
    parser.add_argument(
        "--timeout",
        type=ascii_float,
        metavar="S",
        help="wall-clock limit of one flight [s]: a flight still flying then is killed and its row says so "
        "(flown again by the next command)",
    )
    parser.add_argument(
        "--branch",
        action="store_true",
        help="fly each prefix that flights share (same seed and values until a release) once, and "
        "continue the others from its checkpoints: the same rows, faster (local workers only)",
    )
    add_replace_options(parser)
    parser.add_argument(
        "--no-plots",
        action="store_true",
        help="write runs.parquet and campaign.json, no PNG plots (the same command without it flies nothing "
        "again and draws them)",
    )
    parser.set_defaults(handler=campaign_command)
    return parser


BRANCHING_ALGORITHMS = ("jacobi", "gauss-seidel")


def flight_settings(args: argparse.Namespace) -> FlightSettings:
    """The FlightSettings of `--set`, `--step`, `--algorithm`, the coupling options and `--envelope`."""
    from vtol_cosim.campaign.spec import FlightSettings
    from vtol_cosim.plan.checks import Override
    from vtol_cosim.study.envelope import Envelope

    return FlightSettings(
        overrides=Override.parse_all(args.set),
        step_size=args.step,
        algorithm=args.algorithm,
        coupling=coupling_settings(args),
        envelope=Envelope.parse(args.envelope),
    )


def campaign_command(args: argparse.Namespace) -> int:
    """Start the flight processes, then check the options, read (and with --replace swap) the
    system and prepare the campaign while they start; fly; print the rows' summary. This process
    too runs numpy on one thread (`host.one_thread_each`, before numpy is loaded): its own numpy work
    is the rows, and OpenBLAS's thread would spin beside the starting flight processes."""
    if args.branch and args.scheduler:
        raise ConfigurationError(
            "--branch flies on local workers only, not with --scheduler", element="--branch"
        )
    from vtol_cosim.campaign.host import one_thread_each

    one_thread_each(os.environ)
    early = _early_backend(args)  # flight processes that start while the campaign is prepared
    try:
        settings = _checked_settings(args)
        with swapped_source(args, Path(args.out)) as (scenario, label):  # the scenario itself if no --replace
            return _campaign(args, scenario, label, settings, early)
    finally:
        if early is not None:
            early.close()


def _checked_settings(args: argparse.Namespace) -> FlightSettings:
    """Every flight's settings, refused where the campaign cannot fly them."""
    settings = flight_settings(args)
    if args.branch and (
        settings.algorithm not in BRANCHING_ALGORITHMS or settings.coupling.extrapolation.active
    ):
        raise ConfigurationError(
            f"--branch continues checkpoints, which need --algorithm {' or '.join(BRANCHING_ALGORITHMS)} "
            "without extrapolation",
            element="--branch",
        )
    return settings


def _early_backend(args: argparse.Namespace) -> Backend | None:
    """The Dask cluster's or the local workers' flight processes, started now (None: --branch,
    whose pool starts its own)."""
    from vtol_cosim.campaign.runner import DaskCluster, LocalPool

    if args.scheduler:
        return DaskCluster(args.scheduler, flight_timeout=args.timeout)
    if args.branch:
        return None
    local = LocalPool(args.workers, timeout=args.timeout)
    local.start_early()
    return local


def _campaign(
    args: argparse.Namespace,
    scenario: str | Path,
    label: str | None,
    settings: FlightSettings,
    early: Backend | None,
) -> int:
    from vtol_cosim.campaign.run import prepare_campaign, run_campaign
    from vtol_cosim.campaign.runner import default_workers
    from vtol_cosim.campaign.spec import Variation

    variations = tuple(Variation.parse(text) for text in args.vary)
    prepared = prepare_campaign(
        scenario,
        args.runs,
        seed=args.seed,
        variations=variations,
        stop_time=args.stop,
        settings=settings,
        label=label,
    )
    backend: Backend
    if early is not None:
        backend = early
    else:
        from vtol_cosim.campaign.branching import BranchingPool

        backend = BranchingPool(args.workers or default_workers(), timeout=args.timeout)
    out = Path(args.out)
    try:
        result = run_campaign(prepared, out, backend, plots=not args.no_plots)
    except KeyboardInterrupt:
        print(f"interrupted: the finished flights are in {out / 'runs.parquet'}; the same command resumes")
        raise
    finally:
        if early is None:  # the early backend is the caller's to close
            backend.close()
    counts = result.counts
    rate = result.flown / result.wall_time if result.wall_time > 0 else 0.0
    if result.flown:
        print(
            f"flew {counted(result.flown, 'flight')} in {result.wall_time:.1f} s ({rate:.2f} flights/s): "
            f"{counts['ok']} ok, {counts['failed']} failed, {counts['crashed']} crashed"
            + (f", {counts['timeout']} timed out" if counts["timeout"] else "")
        )
    _print_excursions(result.table, prepared.release_slots)
    plots = (
        counted(len(result.files), "plot") if result.files else "no plots (no flight ended ok with a release)"
    )
    if args.no_plots:
        plots = "no plots (--no-plots)"
    print(f"wrote {out / 'runs.parquet'} ({counted(result.table.num_rows, 'flight')}) and {plots}")
    again = counts["crashed"] + counts["timeout"]
    if again:
        print(
            f"{counted(again, 'flight')} crashed or timed out: the same command flies them again",
            file=sys.stderr,
        )
        return EXIT_INCOMPLETE
    return 0


def _print_excursions(table: pa.Table, release_slots: int) -> None:
    """The excursion's spread for each kind of release (the stores it drops), as the plots group them."""
    from vtol_cosim.campaign.releases import excursions, flown_and_kept, release_kinds, releases_by_stores

    rows, lost = flown_and_kept(table.to_pylist())
    if lost:
        print(
            f"  {counted(lost, 'lost flight')} (outcome lost in runs.parquet) left out of the figures below"
        )
    releases = releases_by_stores(rows, release_slots)
    for kind, label in release_kinds(releases):
        excursion = excursions(releases, kind)
        print(
            f"  release of {label}: altitude excursion mean {statistics.fmean(excursion):.3f} m, "
            f"min {min(excursion):.3f}, max {max(excursion):.3f} over {counted(len(excursion), 'flight')}"
        )
