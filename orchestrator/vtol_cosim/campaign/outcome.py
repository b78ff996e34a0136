"""How a campaign flight ended: the small picklable record a flight process sends back, all that
the scheduling process reads of a flight (it imports neither flight.py nor the master)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from vtol_cosim.study.summary import FlightSummary

OK = "ok"
FAILED = "failed"
CRASHED = "crashed"
TIMEOUT = "timeout"
FLY_AGAIN = (CRASHED, TIMEOUT)  # statuses a resumed campaign flies again


@dataclass(frozen=True)
class Outcome:
    """How a flight ended: `ok` with its summary; `failed` (the co-simulation refused or stopped:
    the same inputs fail again, so a resumed campaign keeps it); `crashed` (its process died or the
    cluster lost it) or `timeout` (killed after --timeout seconds): a resumed campaign flies those
    again. `wall_time` [s] is the flight's wall clock."""

    run_id: str
    status: str
    summary: FlightSummary | None
    error: str | None
    wall_time: float
