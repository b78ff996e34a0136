"""Run time of one flight on our master, on libcosim and on the physics floor, side by side (issue 9).

    python benchmarks/run_time.py                     # 300 s `simultaneous` at 10 ms, 5 repeats
    python benchmarks/run_time.py --repeat 9 --json run_time.json
    python benchmarks/run_time.py --quick --stop 30   # 1 repeat, a 30 s flight: a smoke run

Every measurement runs in a fresh Python process (nothing warm, no memory left from another),
`--repeat` times, and the tables give the median and the range: this 2-core machine is shared and
noisy. The FMUs and the archive are the user's, `ssp/<scenario>.ssp`, rebuilt first if stale.

Measured on the same archive and time grid, as wall time of the whole call (archive and FMU
unpacking, instantiation and initialisation included):
- ours: `run_scenario` writing `results.csv` (how `vtol-cosim run` records, before its .mat and
  plots), `run_scenario` without a folder (all outputs kept in memory, as a campaign worker does),
  and the bare `Execution` recording nothing (it then reads only the connected outputs); each
  also with `processes=2` (a worker process steps part of the FMUs: `--worker-components`, or the
  default share), its worker started before the archive is read, as `run_scenario` does;
- libcosim (libcosimpy) on the same archive, through `vtol_cosim.interop.run_with_libcosim`:
  recording every Real and Integer output (its time-series observer, read out in chunks) and
  recording nothing, each with the SSD's `numWorkerThreads="0"` and with libcosim's default pool
  (the step passed explicitly makes libcosim ignore the SSD's algorithm: hardware_concurrency - 1
  workers). libcosim records no Booleans: ours reads and records 3 more outputs per step;
- the floor (`floor.py`): the same cores in one Python loop, Jacobi-coupled, nothing else.

Then memory: peak RSS (ru_maxrss) and the run's tracemalloc peak at 100, 300 and 1000 s flights;
and where one step's time goes: an instrumented run of ours (a timer around every FMI call, per
component and call type; routing; recording; the rest of the loop) and an instrumented floor
(each core's own time). Timers cost about 0.1 us each; their measured cost is taken off.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections import defaultdict
from pathlib import Path

COMPONENTS = ("Trajectory", "PayloadRelease", "Controller", "Wind", "Plant")
KINDS = {
    "ours-csv": "ours, results.csv (run_scenario)",
    "ours-memory": "ours, all outputs in memory (run_scenario)",
    "ours-off": "ours, no recording (Execution)",
    "ours2-csv": "ours, 2 processes, results.csv (run_scenario)",
    "ours2-memory": "ours, 2 processes, all outputs in memory (run_scenario)",
    "ours2-off": "ours, 2 processes, no recording (Execution)",
    "libcosim-0-all": "libcosim numWorkerThreads=0, all outputs",
    "libcosim-0-off": "libcosim numWorkerThreads=0, no recording",
    "libcosim-pool-all": "libcosim default pool, all outputs",
    "libcosim-pool-off": "libcosim default pool, no recording",
    "floor": "floor: the cores in one Python loop",
}
MEMORY_KINDS = {
    "ours-stream": "ours, results.csv only (Execution)",
    "ours-off": KINDS["ours-off"],
    "ours-memory": KINDS["ours-memory"],
    "libcosim-0-off": KINDS["libcosim-0-off"],
    "floor": KINDS["floor"],
}
TARGET_REAL_TIME_FACTOR = 100.0
TARGET_FLOOR_RATIO = 1.5


# -- in the child process -------------------------------------------------------------------------
def _plan_and_grid(archive: Path, stop: float, step: float):
    from vtol_cosim.master.execution import TimeGrid
    from vtol_cosim.plan.resolve import make_plan
    from vtol_cosim.ssp.reader import open_system

    with open_system(archive) as system:
        return make_plan(system), TimeGrid(system.default_experiment.start_time, stop, step)


def _run(
    kind: str, archive: Path, stop: float, step: float, out_dir: Path, share: tuple[str, ...] | None = None
) -> tuple[int, float | None]:
    """One run of `kind`: its number of communication points, and for ours the seconds spent in
    `Execution.run` (the rest of `run_scenario` reads and checks the configuration)."""
    processes = 2 if kind.startswith("ours2-") else 1
    kind = kind.replace("ours2-", "ours-")
    if kind in ("ours-csv", "ours-memory"):
        from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario

        csv = kind == "ours-csv"
        spec = ScenarioSpec(
            archive,
            out_dir=out_dir if csv else None,
            stop_time=stop,
            step_size=step,
            outputs=Outputs(csv=csv, mat=False, summary=False, plots=False),
            processes=processes,
            worker_components=share,
        )
        report = run_scenario(spec).report
        return report.communication_points, report.wall_time
    if kind in ("ours-off", "ours-stream"):
        from vtol_cosim.master.execution import Execution, TimeGrid
        from vtol_cosim.master.registry import make_algorithm
        from vtol_cosim.outputs.recorders import CsvSink
        from vtol_cosim.plan.resolve import make_plan
        from vtol_cosim.ssp.reader import open_system

        algorithm = make_algorithm("jacobi", round(stop / step), processes, share)
        algorithm.start_early()  # before the archive is read, as run_scenario does
        with algorithm, open_system(archive) as system:
            grid = TimeGrid(system.default_experiment.start_time, stop, step)
            sinks = [CsvSink(out_dir / "results.csv")] if kind == "ours-stream" else []
            report = Execution(make_plan(system), grid, algorithm, sinks).run()
            return report.communication_points, report.wall_time
    if kind.startswith("libcosim-"):
        from vtol_cosim.interop import run_with_libcosim

        _, workers, recording = kind.split("-")
        frame = run_with_libcosim(
            archive, None if workers == "0" else step, stop, variables=None if recording == "all" else []
        )
        return len(frame), None
    raise ValueError(f"unknown kind {kind!r}")


def _import_everything() -> None:
    """Import what any run needs before the clock starts (imports are not what is measured)."""
    import floor  # noqa: F401
    import libcosimpy.CosimExecution  # noqa: F401
    import vtol_cosim.api
    import vtol_cosim.interop  # noqa: F401


def measure(
    kind: str, archive: Path, stop: float, step: float, trace: bool, share: tuple[str, ...] | None = None
) -> dict:
    """Wall and CPU time [s] of one run of `kind`, its peak RSS and (with `trace`) tracemalloc peak.

    Timed: reading the archive, unpacking and instantiating the FMUs, the run, freeing them. For the
    floor only `floor.fly` (making the cores and flying): it takes its parameters from the plan."""
    _import_everything()
    with tempfile.TemporaryDirectory(prefix="vtol_bench_") as tmp:
        if kind == "floor":
            import floor

            plan, grid = _plan_and_grid(archive, stop, step)
            params, points = floor.core_parameters(plan), floor.communication_points(plan, grid)
        if trace:
            tracemalloc.start()
        cpu, started = time.process_time(), time.perf_counter()
        if kind == "floor":
            floor.fly(params, grid.start, points)
            points, execution = len(points) + 1, None
        else:
            points, execution = _run(kind, archive, stop, step, Path(tmp), share)
        wall, cpu = time.perf_counter() - started, time.process_time() - cpu
        traced = tracemalloc.get_traced_memory()[1] if trace else None
    return {
        "kind": kind,
        "stop": stop,
        "wall": wall,
        "cpu": cpu,
        "points": points,
        "execution": execution,
        "rss_peak_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
        "traced_peak": traced,
    }


def _timer_cost(samples: int = 200_000) -> float:
    """Cost [s] of one timed region: two perf_counter calls and the accumulation into a dict."""
    clock, spent = time.perf_counter, defaultdict(float)
    started = clock()
    for _ in range(samples):
        t0 = clock()
        spent["region"] += clock() - t0
    return (clock() - started) / samples


def profile_master(archive: Path, stop: float, step: float) -> dict:
    """Per step [us]: each FMI call by component and type, routing, recording, the rest of the loop;
    with the in-memory result and results.csv that `vtol-cosim run` records."""
    from vtol_cosim.errors import StepFailure
    from vtol_cosim.master.algorithms import Jacobi
    from vtol_cosim.master.execution import Execution
    from vtol_cosim.outputs.recorders import CsvSink, MemorySink

    clock = time.perf_counter
    spent: dict[str, float] = defaultdict(float)

    class TimedJacobi(Jacobi):
        def start(self, run) -> None:
            super().start(run)
            self._timed = [(s.name, s, s.set_calls, s.step_call, s.get_calls) for s in run.slaves]

        def step(self, t: float, h: float) -> None:
            t0 = clock()
            self._router.route_all()
            spent["routing"] += clock() - t0
            for name, slave, sets, _, _ in self._timed:
                for function, call, _ in sets:
                    t0 = clock()
                    status = function()
                    spent[f"{name} set"] += clock() - t0
                    if status > 1:
                        slave.check(status, call, t)
            for name, slave, _, do_step, _ in self._timed:
                t0 = clock()
                status = do_step(t, h, 1)
                spent[f"{name} doStep"] += clock() - t0
                if status > 1:
                    slave.check(status, "fmi2DoStep", t, StepFailure)
            for name, slave, _, _, gets in self._timed:
                for function, call, _ in gets:
                    t0 = clock()
                    status = function()
                    spent[f"{name} get"] += clock() - t0
                    if status > 1:
                        slave.check(status, call, t + h)

    class TimedExecution(Execution):
        loop_time = 0.0

        def _loop(self, algorithm, until: float = float("inf")) -> None:
            started = clock()
            super()._loop(algorithm, until)
            self.loop_time = clock() - started

    from vtol_cosim.master.execution import TimeGrid
    from vtol_cosim.plan.resolve import make_plan
    from vtol_cosim.ssp.reader import open_system

    with open_system(archive) as system, tempfile.TemporaryDirectory(prefix="vtol_bench_") as tmp:
        grid = TimeGrid(system.default_experiment.start_time, stop, step)
        execution = TimedExecution(
            make_plan(system), grid, TimedJacobi(), [MemorySink(), CsvSink(Path(tmp) / "results.csv")]
        )
        report = execution.run()
    steps = report.communication_points - 1
    timer = _timer_cost()
    regions = {name: (total - timer * steps) / steps * 1e6 for name, total in spent.items()}
    counted = sum(spent.values()) + report.recording
    return {
        "steps": steps,
        "per_step": regions,
        "recording": report.recording / steps * 1e6,
        "rest_of_loop": (execution.loop_time - counted) / steps * 1e6,
        "timer_us": timer * 1e6,
        "setup": report.wall_time - execution.loop_time,
        "loop": execution.loop_time,
    }


def profile_floor(archive: Path, stop: float, step: float) -> dict:
    """Per step [us]: each core's own call in the floor loop (a timer around each, its cost taken off)."""
    import floor
    from vtol_physics.airframe import Airframe
    from vtol_physics.controller import Controller
    from vtol_physics.dryden import DrydenTurbulence
    from vtol_physics.stores import Stores
    from vtol_physics.trajectory import Trajectory

    clock = time.perf_counter
    spent: dict[str, float] = defaultdict(float)

    def timed(cls, method: str, component: str) -> None:
        original = getattr(cls, method)

        def call(*args, **kwargs):
            t0 = clock()
            result = original(*args, **kwargs)
            spent[component] += clock() - t0
            return result

        setattr(cls, method, call)

    for cls, method, component in (
        (Trajectory, "at", "Trajectory"),
        (Stores, "at", "PayloadRelease"),
        (Controller, "update", "Controller"),
        (DrydenTurbulence, "advance_to", "Wind"),
        (Airframe, "step", "Plant"),
    ):
        timed(cls, method, component)
    plan, grid = _plan_and_grid(archive, stop, step)
    points = floor.communication_points(plan, grid)
    wall = floor.fly(floor.core_parameters(plan), grid.start, points)
    steps, timer = len(points), _timer_cost()
    return {
        "steps": steps,
        "wall": wall,
        "per_step": {c: (v - timer * steps) / steps * 1e6 for c, v in spent.items()},
    }


def child(request: dict) -> dict:
    archive, stop, step = Path(request["archive"]), request["stop"], request["step"]
    if request["what"] == "measure":
        share = request.get("share")
        return measure(
            request["kind"], archive, stop, step, request["trace"], tuple(share) if share else None
        )
    if request["what"] == "profile-master":
        return profile_master(archive, stop, step)
    return profile_floor(archive, stop, step)


# -- in the parent: fresh processes, tables -------------------------------------------------------
def in_fresh_process(request: dict) -> dict:
    done = subprocess.run(
        [sys.executable, __file__, "--child", json.dumps(request)],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"{request}: exit {done.returncode}\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _median(values: list[float]) -> float:
    return statistics.median(values)


def _spread(values: list[float], digits: int = 2) -> str:
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{_median(values):.{digits}f} [{min(values):.{digits}f}-{max(values):.{digits}f}]"


def timing_table(runs: dict[str, list[dict]], stop: float) -> list[str]:
    floor_wall = _median([r["wall"] for r in runs["floor"]])
    header = (
        f"| run ({len(next(iter(runs.values())))} runs each, median [min-max]) | wall [s] | real-time factor "
        "| CPU [s] | / floor | of which Execution.run [s] | peak RSS [MB] |"
    )
    lines = [header, "|---|---|---|---|---|---|---|"]
    for kind, label in KINDS.items():
        walls = [r["wall"] for r in runs[kind]]
        executions = [r["execution"] for r in runs[kind] if r["execution"] is not None]
        lines.append(
            f"| {label} | {_spread(walls)} | {stop / _median(walls):.0f} | "
            f"{_spread([r['cpu'] for r in runs[kind]])} | {_median(walls) / floor_wall:.2f} | "
            f"{_spread(executions) if executions else '-'} | "
            f"{_median([r['rss_peak_kb'] for r in runs[kind]]) / 1024:.0f} |"
        )
    return lines


def target_lines(runs: dict[str, list[dict]], stop: float) -> list[str]:
    wall = {kind: _median([r["wall"] for r in results]) for kind, results in runs.items()}
    best_all = min(wall["libcosim-0-all"], wall["libcosim-pool-all"])
    best_off = min(wall["libcosim-0-off"], wall["libcosim-pool-off"])
    checks = [
        (
            f"real-time factor >= {TARGET_REAL_TIME_FACTOR:.0f} with results.csv",
            stop / wall["ours-csv"],
            stop / wall["ours-csv"] >= TARGET_REAL_TIME_FACTOR,
        ),
        (
            f"real-time factor >= {TARGET_REAL_TIME_FACTOR:.0f} without recording",
            stop / wall["ours-off"],
            stop / wall["ours-off"] >= TARGET_REAL_TIME_FACTOR,
        ),
        (
            "ours (results.csv) / libcosim at its best (all outputs)",
            wall["ours-csv"] / best_all,
            wall["ours-csv"] <= best_all,
        ),
        (
            "ours (in memory) / libcosim at its best (all outputs)",
            wall["ours-memory"] / best_all,
            wall["ours-memory"] <= best_all,
        ),
        (
            "ours / libcosim at its best, neither recording",
            wall["ours-off"] / best_off,
            wall["ours-off"] <= best_off,
        ),
        (
            f"ours without recording / floor <= {TARGET_FLOOR_RATIO}",
            wall["ours-off"] / wall["floor"],
            wall["ours-off"] <= TARGET_FLOOR_RATIO * wall["floor"],
        ),
        (
            "ours with results.csv / floor",
            wall["ours-csv"] / wall["floor"],
            wall["ours-csv"] <= TARGET_FLOOR_RATIO * wall["floor"],
        ),
        (
            "ours, 2 processes (results.csv) / libcosim at its best (all outputs)",
            wall["ours2-csv"] / best_all,
            wall["ours2-csv"] <= best_all,
        ),
        (
            "ours, 2 processes (in memory) / libcosim at its best (all outputs)",
            wall["ours2-memory"] / best_all,
            wall["ours2-memory"] <= best_all,
        ),
        (
            "ours, 2 processes / libcosim at its best, neither recording",
            wall["ours2-off"] / best_off,
            wall["ours2-off"] <= best_off,
        ),
        (
            f"ours, 2 processes, without recording / floor <= {TARGET_FLOOR_RATIO}",
            wall["ours2-off"] / wall["floor"],
            wall["ours2-off"] <= TARGET_FLOOR_RATIO * wall["floor"],
        ),
        (
            "ours, 2 processes, with results.csv / floor",
            wall["ours2-csv"] / wall["floor"],
            wall["ours2-csv"] <= TARGET_FLOOR_RATIO * wall["floor"],
        ),
    ]
    return ["| target | measured | met |", "|---|---|---|"] + [
        f"| {name} | {value:.2f} | {'yes' if ok else 'no'} |" for name, value, ok in checks
    ]


def memory_table(memory: dict[str, dict[float, dict]], stops: list[float]) -> list[str]:
    head = " | ".join(f"{s:.0f} s: RSS / traced [MB]" for s in stops)
    lines = [f"| run | {head} |", "|---|" + "---|" * len(stops)]
    for kind, label in MEMORY_KINDS.items():
        cells = [
            f"{memory[kind][s]['rss_peak_kb'] / 1024:.0f} / {memory[kind][s]['traced_peak'] / 2**20:.1f}"
            for s in stops
        ]
        lines.append(f"| {label} | {' | '.join(cells)} |")
    return lines


def breakdown_table(master: dict, cores: dict) -> list[str]:
    per_step = master["per_step"]
    lines = [
        "| per step [us] | set | doStep | get | FMI calls | of which the core | FMI plumbing |",
        "|---|---|---|---|---|---|---|",
    ]
    totals = defaultdict(float)
    for component in COMPONENTS:
        cells = {k: per_step.get(f"{component} {k}", 0.0) for k in ("set", "doStep", "get")}
        fmi = sum(cells.values())
        core = cores["per_step"][component]
        for key, value in (*cells.items(), ("fmi", fmi), ("core", core)):
            totals[key] += value
        lines.append(
            f"| {component} | {cells['set']:.1f} | {cells['doStep']:.1f} | {cells['get']:.1f} | {fmi:.1f} "
            f"| {core:.1f} | {fmi - core:.1f} |"
        )
    lines.append(
        f"| all five | {totals['set']:.1f} | {totals['doStep']:.1f} | {totals['get']:.1f} | "
        f"{totals['fmi']:.1f} | {totals['core']:.1f} | {totals['fmi'] - totals['core']:.1f} |"
    )
    lines += [
        "",
        "| per step [us] | ours (instrumented, results.csv) | floor (instrumented) |",
        "|---|---|---|",
        f"| cores (model code) | {totals['core']:.1f} | {sum(cores['per_step'].values()):.1f} |",
        f"| FMI plumbing (calls minus cores) | {totals['fmi'] - totals['core']:.1f} | - |",
        f"| routing | {per_step['routing']:.1f} | - |",
        f"| recording (in memory and results.csv) | {master['recording']:.1f} | - |",
        (
            f"| rest of the loop (time grid, checks, timers' residue) | {master['rest_of_loop']:.1f} | "
            f"{cores['wall'] / cores['steps'] * 1e6 - sum(cores['per_step'].values()):.1f} |"
        ),
        f"| whole step | {master['loop'] / master['steps'] * 1e6:.1f} "
        f"| {cores['wall'] / cores['steps'] * 1e6:.1f} |",
        "",
        (
            f"Setup of ours (unpack, instantiate, initialise, free): {master['setup']:.2f} s; "
            f"timer cost taken off: {master['timer_us']:.2f} us per region."
        ),
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="simultaneous")
    parser.add_argument("--archive", type=Path, help="an .ssp to use instead of ssp/<scenario>.ssp")
    parser.add_argument("--stop", type=float, default=300.0)
    parser.add_argument("--step", type=float, default=0.01)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--memory-stops", type=float, nargs="*", default=[100.0, 300.0, 1000.0])
    parser.add_argument(
        "--quick", action="store_true", help="1 repeat, memory at a third of the flight and all of it"
    )
    parser.add_argument("--json", type=Path, help="write every measurement here")
    parser.add_argument(
        "--worker-components",
        metavar="A,B",
        help="the worker's share in the 2-process runs (default: partition.worker_share's)",
    )
    parser.add_argument("--child", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(child(json.loads(args.child))))
        return 0
    if args.quick:
        args.repeat, args.memory_stops = 1, [round(args.stop / 3 / args.step) * args.step, args.stop]
    from vtol_cosim.build.fmus import ensure_scenario

    archive = str(args.archive.resolve() if args.archive else ensure_scenario(args.scenario))
    share = args.worker_components.split(",") if args.worker_components else None
    base = {"archive": archive, "step": args.step, "share": share}
    print(f"{args.scenario}: {args.stop:g} s at {args.step:g} s, {archive}", file=sys.stderr)
    runs = {kind: [] for kind in KINDS}
    for _ in range(args.repeat):  # interleaved, so that a noisy minute spreads over all kinds
        for kind in KINDS:
            runs[kind].append(
                in_fresh_process({**base, "what": "measure", "kind": kind, "stop": args.stop, "trace": False})
            )
            print(f"  {kind}: {runs[kind][-1]['wall']:.2f} s", file=sys.stderr)
    memory = {
        kind: {
            stop: in_fresh_process({**base, "what": "measure", "kind": kind, "stop": stop, "trace": True})
            for stop in args.memory_stops
        }
        for kind in MEMORY_KINDS
    }
    master = in_fresh_process({**base, "what": "profile-master", "stop": args.stop})
    cores = in_fresh_process({**base, "what": "profile-floor", "stop": args.stop})
    print(
        f"\n## Run time: {args.scenario}, {args.stop:g} s at {args.step:g} s "
        f"({runs['ours-off'][0]['points'] - 1} steps)\n"
    )
    print("\n".join(timing_table(runs, args.stop)))
    print("\n## Targets\n")
    print("\n".join(target_lines(runs, args.stop)))
    print("\n## Peak memory against flight length\n")
    print("\n".join(memory_table(memory, args.memory_stops)))
    print("\n## Where one step's time goes\n")
    print("\n".join(breakdown_table(master, cores)))
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "runs": runs,
                    "memory": {k: {str(s): m for s, m in v.items()} for k, v in memory.items()},
                    "profile_master": master,
                    "profile_floor": cores,
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
