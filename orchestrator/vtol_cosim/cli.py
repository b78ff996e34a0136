"""The `vtol-cosim` command: build the FMUs and SSP archives, check a system, run flights.

Every error ends in one line on stderr, `vtol-cosim: error: ...`, naming the file, element or
variable, and no traceback (`--debug` shows it): exit code 2 for bad input (command-line values
included), 1 for a run that fails, 3 for an internal error (a bug), 130 after Ctrl-C and 143
after SIGTERM (docs/errors.md).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from vtol_cosim import __version__
from vtol_cosim.campaign.cli import register as register_campaign
from vtol_cosim.cli_coupling import add_coupling_options, coupling_settings
from vtol_cosim.cli_types import ascii_float, ascii_int
from vtol_cosim.errors import EXIT_BAD_INPUT, EXIT_INTERNAL_ERROR, EXIT_RUN_FAILED, Interrupted, one_line
from vtol_cosim.master.algorithms import ALGORITHMS

EPILOG = """\
examples:
  vtol-cosim paper --out results/            both flights of the study, plots, comparison with the paper
  vtol-cosim list                            the scenarios you can run
  vtol-cosim run simultaneous --out runs/sim both stores released at 200 s, wind on
  vtol-cosim run staggered --out runs/stag --algorithm gauss-seidel --step 0.005
  vtol-cosim run calm --out runs/calm --set Controller.Kp_t=30 --stop 250
  vtol-cosim run ssp/simultaneous.ssp --out runs/seed7 --seed 7
  vtol-cosim validate ssp/staggered.ssp      check an archive, folder or .ssd without running it
  vtol-cosim build                           rebuild fmus/*.fmu and ssp/*.ssp from the sources
  vtol-cosim build --fmi-version 3           the same as FMI 3.0, in fmus/fmi3/ and ssp/fmi3/
  vtol-cosim export fmus-for-my-tool/        the five FMUs and the .ssp archives, to take elsewhere
  vtol-cosim campaign simultaneous --runs 10 --vary Wind.W20=7.72,15.4,23.2 --out camp/w20
                                             10 seeds x 3 turbulence levels, flown in parallel

`run` and `paper` build whatever FMU or archive is missing or older than its sources first:
inside the clone vtol-cosim is installed from into its fmus/ and ssp/, anywhere else into a
cache folder of this installation (`vtol-cosim build --help` names it).
An output folder gets results.csv (time, then Component.variable), results.mat, summary.json
and PNG plots.
"""

__all__ = ["EXIT_BAD_INPUT", "EXIT_INTERNAL_ERROR", "EXIT_RUN_FAILED", "main", "make_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (and exit code 2, as all bad input)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")


def _build(args: argparse.Namespace) -> int:
    from vtol_cosim.build.fmus import build_all, output_dirs, pack_all, stale_fmus

    fmu_dir, ssp_dir = output_dirs(args.fmi_version, None if args.out is None else Path(args.out))
    for path in build_all(fmu_dir, names=args.fmus or None, fmi_version=args.fmi_version):
        print(f"built {path}")
    if not args.fmus or not stale_fmus(fmu_dir):
        try:
            for path in pack_all(fmu_dir, ssp_dir):
                print(f"packed {path}")
        except FileNotFoundError as error:
            print(f"not packed: {error}", file=sys.stderr)
    return 0


def _progress_bar(stop: float, label: str):
    """A tqdm bar over simulated seconds, on a terminal only; returns (callback, close)."""
    if not sys.stderr.isatty() or not 0 < stop < 1e9:
        return None, lambda: None
    from tqdm import tqdm

    bar = tqdm(total=round(stop), unit="s", desc=label, leave=False, dynamic_ncols=True)

    def update(t: float) -> None:
        bar.update(round(t) - bar.n)

    return update, bar.close


def _spec(args: argparse.Namespace, source: str, out_dir: Path):
    from vtol_cosim.api import ScenarioSpec
    from vtol_cosim.plan.checks import Override

    return ScenarioSpec(
        source=source,
        out_dir=out_dir,
        stop_time=args.stop,
        step_size=args.step,
        algorithm=args.algorithm,
        overrides=tuple(Override.parse(s) for s in args.set),
        seed=args.seed,
        processes=args.processes,
        worker_components=_names(args.worker_components),
        coupling=coupling_settings(args),
        solver_tolerance=getattr(args, "solver_tolerance", None),
        **_checkpoint_options(args),
    )


def _checkpoint_options(args: argparse.Namespace) -> dict:
    """`run`'s --checkpoint-at/--checkpoint-out and --from as ScenarioSpec fields (docs/checkpoints.md)."""
    at, out = getattr(args, "checkpoint_at", None), getattr(args, "checkpoint_out", None)
    if (at is None) != (out is None):
        from vtol_cosim.errors import ConfigurationError

        raise ConfigurationError(
            "give --checkpoint-at and --checkpoint-out together", element="--checkpoint-at"
        )
    resume = getattr(args, "resume_from", None)
    return {
        "checkpoints": () if at is None else ((at, Path(out)),),
        "resume_from": None if resume is None else Path(resume),
    }


def _names(text: str | None) -> tuple[str, ...] | None:
    """`A,B` as ("A", "B"); None stays None."""
    return None if text is None else tuple(n.strip() for n in text.split(",") if n.strip())


def _run_one(spec, label: str):
    from vtol_cosim.api import run_scenario

    update, close = _progress_bar(spec.stop_time or 300.0, label)
    try:
        return run_scenario(spec, update)
    finally:
        close()


def _report(run) -> None:
    unconnected = [w for w in run.warnings if w.message.startswith("input is not connected")]
    for warning in run.warnings:
        if warning not in unconnected:
            print(f"warning: {warning}", file=sys.stderr)
    if unconnected:
        names = ", ".join(w.variable for w in unconnected)
        print(
            f"note: {len(unconnected)} inputs not connected, they keep their start values: {names}",
            file=sys.stderr,
        )
    from vtol_cosim.api import FMU_STEP

    if run.grid.places.get("step", {}).get("element") == FMU_STEP:
        print(f"note: step {run.grid.step:g} s: {FMU_STEP} (the SSD gives none)", file=sys.stderr)
    report = run.report
    if report.ended:
        print(f"note: {report.ended}", file=sys.stderr)
    simulated = report.end_time - run.grid.start
    print(
        f"{run.scenario}: {report.communication_points} points to t = {report.end_time:g} s in "
        f"{report.wall_time:.1f} s ({simulated / max(report.wall_time, 1e-9):.0f}x real time)"
    )
    if report.note:
        print(f"  {report.note}")
    if run.summary is not None:
        for r in run.summary.releases:
            print(
                f"  release of {', '.join(r.stores)} at {r.time:g} s: mass {r.mass_before:.2f} -> "
                f"{r.mass_after:.2f} kg, altitude excursion {r.excursion:.3f} m, "
                f"recovery {r.recovery_time:.1f} s"
            )
        roll, pitch = run.summary.peak_roll, run.summary.peak_pitch
        print(
            f"  tracking RMSE {run.summary.tracking_rmse:.3f} m, peak roll {roll:.4f} rad "
            f"({math.degrees(roll):.2f} deg), peak pitch {pitch:.4f} rad ({math.degrees(pitch):.2f} deg)"
        )
    if run.files:
        print(f"  wrote {len(run.files)} files to {run.files[0].parent}")


def _start_plots() -> None:
    """Start the plot process now: its imports then run on the other core while this one works."""
    from vtol_cosim.study.plot_process import start_plot_process

    start_plot_process()


def _run(args: argparse.Namespace) -> int:
    _start_plots()
    _report(_run_one(_spec(args, args.scenario, Path(args.out)), str(args.scenario)))
    return 0


def _paper(args: argparse.Namespace) -> int:
    from vtol_cosim.outputs.files import check_encodable, refuse_link
    from vtol_cosim.study.paper import write_comparison
    from vtol_cosim.study.plot_process import drawn_at_end

    _start_plots()
    out = Path(args.out)
    check_encodable(out)
    summaries = {}
    with drawn_at_end():  # the second flight flies while the first one's plots are drawn
        for scenario in ("simultaneous", "staggered"):
            refuse_link(out / scenario)
            run = _run_one(_spec(args, scenario, out / scenario), scenario)
            _report(run)
            summaries[scenario] = run.summary
    path = write_comparison(summaries, out)
    print(path.read_text(encoding="utf-8"))
    print(f"comparison written to {path}")
    return 0


def _validate(args: argparse.Namespace) -> int:
    from vtol_cosim.build.source import resolve_source
    from vtol_cosim.plan.arrays import expand_arrays
    from vtol_cosim.plan.checks import check_system, read_fmu_infos
    from vtol_cosim.plan.fmu_contents import content_problems
    from vtol_cosim.ssp.reader import open_system
    from vtol_cosim.ssp.schema import system_problems, xsd_errors

    path = resolve_source(args.path)
    if path.suffix.lower() in (".ssv", ".ssm"):
        problems = [f"{e} (XSD)" for e in xsd_errors(path)]
        found = []
    else:  # the files `run` checks: the SSD and the .ssv, .ssm and .ssb files it uses
        with open_system(path) as read:
            problems = [str(p) for p in system_problems(read)]
            system = expand_arrays(read)  # SSP 2.0 arrays as their elements, as a run sees them
            infos, read_problems = read_fmu_infos(system)
            found = read_problems + check_system(system, infos) + content_problems(infos, system.display)
    problems += [str(p) for p in found]
    errors = sum(1 for p in found if p.severity == "error") + sum(1 for p in problems if p.endswith("(XSD)"))
    for problem in problems:
        print(one_line(problem))
    print(one_line(f"{path}: {errors} errors, {len(problems) - errors} warnings"))
    return EXIT_BAD_INPUT if errors else 0


def _list(args: argparse.Namespace) -> int:
    from vtol_cosim.build.fmus import scenario_description, scenario_names

    for name in scenario_names():
        print(f"{name:14s} {scenario_description(name)}")
    return 0


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    parser.add_argument(
        "--stop", type=ascii_float, metavar="S", help="stop time [s] (default: the SSD's, 300 s)"
    )
    parser.add_argument(
        "--step", type=ascii_float, metavar="H", help="communication step [s] (default: the SSD's, 0.01)"
    )
    parser.add_argument(
        "--algorithm",
        choices=tuple(ALGORITHMS),
        default="jacobi",
        help="coupling: " + " or ".join(f"{name} ({a.summary})" for name, a in ALGORITHMS.items()),
    )
    add_coupling_options(parser)
    parser.add_argument(
        "--solver-tolerance",
        type=ascii_float,
        metavar="TOL",
        help="relative tolerance of the ODE solver (CVode) of model-exchange FMUs (default 1e-6)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="Component.parameter=value",
        help="override a parameter (repeatable), e.g. --set Wind.W20=15.4",
    )
    parser.add_argument("--seed", type=ascii_int, metavar="N", help="seed of every random stream (Wind.seed)")
    parser.add_argument(
        "--processes",
        choices=("1", "2", "auto"),
        default="auto",
        help="processes stepping the FMUs (jacobi, x86-64): auto = 2 for runs of 5000 steps or more "
        "while other work leaves 1.5 CPUs free (measured while this command runs), else 1; "
        "the results are the same",
    )
    parser.add_argument(
        "--worker-components",
        metavar="A,B",
        help="with 2 processes: the components the second one steps "
        "(default: the best split of the SSD's step costs)",
    )


class _BuildHelp(argparse.Action):
    """`build --help`, naming the default folder: found only when asked (platformdirs is not
    imported by every command)."""

    def __call__(self, parser, namespace, values, option_string=None) -> None:  # noqa: ANN001
        from vtol_cosim.paths import CHECKOUT, user_cache_root

        default = f"this installation's cache folder, {user_cache_root()}"
        if CHECKOUT is not None:
            inside = f"the clone vtol-cosim is installed from ({CHECKOUT}) when run inside it"
            default = f"{inside}, else {default}"
        parser.description = f"{parser.description} Default DIR: {default}."
        parser.print_help()
        parser.exit()


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="vtol-cosim",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog=EPILOG,
        description="Co-simulate the VTOL UAV of the study (five FMI 2.0 FMUs coupled by an SSP 1.0 system): "
        "take-off, circle, store releases, Dryden turbulence.",
    )
    parser.add_argument("--version", action="version", version=f"vtol-cosim {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=_Parser)

    run = commands.add_parser(
        "run",
        help="run one flight and write results, summary and plots",
        description="Run one flight: a scenario name (see `list`) or an .ssp/.ssd/folder.",
    )
    run.add_argument("scenario", metavar="SCENARIO|PATH")
    _add_run_options(run)
    run.add_argument(
        "--checkpoint-at",
        type=ascii_float,
        metavar="T",
        help="save the whole system at communication point T [s]",
    )
    run.add_argument("--checkpoint-out", metavar="FILE", help="the checkpoint file --checkpoint-at writes")
    run.add_argument(
        "--from",
        dest="resume_from",
        metavar="FILE",
        help="continue the flight saved in a checkpoint file (parameters that act after it may differ)",
    )
    run.set_defaults(handler=_run)

    paper = commands.add_parser(
        "paper",
        help="run both flights of the study and compare with its figures",
        description="Run `simultaneous` and `staggered` with wind into OUT/<scenario>/ "
        "and write OUT/comparison.md.",
    )
    _add_run_options(paper)
    paper.set_defaults(handler=_paper)

    validate = commands.add_parser(
        "validate",
        help="check an SSP system against the XSD and the FMUs",
        description="Report every problem of a system (XSD, FMUs, connectors, "
        "connections, parameters), each with its place.",
    )
    validate.add_argument("path", metavar="SCENARIO|PATH")
    validate.set_defaults(handler=_validate)

    listing = commands.add_parser("list", help="list the scenarios")
    listing.set_defaults(handler=_list)

    build = commands.add_parser(
        "build",
        help="build the FMUs from their sources into fmus/*.fmu and pack ssp/<scenario>.ssp",
        description="Build the five FMUs into DIR/fmus/ and pack each scenario's self-contained archive "
        "into DIR/ssp/.",
        add_help=False,
    )
    build.add_argument("-h", "--help", action=_BuildHelp, nargs=0, help="show this help message and exit")
    build.add_argument("fmus", nargs="*", help="model identifiers to build (default: all)")
    build.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        default=2,
        help="2 (default): fmus/*.fmu and ssp/*.ssp; 3: FMI 3.0 FMUs in fmus/fmi3/ and "
        "their archives in ssp/fmi3/",
    )
    build.add_argument("--out", metavar="DIR", help="write DIR/fmus/ and DIR/ssp/ (created if needed)")
    build.set_defaults(handler=_build)

    export = commands.add_parser(
        "export",
        help="write the five FMUs and the scenarios' .ssp archives into a folder, for another tool",
        description="The same as `build --out DIR`: DIR/fmus/*.fmu and DIR/ssp/<scenario>.ssp.",
    )
    export.add_argument("out", metavar="DIR", help="the folder (created if needed)")
    export.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        default=2,
        help="2 (default) or 3: FMI 3.0 FMUs in DIR/fmus/fmi3/, archives in DIR/ssp/fmi3/",
    )
    export.set_defaults(handler=_build, fmus=[])
    register_campaign(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command; every error becomes one line on stderr and an exit code (see the module docstring)."""
    from vtol_cosim import cpu_load

    cpu_load.start()  # what other work keeps busy is measured from here (--processes auto, plots)
    from vtol_cosim.errors import VtolCosimError
    from vtol_cosim.master.interrupts import terminate_like_interrupt

    args = make_parser().parse_args(argv)
    terminate_like_interrupt()
    try:
        return args.handler(args)
    except KeyboardInterrupt as error:
        if args.debug:
            raise
        interrupted = error if isinstance(error, Interrupted) else Interrupted()
        print(f"vtol-cosim: {interrupted}", file=sys.stderr)
        return interrupted.exit_code
    except VtolCosimError as error:
        if args.debug:
            raise
        print(f"vtol-cosim: error: {one_line(str(error))}", file=sys.stderr)
        return error.exit_code
    except (ValueError, OSError) as error:  # bad input met outside our checks (build, file system)
        if args.debug:
            raise
        print(f"vtol-cosim: error: {one_line(str(error))}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Exception as error:  # a bug: one line, the traceback under --debug
        if args.debug:
            raise
        print(
            f"vtol-cosim: internal error: {type(error).__name__}: {one_line(str(error))} "
            "(run again with --debug for the traceback, and please report it)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
