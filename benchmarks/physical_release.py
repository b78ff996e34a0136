"""The staggered flight in the paper's model and in the physical one, side by side (docs/paper-comparison.md).

    python benchmarks/physical_release.py                 # the table
    python benchmarks/physical_release.py --img docs/img  # and the plots of the page

Three 300 s flights with wind (W20 = 7.72 m/s, the Wind FMU's default seed), Jacobi, 10 ms: `staggered`
(the paper's model), `physical` (stores from their geometry with the CoM shift, air-relative drag,
release-aware trim) and `physical` with `Controller.com_feedforward = false` (the paper's controller
on the physical aircraft; stopped RUN_AFTER_LOSS seconds after the first release). Per release it
prints the altitude excursion, the peak roll of summary.json, the largest change of roll and pitch in
the 10 s after the release against the same aircraft flying on with its stores (the response to the
release itself: same turbulence), and per flight the range of the rotor commands.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

import numpy as np
from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.plan.checks import Override

RESPONSE_WINDOW = 10.0  # s after a release
RUN_AFTER_LOSS = 15.0  # s after the first release (100 s), for the flight that is lost
OMEGAS = tuple(f"Controller.omega{i}" for i in range(1, 5))
KEEP = (Override("PayloadRelease", "t_release_right", 1e6), Override("PayloadRelease", "t_release_left", 1e6))
FLIGHTS = {  # label: scenario, overrides, stop time, the flight without releases to compare with
    "paper model, no release": ("no-release", (), None, None),
    "physical, no release": ("physical", KEEP, None, None),
    "paper model (staggered)": ("staggered", (), None, "paper model, no release"),
    "physical, release-aware trim (physical)": ("physical", (), None, "physical, no release"),
    "physical, paper's controller": (
        "physical",
        (Override("Controller", "com_feedforward", False),),
        100.0 + RUN_AFTER_LOSS,
        "physical, no release",
    ),
}
PLOTTED = ("paper model (staggered)", "physical, release-aware trim (physical)")  # as <scenario>_<plot>.png


def _first_time(t: np.ndarray, indices: np.ndarray) -> str:
    return f"{t[indices[0]]:.2f} s" if len(indices) else "-"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--img", type=Path, help="copy the staggered and physical plots here")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="vtol_physical_") as tmp:
        runs = {}
        for label, (scenario, overrides, stop, _) in FLIGHTS.items():
            out = Path(tmp) / f"{scenario}{len(runs)}"
            plots = args.img is not None and label in PLOTTED
            outputs = Outputs(csv=False, mat=False, summary=True, plots=plots)
            spec = ScenarioSpec(scenario, out_dir=out, overrides=overrides, stop_time=stop, outputs=outputs)
            runs[label] = run_scenario(spec)
            if plots:
                for name in ("altitude", "attitude"):
                    shutil.copyfile(out / f"{name}.png", args.img / f"{scenario}_{name}.png")
    released = {label: run for label, run in runs.items() if FLIGHTS[label][3] is not None}
    print(
        "| flight | release | altitude excursion [m] | peak roll in the window [rad] "
        "| roll / pitch change in 10 s [rad] | lowest altitude [m] |"
    )
    print("|---|---|---|---|---|---|")
    for label, run in released.items():
        result, t = run.result, run.result.time
        kept = runs[FLIGHTS[label][3]].result
        for release in run.summary.releases:
            near = (t >= release.time) & (t <= release.time + RESPONSE_WINDOW)
            changes = [
                np.abs(result[f"Plant.{a}"][near] - kept[f"Plant.{a}"][: len(t)][near]).max()
                for a in ("phi", "theta")
            ]
            print(
                f"| {label} | {'+'.join(s.removeprefix('t_release_') for s in release.stores)} at "
                f"{release.time:g} s | {release.excursion:.3f} | {release.peak_roll:.4f} | "
                f"{changes[0]:.2e} / {changes[1]:.2e} | {release.lowest_altitude:.2f} |"
            )
    print()
    print(
        "| flight | rotor commands [rad/s] | peak roll / pitch [rad] | tracking RMSE [m] "
        "| roll past 0.5 rad at | ground contact at |"
    )
    print("|---|---|---|---|---|---|")
    for label, run in released.items():
        result, t = run.result, run.result.time
        speeds = np.array([result[name] for name in OMEGAS])
        flying = t > run.summary.releases[0].time
        over = np.nonzero(flying & (np.abs(result["Plant.phi"]) > 0.5))[0]
        ground = np.nonzero(flying & (result["Plant.z"] <= 0.0))[0]
        print(
            f"| {label} | {speeds.min():.2f} - {speeds.max():.2f} | {run.summary.peak_roll:.4f} / "
            f"{run.summary.peak_pitch:.4f} | {run.summary.tracking_rmse:.3f} | "
            f"{_first_time(t, over)} | {_first_time(t, ground)} |"
        )


if __name__ == "__main__":
    main()
