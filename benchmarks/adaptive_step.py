"""Input extrapolation and the adaptive step against today's 10 ms Jacobi, side by side in one run.

The 300 s calm flight with both stores at 200 s (the coupling-error study's "simultaneous" case) is
flown with zero-order-hold Jacobi at 10 ms (the baseline), with extrapolated Jacobi (order 1 and 2,
lead 0.75 steps, docs/adaptive-step.md) at longer steps, and with the adaptive algorithm; each
flight's errors against the monolithic reference and its wall time are printed, then the cheapest
flight at least as accurate in altitude as the baseline, with its share of the baseline's wall time.
An adaptive row's step is its mean step. `--repeat N` flies every flight N times, round after round,
and keeps its least wall time (the machine's load moves single runs by a factor of 2).

    python benchmarks/adaptive_step.py --reference-cache /tmp/reference.pkl   # reference kept
    python benchmarks/adaptive_step.py --stop 20 --steps 0.02                 # a quick look

`--wind` measures instead what issue 26 asks of the adaptive step: the staggered flight in the
study's turbulence (W20 = 7.72 m/s, the Wind FMU's default seed), flown by 10 ms Jacobi (the
baseline) and by the adaptive algorithm at its default settings (and at `--tolerances`), each
against Jacobi at `--reference-step` (1 ms) in the same wind (the gusts do not depend on the
step): communication points, steps tried (rolled-back ones included), each release's excursion
error, the largest altitude error, and whether the adaptive run took at most a third of the
baseline's steps at no worse excursion error.

    python benchmarks/adaptive_step.py --wind                          # 300 s, about 2 minutes
"""

from __future__ import annotations

import argparse
import math
import pickle
import re
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from coupling_error import cosimulate, draw, print_table
from vtol_cosim.master.coupling_settings import CouplingSettings, StepControl
from vtol_cosim.master.extrapolation import ExtrapolationSettings
from vtol_cosim.study.coupling_error import STUDY_CASES, STUDY_W20, coupling_error

BASELINE = ("jacobi", 0.01, CouplingSettings())
LEAD = 0.75  # steps: half of the loop's 1.5-step delay on each of its two connections' sides


@dataclass(frozen=True)
class Flight:
    label: str
    algorithm: str
    step: float
    settings: CouplingSettings
    plant_substep: float | None = None  # the Plant's longest RK4 sub-step; None: its own (10 ms)


def variants(
    jacobi_steps: list[float], steps: list[float], tolerances: list[float], orders: list[int]
) -> list[Flight]:
    """Every flight, the baseline first. Each extrapolated step is flown twice: with the Plant's own
    10 ms RK4 sub-steps (five inside a 50 ms step) and with one sub-step a communication step, as
    the 10 ms baseline takes (its integration error stays far below the coupling error: the same
    errors to four digits, docs/coupling-error.md)."""
    rows = [Flight("jacobi", *BASELINE)]
    others = [step for step in jacobi_steps if step != BASELINE[1]]
    rows += [Flight("jacobi", "jacobi", step, CouplingSettings()) for step in others]
    for order in orders:
        settings = CouplingSettings(ExtrapolationSettings(order=order, lead=LEAD))
        rows += [Flight(f"jacobi, order {order}", "jacobi", step, settings) for step in steps]
        rows += [
            Flight(f"jacobi, order {order}, one Plant sub-step", "jacobi", step, settings, step)
            for step in steps
            if step > BASELINE[1]
        ]
    for tolerance in tolerances:
        settings = CouplingSettings(
            ExtrapolationSettings(order=1, lead=LEAD), StepControl(tolerance, max_step=0.05, min_step=0.001)
        )
        rows.append(Flight(f"adaptive, order 1 (tol {tolerance:g})", "adaptive", 0.01, settings))
    return rows


def reference(case, cache: Path | None):
    if cache is not None and cache.is_file():
        with cache.open("rb") as file:
            return pickle.load(file)  # noqa: S301 - our own file, written below
    started = time.perf_counter()
    flight = case.reference()
    print(f"reference {case.name}: {time.perf_counter() - started:.1f} s", flush=True)
    if cache is not None:
        with cache.open("wb") as file:
            pickle.dump(flight, file)
    return flight


def staggered_in_wind(step: float, algorithm: str, stop: float, coupling: CouplingSettings):
    case = replace(STUDY_CASES[1], stop_time=stop, W20=STUDY_W20)
    return cosimulate(case, step, algorithm, coupling)


def wind_measurement(stop: float, reference_step: float, tolerances: list[float]) -> None:
    """The adaptive step against 10 ms Jacobi in wind, both against fine Jacobi (see the module)."""
    reference = staggered_in_wind(reference_step, "jacobi", stop, CouplingSettings())
    grid = np.round(reference.result.time / reference_step).astype(int)
    flights = [("jacobi", 0.01, CouplingSettings())]
    flights += [("adaptive", 0.01, CouplingSettings())]  # its defaults
    flights += [
        ("adaptive", 0.01, CouplingSettings(step_control=StepControl(tolerance=t))) for t in tolerances
    ]
    print(f"reference: jacobi at {reference_step * 1e3:g} ms, {reference.report.communication_points} points")
    print(
        "| algorithm | tolerance | points | steps tried | excursion errors [mm] | altitude error [mm] "
        "| wall [s] |"
    )
    print("|---|---|---|---|---|---|---|")
    measured = []
    for algorithm, step, coupling in flights:
        run = staggered_in_wind(step, algorithm, stop, coupling)
        points = run.report.communication_points
        rejected = re.search(r"(\d+) rejected", run.report.note)
        tried = points - 1 + (int(rejected.group(1)) if rejected else 0)
        excursion = [
            1e3 * abs(a.excursion - b.excursion)
            for a, b in zip(run.summary.releases, reference.summary.releases)
        ]
        index = np.searchsorted(grid, np.round(run.result.time / reference_step).astype(int))
        altitude = 1e3 * float(np.max(np.abs(run.result["Plant.z"] - reference.result["Plant.z"][index])))
        tolerance = coupling.step_control.tolerance if algorithm == "adaptive" else None
        label = "default" if algorithm == "adaptive" and tolerance is None else f"{tolerance or '-'}"
        print(
            f"| {algorithm} | {label} | {points} | {tried} | {' / '.join(f'{e:.3f}' for e in excursion)} "
            f"| {altitude:.3f} | {run.report.wall_time:.1f} |",
            flush=True,
        )
        if run.report.note:
            print(f"  {run.report.note}")
        measured.append((algorithm, label, tried, max(excursion, default=0.0)))
    base = measured[0]
    for _, label, tried, excursion in measured[1:]:
        verdict = tried <= base[2] / 3 and excursion <= base[3]
        print(
            f"adaptive ({label}): {tried / base[2]:.2f} of the baseline's steps, worst excursion error "
            f"{excursion:.3f} mm against {base[3]:.3f} mm: {'meets' if verdict else 'misses'} the target"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop", type=float, default=300.0, help="flight length [s] (default 300)")
    parser.add_argument(
        "--jacobi-steps", default="0.02,0.05", help="zero-order-hold Jacobi's other steps [s]"
    )
    parser.add_argument("--steps", default="0.01,0.02,0.03,0.05", help="extrapolated Jacobi's steps [s]")
    parser.add_argument(
        "--tolerances", default="1e-2,1e-3,1e-4", help="the adaptive runs' tolerances ('' for none)"
    )
    parser.add_argument("--orders", default="1,2", help="extrapolated Jacobi's orders")
    parser.add_argument(
        "--repeat", type=int, default=1, help="fly each N times, in rounds; keep the least wall"
    )
    parser.add_argument("--reference-cache", type=Path, help="keep the reference in this pickle")
    parser.add_argument("--figure", type=Path, help="draw error against step and wall time here (PNG)")
    parser.add_argument("--wind", action="store_true", help="the measurement in wind (see the module)")
    parser.add_argument("--reference-step", type=float, default=0.001, help="--wind: fine Jacobi's step [s]")
    args = parser.parse_args()
    if args.wind:
        wind_measurement(args.stop, args.reference_step, [float(s) for s in args.tolerances.split(",") if s])
        return
    case = replace(STUDY_CASES[0], stop_time=args.stop)
    flight = reference(case, args.reference_cache)
    steps = [[float(s) for s in text.split(",") if s] for text in (args.jacobi_steps, args.steps)]
    tolerances = [float(s) for s in args.tolerances.split(",") if s]
    flights = variants(*steps, tolerances, [int(k) for k in args.orders.split(",") if k])
    walls: dict[int, float] = {}
    rows = []
    for round_ in range(args.repeat):
        for k, planned in enumerate(flights):
            run = cosimulate(case, planned.step, planned.algorithm, planned.settings, planned.plant_substep)
            walls[k] = min(walls.get(k, math.inf), run.report.wall_time)
            points, step = run.report.communication_points, planned.step
            wall = run.report.wall_time
            print(f"{planned.label} at {step * 1e3:g} ms: {points} points, {wall:.2f} s", flush=True)
            if round_ == 0:
                error = coupling_error(case, run.result, flight)
                if planned.algorithm == "adaptive":  # its mean step
                    step = (run.report.end_time - run.grid.start) / (points - 1)
                rows.append((case.name, planned.label, step, 0.0, error))
    rows = [(*row[:3], walls[k], row[4]) for k, row in enumerate(rows)]
    print_table(rows)
    base = rows[0]
    good = [r for r in rows[1:] if r[4].altitude <= base[4].altitude]
    if good:
        best = min(good, key=lambda r: r[3])
        print(
            f"best at the baseline's accuracy: {best[1]} at {best[2] * 1e3:g} ms, altitude error "
            f"{best[4].altitude:.3g} m against {base[4].altitude:.3g} m, wall {best[3]:.2f} s against "
            f"{base[3]:.2f} s: {best[3] / base[3]:.2f} of the baseline's wall time"
        )
    else:
        print("no flight reached the baseline's altitude accuracy")
    if args.figure:
        draw(rows, args.figure)


if __name__ == "__main__":
    main()
