"""Coupling error of each master algorithm against the monolithic reference, with wall time.

For each study case (both stores at 200 s, or right at 100 s and left at 200 s; calm air, or with
`--wind` the study's light turbulence) the reference is solved once (vtol_cosim.study.monolithic),
then the co-simulation is flown with each algorithm at each step, and the errors against the
reference (vtol_cosim.study.coupling_error) are printed as a Markdown table beside the run's wall
time. In wind the reference flies the gusts that Jacobi at 1 ms recorded (the Wind FMU's gusts do
not depend on the step). `--figure PATH` also draws error against step and against wall time
(docs/coupling-error.md shows it).

    python benchmarks/coupling_error.py                      # the full study (about half an hour)
    python benchmarks/coupling_error.py --stop 20 --steps 0.01,0.05 --algorithms jacobi
    python benchmarks/coupling_error.py --wind --cases staggered --algorithms jacobi
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace
from pathlib import Path

from vtol_cosim.api import ScenarioSpec, run_scenario
from vtol_cosim.master.coupling_settings import CouplingSettings
from vtol_cosim.plan.checks import Override
from vtol_cosim.study.coupling_error import STUDY_CASES, STUDY_W20, CouplingError, StudyCase, coupling_error
from vtol_cosim.study.monolithic import MonolithicSettings

STEPS = (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1)
ALGORITHMS = ("jacobi", "gauss-seidel")


def cosimulate(
    case: StudyCase,
    step: float,
    algorithm: str,
    coupling: CouplingSettings | None = None,
    plant_substep: float | None = None,
):
    """The case's flight; `plant_substep`: the Plant's longest RK4 sub-step (default its own 10 ms)."""
    overrides = case.cosimulation_overrides()
    if plant_substep is not None:
        overrides += (Override("Plant", "max_substep", plant_substep),)
    spec = ScenarioSpec(
        "calm",
        stop_time=case.stop_time,
        step_size=step,
        algorithm=algorithm,
        overrides=overrides,
        processes=1,
        keep_result=True,
        coupling=coupling or CouplingSettings(),
    )
    return run_scenario(spec)


CARRIER_STEP = 0.001  # s, Jacobi's step for the flight whose recorded wind the reference flies


def reference_of(case: StudyCase, settings: MonolithicSettings | None = None):
    """The case's reference; in wind, flown in the gusts of the case's Jacobi flight at 1 ms."""
    carrier = cosimulate(case, CARRIER_STEP, "jacobi").result if case.W20 else None
    return case.reference(carrier, settings)


def study(
    cases: list[StudyCase],
    steps: list[float],
    algorithms: list[str],
    settings: MonolithicSettings | None = None,
) -> list[tuple[str, str, float, float, CouplingError]]:
    rows = []
    for case in cases:
        started = time.perf_counter()
        reference = reference_of(case, settings)
        print(
            f"reference {case.name}: {time.perf_counter() - started:.1f} s, "
            f"{reference.evaluations} right-hand-side evaluations",
            flush=True,
        )
        for algorithm in algorithms:
            for step in steps:
                run = cosimulate(case, step, algorithm)
                rows.append(
                    (
                        case.name,
                        algorithm,
                        step,
                        run.report.wall_time,
                        coupling_error(case, run.result, reference),
                    )
                )
    return rows


def print_table(rows) -> None:
    print(
        "| case | algorithm | step [ms] | wall [s] | altitude [m] | position [m] | attitude [rad] "
        "| excursion [m] |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, algorithm, step, wall, error in rows:
        print(
            f"| {name} | {algorithm} | {step * 1e3:g} | {wall:.2f} | {error.altitude:.3g} | "
            f"{error.position:.3g} | {error.attitude:.3g} | {error.excursion:.3g} |"
        )


def curve(label: str) -> str:
    """The curve a row belongs to: its label less a parenthesised detail ('adaptive (tol 1e-3)')."""
    return label.split(" (")[0]


def draw(rows, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (by_step, by_wall) = plt.subplots(1, 2, figsize=(10, 4), layout="constrained")
    for name in dict.fromkeys(r[0] for r in rows):
        for algorithm in dict.fromkeys(curve(r[1]) for r in rows):
            mine = [r for r in rows if r[0] == name and curve(r[1]) == algorithm]
            label = f"{algorithm}, {name}"
            by_step.loglog([r[2] * 1e3 for r in mine], [r[4].altitude for r in mine], "o-", label=label)
            by_wall.loglog([r[3] for r in mine], [r[4].altitude for r in mine], "o-", label=label)
    by_step.set(
        xlabel="communication step [ms]",
        ylabel="max altitude error [m]",
        title="coupling error against the monolithic reference",
    )
    by_wall.set(
        xlabel="wall time of the 300 s flight [s]",
        ylabel="max altitude error [m]",
        title="error against cost",
    )
    for axes in (by_step, by_wall):
        axes.grid(True, which="both", alpha=0.3)
    by_step.legend(fontsize=8)
    fig.savefig(path, dpi=100)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=300.0, help="flight length [s] (default 300)")
    parser.add_argument("--steps", default=",".join(f"{s:g}" for s in STEPS), help="communication steps [s]")
    parser.add_argument("--algorithms", default=",".join(ALGORITHMS))
    parser.add_argument("--cases", default=",".join(c.name for c in STUDY_CASES))
    parser.add_argument("--figure", type=Path, help="write the error curves here (PNG)")
    parser.add_argument("--wind", action="store_true", help=f"fly in turbulence (W20 = {STUDY_W20} m/s)")
    parser.add_argument("--rtol", type=float, help="the reference's rtol = atol (default 1e-10)")
    args = parser.parse_args()
    w20 = STUDY_W20 if args.wind else 0.0
    cases = [replace(c, stop_time=args.stop, W20=w20) for c in STUDY_CASES if c.name in args.cases.split(",")]
    settings = MonolithicSettings(rtol=args.rtol, atol=args.rtol) if args.rtol else None
    rows = study(cases, [float(s) for s in args.steps.split(",")], args.algorithms.split(","), settings)
    print_table(rows)
    if args.figure:
        draw(rows, args.figure)


if __name__ == "__main__":
    main()
