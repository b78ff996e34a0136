"""The figures of a flight: excursion and recovery at each release, tracking error, peak attitude.

Definitions (docs/orchestrator.md gives them with the reasons):
- altitude error e(t) = Plant.z - Trajectory.z_ref [m]; e_pre = mean of e over the PRE_WINDOW
  seconds before a release (the error the flight already had), noise = its standard deviation.
- window of a release at t_r: from t_r to the next release time or the end of the run, at most
  MAX_WINDOW seconds.
- excursion = max |e(t) - e_pre| over the window [m]; peak_delay = when that maximum occurs, after t_r.
- recovery time = time after t_r from which |e(t) - e_pre| stays within the band
  RECOVERY_FRACTION * excursion + 2 * noise until the end of the window [s].
- tracking RMSE = root mean square of the 3-D distance between (x, y, z) and (x_ref, y_ref, z_ref)
  over all communication points [m]; altitude RMSE likewise for e.
- peak roll and pitch = max |phi|, max |theta| [rad]; peak yaw error = max |psi - psi_ref| [rad].
- per release: peak roll = max |phi| over its window [rad], peak_roll_delay = when it occurs after t_r,
  lowest altitude = min Plant.z over the window [m] (0: ground contact). What the aircraft's attitude
  does at an asymmetric release, and whether it was lost (docs/stores.md, stability map).
- outcome: `ok`, `lost` (the aircraft left its envelope, study/envelope.py: `loss_time`, `loss_cause`)
  or `failed` (the run stopped early: `failure`). What follows a loss means nothing: a release at or
  after it has no figures (null), and a release window that the loss cuts ends at the loss, with
  `recovered` false and no recovery time.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vtol_cosim.outputs.files import write_atomic
from vtol_cosim.outputs.recorders import Result
from vtol_cosim.plan.resolve import EventTime
from vtol_cosim.study.envelope import DEFAULT_LIMITS, ROTOR_COLUMNS, Limits, find_loss

PRE_WINDOW = 5.0
MAX_WINDOW = 100.0
RECOVERY_FRACTION = 0.1
UNITS_NOTE = "SI: lengths m, times s, masses kg; angles rad (peak_roll, peak_pitch, peak_yaw_error)"
OK, LOST, FAILED = "ok", "lost", "failed"  # the outcomes of a flight
FLIGHT_COLUMNS = ("Plant.x", "Plant.y", "Plant.z", "Trajectory.x_ref", "Trajectory.y_ref", "Trajectory.z_ref")
# every column `summarize` reads, its outcome (study/envelope.py: ground contact, the rotors) too: a
# run that records only these has the same summary (a campaign flight, campaign/flight.py);
# tests/campaign/test_flight.py checks it against a full recording
SUMMARY_COLUMNS = (
    *FLIGHT_COLUMNS,
    *("Plant.phi", "Plant.theta", "Plant.psi", "Trajectory.psi_ref", "PayloadRelease.mass"),
    *("Plant.on_ground", *ROTOR_COLUMNS),
)


@dataclass(frozen=True)
class Release:
    """The response of the altitude to the stores released at one time."""

    time: float
    stores: tuple[str, ...]
    mass_before: float
    mass_after: float
    excursion: float | None
    peak_delay: float | None
    recovery_time: float | None
    recovered: bool | None
    error_before: float | None
    noise_before: float | None
    peak_roll: float | None
    peak_roll_delay: float | None
    lowest_altitude: float | None


@dataclass(frozen=True)
class FlightSummary:
    """What summary.json holds (SI units: m, s, kg, rad)."""

    scenario: str
    algorithm: str
    step_size: float
    stop_time: float
    end_time: float
    mass_initial: float | None
    mass_final: float | None
    releases: tuple[Release, ...]
    tracking_rmse: float
    altitude_rmse: float
    peak_roll: float
    peak_pitch: float
    peak_yaw_error: float
    wall_time: float
    real_time_factor: float
    failure: str | None = None
    warnings: tuple[str, ...] = field(default=())
    outcome: str = OK
    loss_time: float | None = None
    loss_cause: str | None = None
    ground_contact_time: float | None = None  # a lost aircraft's first ground contact, if within the flight

    def to_json(self) -> str:
        """JSON, a figure that has no value (NaN: a release with no point before it) as null."""
        record = _nulls_for_nan({**asdict(self), "units": UNITS_NOTE})
        return json.dumps(record, indent=2, allow_nan=False, default=_json_default)

    def write(self, path: Path) -> Path:
        """summary.json, written as outfiles.write_atomic writes (a link there is replaced, not followed)."""
        return write_atomic(path, (self.to_json() + "\n").encode("utf-8"))


def _nulls_for_nan(value):
    if isinstance(value, dict):
        return {k: _nulls_for_nan(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_nulls_for_nan(v) for v in value]
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        return None
    return value


def _json_default(value):
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    raise TypeError(f"not JSON serialisable: {value!r}")


def is_flight(result: Result) -> bool:
    return all(c in result for c in FLIGHT_COLUMNS)


def release_groups(
    events: tuple[EventTime, ...], start: float, end: float
) -> list[tuple[float, tuple[str, ...]]]:
    """Release times inside the run, each with the names of the parameters (stores) that release then."""
    groups: dict[float, list[str]] = {}
    for event in events:
        if start < event.time <= end:
            groups.setdefault(event.time, []).append(event.parameter)
    return [(t, tuple(names)) for t, names in sorted(groups.items())]


def _unmeasured(result: Result, t_r: float, stores: tuple[str, ...]) -> Release:
    """A release at or after the loss: when and what, no figures."""
    t, mass = result.time, result.get("PayloadRelease.mass")
    before = float(mass[t < t_r][-1]) if mass is not None and (t < t_r).any() else math.nan
    after = float(mass[t >= t_r][0]) if mass is not None and (t >= t_r).any() else math.nan
    return Release(t_r, stores, before, after, *([None] * 9))


def _release(
    result: Result, t_r: float, window_end: float, stores: tuple[str, ...], cut: bool = False
) -> Release:
    """The figures of one release over its window; `cut`: the loss ends the window (not recovered)."""
    # The stores leave at the first communication point at or after t_r, to the tolerance the
    # PayloadRelease FMU applies (vtol_physics/stores.py): a point within it before t_r (a release
    # time one ulp after a grid point) is the release's, not the time before it. Imported here: the
    # flight's physics is loaded for a flight's releases only (a system of C FMUs loads none of it).
    from vtol_physics.stores import RELEASE_TIME_TOLERANCE

    t = result.time
    acted = t_r - RELEASE_TIME_TOLERANCE * max(1.0, abs(t_r))
    error = result["Plant.z"] - result["Trajectory.z_ref"]
    pre = (t >= t_r - PRE_WINDOW) & (t < acted)
    e_pre = float(np.mean(error[pre])) if pre.any() else 0.0
    noise = float(np.std(error[pre])) if pre.any() else 0.0
    inside = (t >= acted) & (t <= window_end)
    times, deviation = t[inside], np.abs(error[inside] - e_pre)
    peak = int(np.argmax(deviation))
    excursion = float(deviation[peak])
    band = RECOVERY_FRACTION * excursion + 2.0 * noise
    outside = np.nonzero(deviation > band)[0]
    recovered = not cut and bool(len(outside) == 0 or outside[-1] < len(times) - 1)
    recovery = 0.0 if len(outside) == 0 else float(times[min(outside[-1] + 1, len(times) - 1)] - t_r)
    mass = result.get("PayloadRelease.mass")
    before = float(mass[t < acted][-1]) if mass is not None and (t < acted).any() else math.nan
    after = float(mass[inside][0]) if mass is not None else math.nan
    roll = np.abs(result["Plant.phi"][inside])
    peak_roll = int(np.argmax(roll))
    return Release(
        t_r,
        stores,
        before,
        after,
        excursion,
        float(times[peak] - t_r),
        None if cut else recovery,
        recovered,
        e_pre,
        noise,
        float(roll[peak_roll]),
        float(times[peak_roll] - t_r),
        float(np.min(result["Plant.z"][inside])),
    )


def summarize(
    result: Result,
    events: tuple[EventTime, ...],
    *,
    scenario: str,
    algorithm: str,
    step_size: float,
    stop_time: float,
    wall_time: float,
    failure: str | None = None,
    warnings: tuple[str, ...] = (),
    limits: Limits = DEFAULT_LIMITS,
) -> FlightSummary:
    """The flight figures of a recorded run (the result must hold the Plant and Trajectory columns),
    with its outcome against the envelope `limits` (study/envelope.py)."""
    t = result.time
    end = float(t[-1]) if len(t) else 0.0
    loss = find_loss(result, limits)
    groups = release_groups(events, float(t[0]) if len(t) else 0.0, end)
    releases = []
    for k, (t_r, stores) in enumerate(groups):
        next_time = groups[k + 1][0] if k + 1 < len(groups) else end
        window_end = min(next_time, end, t_r + MAX_WINDOW)
        if loss is not None and t_r >= loss.time:
            releases.append(_unmeasured(result, t_r, stores))
        elif loss is not None and loss.time < window_end:
            releases.append(_release(result, t_r, loss.time, stores, cut=True))
        else:
            releases.append(_release(result, t_r, window_end, stores))
    dx = result["Plant.x"] - result["Trajectory.x_ref"]
    dy = result["Plant.y"] - result["Trajectory.y_ref"]
    dz = result["Plant.z"] - result["Trajectory.z_ref"]
    mass = result.get("PayloadRelease.mass")
    yaw_error = (
        (result["Plant.psi"] - result["Trajectory.psi_ref"]) if "Trajectory.psi_ref" in result else dz * 0
    )
    return FlightSummary(
        scenario=scenario,
        algorithm=algorithm,
        step_size=step_size,
        stop_time=stop_time,
        end_time=end,
        mass_initial=None if mass is None else float(mass[0]),
        mass_final=None if mass is None else float(mass[-1]),
        releases=tuple(releases),
        tracking_rmse=float(np.sqrt(np.mean(dx * dx + dy * dy + dz * dz))),
        altitude_rmse=float(np.sqrt(np.mean(dz * dz))),
        peak_roll=float(np.max(np.abs(result["Plant.phi"]))),
        peak_pitch=float(np.max(np.abs(result["Plant.theta"]))),
        peak_yaw_error=float(np.max(np.abs(yaw_error))),
        wall_time=wall_time,
        real_time_factor=(end - float(t[0])) / wall_time if wall_time > 0 and len(t) else 0.0,
        failure=failure,
        warnings=warnings,
        outcome=LOST if loss is not None else OK if failure is None else FAILED,
        loss_time=None if loss is None else loss.time,
        loss_cause=None if loss is None else loss.cause,
        ground_contact_time=None if loss is None else loss.ground_time,
    )
