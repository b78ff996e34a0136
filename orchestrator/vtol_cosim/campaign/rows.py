"""The rows of runs.parquet: one per flight, its identity, its varied values, its figures, its status.

Columns, in order (units in each field's metadata, SI):
- run_id, scenario, seed_index, seed: the flight's identity (spec.py);
- one column per varied parameter, named `Component.parameter` (float64, or string when a value
  is not a number);
- stop_time [s]; status (`ok`, `failed`, `crashed`, `timeout`) and error (the message, null when ok);
- the flight summary (summary.py): outcome (`ok`, or `lost`: the aircraft left its envelope,
  study/envelope.py), loss_time, loss_cause, ground_contact_time, end_time, mass_initial,
  mass_final, tracking_rmse, altitude_rmse, peak_roll, peak_pitch, peak_yaw_error;
- per release slot k = 1 .. K (K = the system's number of release-time parameters, releases in
  time order; stores released together are one release, so later slots may be null):
  release{k}_time, _stores, _mass_before, _mass_after, _excursion, _peak_delay,
  _recovery_time, _recovered, _error_before, _noise_before, _peak_roll, _peak_roll_delay,
  _lowest_altitude;
- wall_time [s]: the flight's wall clock in its process (the only column that differs between two
  runs of the same flight).
A failed or crashed flight has null figures; a lost flight has none for the releases after the loss.
"""

from __future__ import annotations

from typing import Any

import pyarrow as pa

from vtol_cosim.campaign.outcome import Outcome
from vtol_cosim.campaign.spec import Campaign, Flight
from vtol_cosim.study.summary import FlightSummary, Release

_F64, _STR, _I64, _BOOL = pa.float64(), pa.string(), pa.int64(), pa.bool_()

IDENTITY_FIELDS = (
    ("run_id", _STR, "", "stable identity of the flight: hash of scenario, seed, varied values, stop time"),
    ("scenario", _STR, "", "scenario name or archive path"),
    ("seed_index", _I64, "", "index i of the flight's seed in the campaign (0 .. runs-1)"),
    ("seed", _I64, "", "the seed given to every component's Integer parameter 'seed'"),
)
STATUS_FIELDS = (
    ("stop_time", _F64, "s", "stop time of the flight"),
    (
        "status",
        _STR,
        "",
        "ok, failed (the co-simulation refused or stopped), crashed (process lost) or timeout (--timeout)",
    ),
    ("error", _STR, "", "why the flight failed or crashed; null when ok"),
)
SUMMARY_FIELDS = (
    ("outcome", _STR, "", "ok, or lost (it left its flight envelope); null when failed or crashed"),
    ("loss_time", _F64, "s", "when the aircraft was lost; null when it was not"),
    ("loss_cause", _STR, "", "which limit of the envelope it crossed first; null when it was not lost"),
    ("ground_contact_time", _F64, "s", "when the lost aircraft hit the ground; null if it did not"),
    ("end_time", _F64, "s", "last communication point reached"),
    ("mass_initial", _F64, "kg", "PayloadRelease.mass at the start"),
    ("mass_final", _F64, "kg", "PayloadRelease.mass at the end"),
    ("tracking_rmse", _F64, "m", "RMS of the 3-D distance to the reference trajectory"),
    ("altitude_rmse", _F64, "m", "RMS of the altitude error Plant.z - Trajectory.z_ref"),
    ("peak_roll", _F64, "rad", "max |phi|"),
    ("peak_pitch", _F64, "rad", "max |theta|"),
    ("peak_yaw_error", _F64, "rad", "max |psi - psi_ref|"),
)
RELEASE_FIELDS = (
    ("time", _F64, "s", "release time"),
    ("stores", _STR, "", "release-time parameters of the stores released then, joined by '+'"),
    ("mass_before", _F64, "kg", "mass at the point before the release"),
    ("mass_after", _F64, "kg", "mass at the release point"),
    ("excursion", _F64, "m", "max |e - e_pre| over the release window (altitude excursion)"),
    ("peak_delay", _F64, "s", "time of the excursion after the release"),
    ("recovery_time", _F64, "s", "time after the release from which |e - e_pre| stays in the band"),
    ("recovered", _BOOL, "", "whether the error came back into the band within the window"),
    ("error_before", _F64, "m", "mean altitude error e_pre over the 5 s before the release"),
    ("noise_before", _F64, "m", "standard deviation of the altitude error over those 5 s"),
    ("peak_roll", _F64, "rad", "max |phi| over the release window"),
    ("peak_roll_delay", _F64, "s", "time of that peak roll after the release"),
    ("lowest_altitude", _F64, "m", "min Plant.z over the release window (0: ground contact)"),
)
WALL_FIELD = ("wall_time", _F64, "s", "wall-clock time of the flight in its process")


def _field(name: str, kind: pa.DataType, unit: str, description: str) -> pa.Field:
    return pa.field(name, kind, metadata={"unit": unit, "description": description})


def release_column(slot: int, name: str) -> str:
    """`release_column(1, "excursion")` -> "release1_excursion" (slots count from 1)."""
    return f"release{slot}_{name}"


def row_schema(campaign: Campaign, release_slots: int, units: dict[str, str]) -> pa.Schema:
    """The schema of runs.parquet for this campaign; `units` gives each varied parameter's unit."""
    fields = [_field(*f) for f in IDENTITY_FIELDS]
    for variation in campaign.variations:
        kind = _F64 if variation.numeric else _STR
        fields.append(_field(variation.name, kind, units.get(variation.name, ""), "varied parameter"))
    fields += [_field(*f) for f in STATUS_FIELDS + SUMMARY_FIELDS]
    for slot in range(1, release_slots + 1):
        fields += [
            _field(release_column(slot, name), kind, unit, f"release {slot}: {text}")
            for name, kind, unit, text in RELEASE_FIELDS
        ]
    fields.append(_field(*WALL_FIELD))
    return pa.schema(fields)


def _release_values(slot: int, release: Release | None) -> dict[str, Any]:
    if release is None:
        return {release_column(slot, name): None for name, *_ in RELEASE_FIELDS}
    values = {name: getattr(release, name) for name, *_ in RELEASE_FIELDS if name != "stores"}
    values["stores"] = "+".join(release.stores)
    return {release_column(slot, name): value for name, value in values.items()}


def flight_row(flight: Flight, outcome: Outcome, schema: pa.Schema, release_slots: int) -> dict[str, Any]:
    """The row of one flight, with every column of `schema` (values typed by it when written)."""
    row: dict[str, Any] = {
        "run_id": flight.run_id,
        "scenario": flight.scenario,
        "seed_index": flight.seed_index,
        "seed": flight.seed,
    }
    for name, value in flight.values:
        row[name] = float(value) if pa.types.is_floating(schema.field(name).type) else value
    row.update(stop_time=flight.stop_time, status=outcome.status, error=outcome.error)
    summary: FlightSummary | None = outcome.summary
    for name, *_ in SUMMARY_FIELDS:
        row[name] = None if summary is None else getattr(summary, name)
    releases = () if summary is None else summary.releases
    for slot in range(1, release_slots + 1):
        row.update(_release_values(slot, releases[slot - 1] if slot <= len(releases) else None))
    row["wall_time"] = outcome.wall_time
    return row
