"""How far a co-simulated flight is from the monolithic reference: the coupling error of an algorithm.

A study case is the calm-air scenario with the releases it names, and with the Wind FMU's
turbulence at `W20` if that is not 0; the same release times go to the co-simulation (as overrides
of PayloadRelease) and to the reference (as its Stores parameters), and in wind the reference flies
the gusts a co-simulation recorded (the same at every step: docs/wind.md), so the two differ only
by the coupling. Errors are taken at the co-simulation's communication points
on the reference's 1 ms grid (every step studied is a multiple of it):
- altitude: max |z - z_ref| [m]; position: max of the 3-D distance [m];
- attitude: max over roll, pitch and yaw of |angle - angle_ref| [rad];
- excursion: max over the releases of |excursion - excursion_ref| [m], both by summary.py's
  definition (the figure the paper reports).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from vtol_physics.stores import Stores
from vtol_physics.trajectory import Trajectory

from vtol_cosim.outputs.recorders import Result
from vtol_cosim.plan.checks import Override
from vtol_cosim.plan.resolve import EventTime
from vtol_cosim.study.monolithic import (
    FlightCores,
    MonolithicSettings,
    ReferenceFlight,
    calm,
    fly_reference,
    recorded_wind,
)
from vtol_cosim.study.summary import summarize

REFERENCE_GRID = 0.001  # s
ANGLES = ("phi", "theta", "psi")


@dataclass(frozen=True)
class StudyCase:
    """A flight with the given release times [s] and stop time [s]; calm, or in the Wind FMU's
    turbulence (default seed) at `W20` [m/s]."""

    name: str
    t_release_right: float
    t_release_left: float
    stop_time: float = 300.0
    W20: float = 0.0

    def cores(self) -> FlightCores:
        base = FlightCores()
        return replace(
            base,
            stores=replace(
                base.stores, t_release_right=self.t_release_right, t_release_left=self.t_release_left
            ),
        )

    def overrides(self) -> dict[str, float]:
        """PayloadRelease parameters for the co-simulation of the `calm` scenario."""
        return {"t_release_right": self.t_release_right, "t_release_left": self.t_release_left}

    def cosimulation_overrides(self) -> tuple[Override, ...]:
        """Every override of the `calm` scenario for this case: the releases, and the wind."""
        releases = tuple(Override("PayloadRelease", k, v) for k, v in self.overrides().items())
        return releases + ((Override("Wind", "W20", self.W20),) if self.W20 else ())

    def events(self) -> tuple[EventTime, ...]:
        return (
            EventTime(self.t_release_right, "PayloadRelease", "t_release_right"),
            EventTime(self.t_release_left, "PayloadRelease", "t_release_left"),
        )

    def reference(
        self, carrier: Result | None = None, settings: MonolithicSettings | None = None
    ) -> ReferenceFlight:
        """The monolithic reference on the 1 ms grid; in wind, with the gusts that `carrier` (a
        co-simulation of this case) recorded as Wind.wind_x, wind_y, wind_z."""
        steps = round(self.stop_time / REFERENCE_GRID)
        wind: Callable[[float], tuple[float, float, float]] = calm
        if self.W20:
            if carrier is None:
                raise ValueError(f"{self.name} flies in wind: its reference needs a recorded flight's wind")
            columns = np.column_stack([carrier[f"Wind.wind_{axis}"] for axis in "xyz"])
            wind = recorded_wind(carrier.time, columns)
        return fly_reference(
            np.arange(steps + 1) * REFERENCE_GRID, self.cores(), wind, settings or MonolithicSettings()
        )


STUDY_CASES = (StudyCase("simultaneous", 200.0, 200.0), StudyCase("staggered", 100.0, 200.0))
STUDY_W20 = 7.72  # m/s, the study's light turbulence, for the cases flown in wind


@dataclass(frozen=True)
class CouplingError:
    """One co-simulated flight against the reference (m, rad, s)."""

    altitude: float
    position: float
    attitude: float
    excursion: float


def reference_result(case: StudyCase, reference: ReferenceFlight) -> Result:
    """The reference as a Result with the columns summary.py reads."""
    cores = case.cores()
    trajectory = Trajectory(cores.trajectory)
    refs = [trajectory.at(t) for t in reference.times]
    columns = {f"Plant.{name}": values for name, values in reference.outputs.items()}
    for axis in ("x", "y", "z", "psi"):
        columns[f"Trajectory.{axis}_ref"] = np.array([getattr(r, f"{axis}_ref") for r in refs])
    stores = Stores(cores.stores)
    columns["PayloadRelease.mass"] = np.array([stores.at(t).mass for t in reference.times])
    names = tuple(columns)
    return Result(reference.times, names, np.column_stack([columns[n] for n in names]))


def coupling_error(case: StudyCase, result: Result, reference: ReferenceFlight) -> CouplingError:
    """The errors of a co-simulated `result` (communication points on the 1 ms grid) against `reference`."""
    index = np.round(result.time / REFERENCE_GRID).astype(int)
    if not np.allclose(index * REFERENCE_GRID, result.time, rtol=0.0, atol=1e-9):
        raise ValueError("communication points must lie on the reference's 1 ms grid")
    out = reference.outputs
    distance = np.sqrt(sum((result[f"Plant.{a}"] - out[a][index]) ** 2 for a in ("x", "y", "z")))
    attitude = max(float(np.max(np.abs(result[f"Plant.{a}"] - out[a][index]))) for a in ANGLES)

    def excursions(flight: Result) -> list[float]:
        summary = summarize(
            flight,
            case.events(),
            scenario=case.name,
            algorithm="",
            step_size=0.0,
            stop_time=case.stop_time,
            wall_time=0.0,
        )
        return [math.nan if r.excursion is None else r.excursion for r in summary.releases]

    ours, theirs = excursions(result), excursions(reference_result(case, reference))
    return CouplingError(
        altitude=float(np.max(np.abs(result["Plant.z"] - out["z"][index]))),
        position=float(np.max(distance)),
        attitude=attitude,
        excursion=max((abs(a - b) for a, b in zip(ours, theirs)), default=0.0),
    )
