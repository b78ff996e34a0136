"""The `vtol-cosim` command: build the FMUs and SSP archives, check a system, run flights.

Every error ends in one line on stderr, `vtol-cosim: error: ...`, naming the file, element or
variable, and no traceback (`--debug` shows it): exit code 2 for bad input (command-line values
included), 1 for a run that fails, 3 for an internal error (a bug), 130 after Ctrl-C and 143
after SIGTERM (docs/errors.md). A flight that completes but loses its aircraft (study/envelope.py)
ends with 4, the loss in its summary line.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from vtol_cosim import __version__
from vtol_cosim.campaign.cli import register as register_campaign
from vtol_cosim.cli_coupling import add_flight_options, coupling_settings
from vtol_cosim.cli_streams import require_working_directory, standard_streams
from vtol_cosim.cli_types import ascii_float, ascii_int
from vtol_cosim.components.cli import register as register_components
from vtol_cosim.components.options import add_replace_options
from vtol_cosim.errors import (
    EXIT_BAD_INPUT,
    EXIT_FLIGHT_LOST,
    EXIT_INTERNAL_ERROR,
    EXIT_RUN_FAILED,
    ConfigurationError,
    Interrupted,
    VtolCosimError,
    one_line,
    place,
)
from vtol_cosim.session import Session
from vtol_cosim.wording import counted

EPILOG = """\
examples:
  vtol-cosim paper --out results/            both flights of the study, plots, comparison with the paper
  vtol-cosim list                            the scenarios you can run
  vtol-cosim run simultaneous --out runs/s1  both stores released at 200 s, wind on
  vtol-cosim run staggered --out runs/stag --algorithm gauss-seidel --step 0.005
  vtol-cosim run calm --out runs/calm --set Controller.Kp_t=30 --stop 250
  vtol-cosim run simultaneous --out runs/seed7 --seed 7 --outputs summary,plots
  vtol-cosim validate staggered              check a scenario, archive, folder or .ssd without running it
  vtol-cosim build                           fmus/*.fmu and ssp/*.ssp from the sources (what changed)
  vtol-cosim build --fmi-version 3           the same as FMI 3.0, in fmus/fmi3/ and ssp/fmi3/
  vtol-cosim export my-tool/                 the five FMUs and the .ssp archives, to take elsewhere
  vtol-cosim run my-tool/ssp/staggered.ssp --out runs/s
                                             a system by its path: an .ssp, an unpacked folder, an .ssd
  vtol-cosim campaign simultaneous --runs 10 --vary Wind.W20=7.72,15.4,23.2 --out camp/w20
                                             10 seeds x 3 turbulence levels, flown in parallel
  vtol-cosim check-fmu mine.fmu --as Controller   your FMU against the contract and our FMU's tests
  vtol-cosim paper --out mine/ --replace Controller=mine.fmu   the study flown with your FMU

`run` and `paper` build whatever FMU or archive is missing or not of its current sources first:
inside the clone vtol-cosim is installed from into its fmus/ and ssp/, anywhere else into a
cache folder of this installation (`vtol-cosim build --help` names it).
An output folder gets results.csv (time, then Component.variable), results.mat, summary.json
and PNG plots (--outputs chooses). A flight whose aircraft leaves its envelope (ground contact,
attitude, altitude band, rotor saturation: --envelope) is lost: the summary line says when and why,
and the command exits with 4.
"""

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FLIGHT_LOST",
    "EXIT_INTERNAL_ERROR",
    "EXIT_RUN_FAILED",
    "main",
    "make_parser",
]

# The library's errors name its arguments (vtol_cosim.run's, Simulation's); the command line names
# the flags that give them.
FLAGS = {
    "stop": "--stop",
    "step": "--step",
    "seed": "--seed",
    "algorithm": "--algorithm",
    "processes": "--processes",
    "worker_components": "--worker-components",
    "coupling.extrapolation.order": "--extrapolation",
    "coupling.extrapolation.lead": "--extrapolation-lead",
    "coupling.extrapolation.per_input": "--extrapolate",
    "coupling.step_control.tolerance": "--tolerance",
    "coupling.step_control.max_step": "--max-step",
    "coupling.step_control.min_step": "--min-step",
}


def flag_of(element: str | None) -> str | None:
    """The command line's name for an argument an error names (`seed=7` is `--seed 7`); else as it is."""
    if element is None:
        return None
    name, equals, value = element.partition("=")
    if name in FLAGS:
        return f"{FLAGS[name]} {value}" if equals else FLAGS[name]
    return element


def error_text(error: VtolCosimError) -> str:
    """How the command line states an error: a configuration error names the flag, not the argument."""
    if isinstance(error, ConfigurationError) and flag_of(error.element) != error.element:
        return one_line(f"{place(error.file, flag_of(error.element), error.variable)}{error.detail}")
    return one_line(str(error))


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (and exit code 2, as all bad input)."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {one_line(message)} (see {self.prog} --help)\n")

    def parse_args(self, args=None, namespace=None):  # noqa: ANN001, ANN201 - argparse's signature
        """As argparse, but arguments no parser knows are the chosen command's error, which points at
        its own help (`vtol-cosim campaign --help`), not the top level's."""
        namespace, extras = self.parse_known_args(args, namespace)
        if extras:
            words = list(sys.argv[1:] if args is None else args)
            command = getattr(namespace, "command", None)
            before = command in words and extras[0] in words[: words.index(command)]
            owner = self if before else self._command_parser(command)
            owner.error(f"unrecognized arguments: {' '.join(extras)}")
        return namespace

    def _command_parser(self, command: str | None) -> argparse.ArgumentParser:
        """The subcommand's parser (this one when there is none)."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction) and command in action.choices:
                return action.choices[command]
        return self


def _build(args: argparse.Namespace) -> int:
    from vtol_cosim.build.fmus import build_all, output_dirs, pack_all, stale_fmus

    if args.out is not None:
        _require_folder(Path(args.out), "--out" if args.command == "build" else "DIR")
    fmu_dir, ssp_dir = output_dirs(args.fmi_version, None if args.out is None else Path(args.out))
    built = build_all(fmu_dir, names=args.fmus or None, fmi_version=args.fmi_version)
    for path in built:
        print(f"built {path}")
    if not built:
        print(f"the FMUs in {fmu_dir} are those of the sources: nothing to build")
    if not args.fmus or not stale_fmus(fmu_dir, args.fmi_version):
        try:
            packed = pack_all(fmu_dir, ssp_dir)
        except FileNotFoundError as error:
            print(f"not packed: {error}", file=sys.stderr)
            return 0
        for path in packed:
            print(f"packed {path}")
        if not packed:
            print(f"the archives in {ssp_dir} hold what they would be packed from: nothing to pack")
    return 0


def _require_folder(path: Path, element: str) -> None:
    """A ConfigurationError unless `path` and what is above it are folders (or not there yet)."""
    from vtol_cosim.errors import ConfigurationError

    for part in (path, *path.parents):
        if part.exists() and not part.is_dir():
            why = "give a folder" if part == path else f"{path} cannot be a folder"
            raise ConfigurationError(f"{part} is a file: {why}", element=element)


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
    from vtol_cosim.components.options import replacements_from_args
    from vtol_cosim.plan.checks import Override
    from vtol_cosim.study.envelope import Envelope

    return ScenarioSpec(
        source=source,
        out_dir=out_dir,
        stop_time=args.stop,
        step_size=args.step,
        algorithm=args.algorithm,
        overrides=Override.parse_all(args.set),
        seed=args.seed,
        processes=args.processes,
        worker_components=_names(args.worker_components),
        coupling=coupling_settings(args),
        replace={r.component: r for r in replacements_from_args(args)},
        envelope=Envelope.parse(args.envelope),
        outputs=_outputs(args.outputs),
        solver_tolerance=getattr(args, "solver_tolerance", None),
        **_checkpoint_options(args),
    )


OUTPUT_NAMES = ("csv", "mat", "summary", "plots")


def _outputs(text: str | None):
    """`--outputs csv,summary` as api.Outputs (None: every output)."""
    from vtol_cosim.api import Outputs
    from vtol_cosim.errors import ConfigurationError

    if text is None:
        return Outputs()
    names = [n.strip() for n in text.split(",")]
    unknown = [n for n in names if n not in OUTPUT_NAMES]
    if unknown or not any(names):
        raise ConfigurationError(
            f"{', '.join(repr(n) for n in unknown) or 'nothing'}: give a comma-separated list of "
            f"{', '.join(OUTPUT_NAMES)}",
            element="--outputs",
        )
    return Outputs(**{name: name in names for name in OUTPUT_NAMES})


def _checkpoint_options(args: argparse.Namespace) -> dict:
    """`run`'s --checkpoint-at/--checkpoint-out and --from as ScenarioSpec fields (docs/checkpoints.md)."""
    at, out = getattr(args, "checkpoint_at", None), getattr(args, "checkpoint_out", None)
    if (at is None) != (out is None):
        raise ConfigurationError(
            "give --checkpoint-at and --checkpoint-out together", element="--checkpoint-at"
        )
    resume = getattr(args, "resume_from", None)
    return {
        "checkpoints": () if at is None or out is None else ((at, Path(out)),),
        "resume_from": None if resume is None else Path(resume),
    }


MAX_WARNINGS = 20  # warnings a run prints; the rest are counted (an .ssv may bind 80 000 unknown names)
MAX_PROBLEMS = 200  # problems `validate` prints; the rest are counted


def _at_most(items: list, limit: int, what: str) -> list:
    """The first `limit` items and, if there are more, a line counting the others."""
    if len(items) <= limit:
        return items
    return [*items[:limit], f"... and {len(items) - limit} more {what}"]


def _names(text: str | None) -> tuple[str, ...] | None:
    """`A,B` as ("A", "B"); None stays None."""
    return None if text is None else tuple(n.strip() for n in text.split(",") if n.strip())


def _run_one(spec, label: str, session: Session):
    from vtol_cosim.api import run_scenario
    from vtol_cosim.cli_interrupts import guard_run

    update, close = _progress_bar(spec.stop_time or 300.0, label)
    try:
        return run_scenario(spec, update, supervise=guard_run, session=session)
    finally:
        close()


def _report(run) -> None:
    unconnected = [w for w in run.warnings if w.message.startswith("input is not connected")]
    others = [w for w in run.warnings if not w.message.startswith("input is not connected")]
    for line in _at_most(others, MAX_WARNINGS, "warnings (`vtol-cosim validate` lists them all)"):
        print(f"warning: {one_line(str(line))}", file=sys.stderr)
    if unconnected:
        names = one_line(", ".join(w.variable for w in unconnected))
        print(
            f"note: {counted(len(unconnected), 'input')} not connected, keeping the start values: {names}",
            file=sys.stderr,
        )
    from vtol_cosim.api import FMU_STEP

    if run.grid.places.get("step", {}).get("element") == FMU_STEP:
        print(f"note: step {run.grid.step:g} s: {FMU_STEP} (the SSD gives none)", file=sys.stderr)
    report = run.report
    if report.ended:
        print(f"note: {report.ended}", file=sys.stderr)
    simulated = report.end_time - run.grid.start
    summary = run.summary
    lost = (
        ""
        if summary is None or summary.loss_time is None
        else f"aircraft LOST at t = {summary.loss_time:g} s ({summary.loss_cause}); "
    )
    print(
        f"{run.scenario}: {lost}{report.communication_points} points to t = {report.end_time:g} s in "
        f"{report.wall_time:.1f} s ({simulated / max(report.wall_time, 1e-9):.0f}x real time)"
    )
    if report.note:
        print(f"  {report.note}")
    if run.summary is not None:
        for r in run.summary.releases:
            print(f"  release of {', '.join(r.stores)} at {r.time:g} s: {_release_figures(r)}")
        roll, pitch = run.summary.peak_roll, run.summary.peak_pitch
        print(
            f"  tracking RMSE {run.summary.tracking_rmse:.3f} m, peak roll {roll:.4f} rad "
            f"({math.degrees(roll):.2f} deg), peak pitch {pitch:.4f} rad ({math.degrees(pitch):.2f} deg)"
        )
    if run.spec.resume_from is not None:
        print(f"  continued the flight saved in {run.spec.resume_from}")
    for at, path in run.spec.checkpoints:
        print(f"  checkpoint at t = {at:g} s written to {path}")
    if run.files:
        print(f"  wrote {counted(len(run.files), 'file')} to {run.files[0].parent}")


def _release_figures(r) -> str:  # noqa: ANN001 - a study.summary.Release
    """What the summary line says of one release: its figures, or why there are none or few."""
    mass = f"mass {r.mass_before:.2f} -> {r.mass_after:.2f} kg"
    if r.excursion is None:
        return f"{mass}, after the loss of the aircraft: not measured"
    if r.recovery_time is None:
        recovery = "lost before recovering"
    elif not r.recovered:
        recovery = f"not recovered within its {r.recovery_time:.1f} s window"
    else:
        recovery = f"recovery {r.recovery_time:.1f} s"
    return f"{mass}, altitude excursion {r.excursion:.3f} m, {recovery}"


def _exit_code(*runs) -> int:  # noqa: ANN002 - api.RunResult
    """EXIT_FLIGHT_LOST when a flight lost its aircraft (docs/errors.md), else 0."""
    lost = any(run.summary is not None and run.summary.loss_time is not None for run in runs)
    return EXIT_FLIGHT_LOST if lost else 0


def _run(args: argparse.Namespace) -> int:
    args.session.plots.start()  # now: its imports then run on the other core while this one works
    run = _run_one(_spec(args, args.scenario, Path(args.out)), str(args.scenario), args.session)
    _report(run)
    return _exit_code(run)


def _paper(args: argparse.Namespace) -> int:
    from vtol_cosim.outputs.files import check_encodable, refuse_link
    from vtol_cosim.study.paper import write_comparison

    plots = args.session.plots
    plots.start()  # now: its imports then run on the other core while this one works
    out = Path(args.out)
    check_encodable(out)
    summaries, runs = {}, []
    with plots.drawn_at_end():  # the second flight flies while the first one's plots are drawn
        for scenario in ("simultaneous", "staggered"):
            refuse_link(out / scenario)
            run = _run_one(_spec(args, scenario, out / scenario), scenario, args.session)
            _report(run)
            summaries[scenario] = run.summary
            runs.append(run)
    path = write_comparison(summaries, out)
    print(path.read_text(encoding="utf-8"))
    print(f"comparison written to {path}")
    return _exit_code(*runs)


def _validate(args: argparse.Namespace) -> int:
    from vtol_cosim.build.source import resolve_source
    from vtol_cosim.components.options import replacements_from_args
    from vtol_cosim.components.swap import ContractMismatch, replace_components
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
            try:
                system = expand_arrays(replace_components(read, replacements_from_args(args)))
            except ContractMismatch as mismatch:  # one line per mismatch with the contract
                for problem in mismatch.problems:
                    print(one_line(str(problem)))
                why = "; ".join(filter(None, ("--replace against the contract", mismatch.hint)))
                print(one_line(f"{path}: {len(mismatch.problems)} errors ({why})"))
                return EXIT_BAD_INPUT
            infos, read_problems = read_fmu_infos(system)
            found = read_problems + check_system(system, infos) + content_problems(infos, system.display)
    problems += [str(p) for p in found]
    errors = sum(1 for p in found if p.severity == "error") + sum(1 for p in problems if p.endswith("(XSD)"))
    for problem in _at_most(problems, MAX_PROBLEMS, "problems"):
        print(one_line(problem))
    print(one_line(f"{path}: {counted(errors, 'error')}, {counted(len(problems) - errors, 'warning')}"))
    return EXIT_BAD_INPUT if errors else 0


def _list(args: argparse.Namespace) -> int:
    from vtol_cosim.build.fmus import scenario_description, scenario_names

    for name in scenario_names():
        sets = scenario_description(name)
        first, *others = sets or [("", "")]
        print(f"{name:14s} {': '.join(p for p in first if p)}")
        for component, text in others:
            print(f"{'':14s} {component}: {text}")
    return 0


def _add_run_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", required=True, metavar="DIR", help="output folder (created if needed)")
    parser.add_argument(
        "--outputs",
        metavar="LIST",
        help="the files to write, comma-separated: csv (results.csv), mat (results.mat), summary "
        "(summary.json), plots (the PNGs); default all",
    )
    add_flight_options(parser)
    parser.add_argument(
        "--solver-tolerance",
        type=ascii_float,
        metavar="TOL",
        help="relative tolerance of the ODE solver (CVode) of model-exchange FMUs (default 1e-6)",
    )
    add_replace_options(parser)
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
        from vtol_cosim.paths import checkout, user_cache_root

        default = f"this installation's cache folder, {user_cache_root()}"
        clone = checkout()
        if clone is not None:
            inside = f"the clone vtol-cosim is installed from ({clone}) when run inside it"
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
    add_replace_options(validate)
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
        type=ascii_int,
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
        type=ascii_int,
        choices=(2, 3),
        default=2,
        help="2 (default) or 3: FMI 3.0 FMUs in DIR/fmus/fmi3/, archives in DIR/ssp/fmi3/",
    )
    export.set_defaults(handler=_build, fmus=[])
    register_campaign(commands)
    register_components(commands)
    return parser


def _os_error_text(error: Exception) -> str:
    """`notes.txt/fmus: Not a directory` for an OSError naming its file (not "[Errno 20] ...")."""
    if isinstance(error, OSError) and error.filename is not None and error.strerror:
        other = f" -> {error.filename2}" if error.filename2 is not None else ""
        return f"{error.filename}{other}: {error.strerror}"
    return str(error)


def main(argv: list[str] | None = None) -> int:
    """Run the command; every error becomes one line on stderr and an exit code (see the module docstring)."""
    from vtol_cosim.cpu_load import CpuWindow

    # the command's session: what other work keeps busy is measured from here (--processes auto,
    # plots); its plot process and folders go when the command ends
    session = Session(CpuWindow.started())
    from vtol_cosim.cli_interrupts import terminate_like_interrupt

    with session, standard_streams():
        args = make_parser().parse_args(argv)
        args.session = session  # the commands that run flights run them in it
        terminate_like_interrupt()
        return _handle(args)


def _handle(args: argparse.Namespace) -> int:
    """`args.handler(args)`, its errors as one line each (see the module docstring)."""
    try:
        require_working_directory()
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
        print(f"vtol-cosim: error: {error_text(error)}", file=sys.stderr)
        return error.exit_code
    except (ValueError, OSError) as error:  # bad input met outside our checks (build, file system)
        if args.debug:
            raise
        print(f"vtol-cosim: error: {one_line(_os_error_text(error))}", file=sys.stderr)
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


def command() -> None:
    """The `vtol-cosim` program: `main`, its code pinned as the process's exit status (an FMU's
    library cannot change it at exit: master/process_guard.py)."""
    from vtol_cosim.master.process_guard import exit_status_pinned

    code = main()
    exit_status_pinned(code)
    sys.exit(code)


if __name__ == "__main__":
    command()
