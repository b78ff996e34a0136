"""One flight of a campaign, run in the current process, and what it gives back.

It runs in a worker's flight process (see host.py), never in the process that schedules: that
process only sees the `Outcome` (outcome.py), a small picklable record, and never imports this
module or the master. A flight records only the columns its
summary and outcome read (study/summary.py: SUMMARY_COLUMNS), all of them connected outputs but
Plant.on_ground: only the Plant gives every output after each step, the other FMUs only their
connected ones (about a tenth of a flight's time), the summary is the same; an output that no
connection and no summary reads is then not checked for NaN or infinity either. Its FMU
instances, unpacked and loaded, stay in the process for the next flight, which resets them
(master/kept.py): only the first flight of a process unpacks, loads and instantiates the FMUs.
"""

from __future__ import annotations

import time
from pathlib import Path

from vtol_cosim.api import Outputs, ScenarioSpec, run_scenario
from vtol_cosim.campaign.outcome import FAILED, OK, Outcome
from vtol_cosim.campaign.spec import Flight
from vtol_cosim.cli_interrupts import guard_run
from vtol_cosim.errors import VtolCosimError
from vtol_cosim.session import Session
from vtol_cosim.study.summary import SUMMARY_COLUMNS

NOTHING_WRITTEN = Outputs(csv=False, mat=False, summary=False, plots=False)


def fly(flight: Flight, archive: str, session: Session | None = None) -> Outcome:
    """Run one flight from the archive with nothing written; every failure becomes an Outcome.
    `session`: the flight process's, whose kept instances the flight resets and keeps."""
    started = time.perf_counter()
    spec = ScenarioSpec(
        Path(archive),
        out_dir=None,
        stop_time=flight.stop_time,
        overrides=flight.overrides(),
        seed=flight.seed,
        outputs=NOTHING_WRITTEN,
        keep_result=False,
        record=SUMMARY_COLUMNS,
        keep_instances=True,
        **flight.settings.spec_fields(),
    )
    try:
        run = run_scenario(spec, supervise=guard_run, session=session)  # SIGINT: stop at the next point
    except VtolCosimError as error:
        return Outcome(flight.run_id, FAILED, None, str(error), time.perf_counter() - started)
    except Exception as error:  # noqa: BLE001 - whatever stops a flight is recorded, the campaign goes on
        message = f"{type(error).__name__}: {error}"
        return Outcome(flight.run_id, FAILED, None, message, time.perf_counter() - started)
    if run.summary is None:
        message = "not a flight: the system has no Plant and Trajectory outputs to summarise"
        return Outcome(flight.run_id, FAILED, None, message, time.perf_counter() - started)
    return Outcome(flight.run_id, OK, run.summary, None, time.perf_counter() - started)
