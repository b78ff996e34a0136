"""Wall time of the commands as a user types them, beside libcosim's whole process (issue 17).

    python benchmarks/command_time.py                 # 5 repeats of every command (~3 min idle)
    python benchmarks/command_time.py --repeat 9 --json command_time.json
    python benchmarks/command_time.py --repeat 1 --stop 2 --flights 2 --campaign-stop 2   # smoke run
    python benchmarks/command_time.py --baseline /tmp/old   # also an exported older commit, side by side

Every command runs in a fresh process, with every default output into a fresh folder, the
repeats interleaved (command 1, 2, ..., then again) so that the machine's load moves all of them
alike; the table gives the median and the range. Timed is the whole process, from exec to exit:
the interpreter's start, imports, checks, the flight, results.csv, results.mat, summary.json and
the plots. One untimed `run --stop 1` first builds whatever is stale and the per-installation
caches (the compiled XSD schemas), as a user's first command does. Beside the wall time, the CPU
time of the command and every process it started (plot, CSV writer, worker): on a busy machine the
wall time follows it, and it shows what a change saved where the wall time cannot.

libcosim (libcosimpy) runs in a process of its own at its best on the same archive: `python -c`
loading the .ssp with the SSD's own algorithm (numWorkerThreads="0", no explicit step size: an
explicit one makes libcosim use its thread pool, 4-5 times slower with our FMUs) and stepping it
to the stop time, recording nothing and writing nothing.

The processes get this environment as a user's shell has it: PYTHONDONTWRITEBYTECODE, if set
(some sandboxes and CI do), is left out, so that Python keeps the bytecode of our modules as it
does after a pip install; the untimed first run writes it.

`--baseline DIR` times the same commands also with the code of another checkout or `git archive`
export (its orchestrator/ and sources/ first on PYTHONPATH, its own fmus/ and ssp/, which must be
built and fresh), interleaved with the rest: what a change bought, measured under the same load.
Run that way, through `python -m` with sources/ on the path, the same code took less CPU than
through the installed script (a 300 s run 9.0 s against 10.1 s on the busy project machine), so
`--same-way` runs this checkout's commands that way too when comparing.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_STOP = 300.0
LIBCOSIM = """
import sys
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
log_output_level(CosimLogLevel.WARNING)
execution = CosimExecution.from_ssp_file(sys.argv[1])
start = execution.status().current_time
assert execution.step(1), "libcosim failed"
step = execution.status().current_time - start
assert execution.step(round(float(sys.argv[2]) * 1e9) // step - 1), "libcosim failed"
"""


@dataclass(frozen=True)
class Command:
    key: str
    label: str
    argv: tuple[str, ...]
    target: float | None = None  # s, whole process
    beside: str | None = None  # the libcosim command it is compared with
    env: dict[str, str] | None = None


def user_environment(**extra: str) -> dict[str, str]:
    """This environment as a user's shell has it: without PYTHONDONTWRITEBYTECODE, which some
    sandboxes and CI set (and which would make every process compile our modules from source
    again, 0.1-0.2 s; a pip install writes their bytecode once), plus `extra`."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"} | extra


def vtol_cosim() -> list[str]:
    """The installed console script next to this interpreter (what a user runs), else the module."""
    script = Path(sys.executable).with_name("vtol-cosim")
    return [str(script)] if script.exists() else [sys.executable, "-m", "vtol_cosim.cli"]


def baseline(command: Command, checkout: Path) -> Command:
    """`command` run by the code of `checkout` (a vtol-cosim command; None for libcosim's)."""
    cli = vtol_cosim()
    path = os.pathsep.join(str(checkout / d) for d in ("orchestrator", "sources"))
    argv = (
        sys.executable,
        "-m",
        "vtol_cosim.cli",
        *(a.replace(str(ROOT), str(checkout)) for a in command.argv[len(cli) :]),
    )
    return Command(
        f"before-{command.key}",
        f"{command.label}, before ({checkout.name})",
        argv,
        None,
        command.key,
        user_environment(PYTHONPATH=path),
    )


def commands(stop: float, flights: int, campaign_stop: float) -> list[Command]:
    cli, archive = vtol_cosim(), ROOT / "ssp" / "simultaneous.ssp"
    stop_option = () if stop == DEFAULT_STOP else ("--stop", f"{stop:g}")  # as typed: the SSD's 300 s
    libcosim = [sys.executable, "-c", LIBCOSIM, str(archive)]
    return [
        Command(
            "run",
            f"vtol-cosim run simultaneous --out D ({stop:g} s flight)",
            (*cli, "run", "simultaneous", *stop_option, "--out", "{out}"),
            3.0,
            "libcosim",
        ),
        Command("libcosim", f"libcosim, python -c, {stop:g} s flight", (*libcosim, f"{stop:g}")),
        Command(
            "run1",
            "vtol-cosim run simultaneous --stop 1 --out D",
            (*cli, "run", "simultaneous", "--stop", "1", "--out", "{out}"),
            1.0,
            "libcosim1",
        ),
        Command("libcosim1", "libcosim, python -c, 1 s flight", (*libcosim, "1")),
        Command(
            "paper",
            f"vtol-cosim paper --out D ({stop:g} s flights)",
            (*cli, "paper", *stop_option, "--out", "{out}"),
            6.0,
        ),
        Command(
            "validate",
            "vtol-cosim validate ssp/staggered.ssp",
            (*cli, "validate", str(ROOT / "ssp" / "staggered.ssp")),
            0.5,
        ),
        Command("help", "vtol-cosim --help", (*cli, "--help"), 0.3),
        Command(
            "campaign",
            f"vtol-cosim campaign simultaneous --runs {flights} --stop {campaign_stop:g}",
            (
                *cli,
                "campaign",
                "simultaneous",
                "--runs",
                str(flights),
                "--stop",
                f"{campaign_stop:g}",
                "--out",
                "{out}",
            ),
        ),
    ]


def children_cpu() -> float:
    """CPU seconds (user and system) of every ended and waited-for child so far, theirs included."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def time_once(command: Command, scratch: Path) -> tuple[float, float]:
    """Wall time and CPU time [s] of one fresh process of `command` and the processes it started
    (plot, CSV writer, worker), its outputs into a new folder (removed after)."""
    out = Path(tempfile.mkdtemp(prefix=f"{command.key}_", dir=scratch))
    argv = [a.replace("{out}", str(out / "o")) for a in command.argv]
    cpu = children_cpu()
    started = time.perf_counter()
    done = subprocess.run(
        argv,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        check=False,
        env=command.env or user_environment(),
    )
    wall, cpu = time.perf_counter() - started, children_cpu() - cpu
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)}: exit {done.returncode}: {done.stderr.strip()[-2000:]}")
    shutil.rmtree(out)
    return wall, cpu


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} [{min(values):.2f}-{max(values):.2f}]"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--stop", type=float, default=DEFAULT_STOP, help="the long flight's stop time [s]")
    parser.add_argument("--flights", type=int, default=20, help="flights of the campaign")
    parser.add_argument("--campaign-stop", type=float, default=30.0, help="the campaign's stop time [s]")
    parser.add_argument("--only", nargs="*", help="keys of the commands to time (default: all)")
    parser.add_argument("--json", type=Path, help="write every measurement here")
    parser.add_argument("--baseline", type=Path, metavar="DIR", help="also time the code of this checkout")
    parser.add_argument(
        "--baseline-only", nargs="*", metavar="KEY", help="with --baseline: only these commands"
    )
    parser.add_argument(
        "--same-way",
        action="store_true",
        help="with --baseline: run this checkout's commands as the baseline's are run (python -m, its "
        "orchestrator/ and sources/ on PYTHONPATH) instead of through the installed script, so that the "
        "two differ only in their code",
    )
    args = parser.parse_args()

    chosen = [
        c
        for c in commands(args.stop, args.flights, args.campaign_stop)
        if not args.only or c.key in args.only
    ]
    if args.baseline:
        twins = {
            c.key
            for c in chosen
            if not c.key.startswith("libcosim") and (not args.baseline_only or c.key in args.baseline_only)
        }

        def now(c: Command) -> Command:
            if not args.same_way:
                return c
            return replace(baseline(c, ROOT), key=c.key, label=c.label, target=c.target, beside=c.beside)

        chosen = [
            d
            for c in chosen
            for d in ([now(c), baseline(c, args.baseline.resolve())] if c.key in twins else [c])
        ]
    load_before = os.getloadavg()
    times: dict[str, list[float]] = {c.key: [] for c in chosen}
    cpus: dict[str, list[float]] = {c.key: [] for c in chosen}
    with tempfile.TemporaryDirectory(prefix="vtol_command_time_") as scratch:
        warm = Command("warm", "", (*vtol_cosim(), "run", "simultaneous", "--stop", "1", "--out", "{out}"))
        time_once(warm, Path(scratch))
        for _ in range(args.repeat):
            for command in chosen:
                wall, cpu = time_once(command, Path(scratch))
                times[command.key].append(wall)
                cpus[command.key].append(cpu)
    load_after = os.getloadavg()

    def loads(values: tuple[float, ...]) -> str:
        return "/".join(f"{x:.1f}" for x in values)

    print(
        f"{os.cpu_count()} CPUs; load average (1/5/15 min) before {loads(load_before)}, after "
        f"{loads(load_after)}; {args.repeat} fresh processes each, interleaved"
    )
    print()
    print(
        "| command | wall [s], median [min-max] | target [s] | / libcosim's process (before: / now) "
        "| CPU [s], all its processes |"
    )
    print("|---|---|---|---|---|")
    medians = {key: statistics.median(values) for key, values in times.items()}
    for command in chosen:
        target = "-" if command.target is None else f"<= {command.target:g}"
        ratio = f"{medians[command.key] / medians[command.beside]:.2f}" if command.beside in medians else "-"
        print(
            f"| {command.label} | {spread(times[command.key])} | {target} | {ratio} | "
            f"{spread(cpus[command.key])} |"
        )
    if "campaign" in medians:
        print(f"\ncampaign: {args.flights / medians['campaign']:.2f} flights/s of {args.campaign_stop:g} s")
    if args.json:
        args.json.write_text(
            json.dumps(
                {"load_before": load_before, "load_after": load_after, "times": times, "cpu": cpus}, indent=2
            )
            + "\n"
        )


if __name__ == "__main__":
    main()
