"""The releases of a campaign's rows, grouped by the stores each drops: what the summary printed
after a campaign and its plots (plots.py) both read. Rows are runs.parquet's as dicts
(`Table.to_pylist()`); neither pandas nor matplotlib is imported, so a campaign with --no-plots
loads neither (columns.py says what pandas costs the command)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from vtol_cosim.campaign.outcome import OK
from vtol_cosim.campaign.rows import release_column
from vtol_cosim.study.summary import LOST

Row = Mapping[str, Any]


@dataclass(frozen=True)
class MeasuredRelease:
    """One release with an excursion: the stores it dropped (runs.parquet's `stores`: the
    release-time parameters joined by '+'), its time [s], its excursion [m] and its flight's row."""

    stores: str
    time: float
    excursion: float
    flight: Row


def flown_and_kept(rows: Sequence[Row]) -> tuple[list[Row], int]:
    """The rows of flights that ended ok with their aircraft, and how many ended ok but lost it."""
    ok = [row for row in rows if row["status"] == OK]
    kept = [row for row in ok if row["outcome"] != LOST]
    return kept, len(ok) - len(kept)


def releases_by_stores(rows: Sequence[Row], release_slots: int) -> list[MeasuredRelease]:
    """Every release measured (an excursion that is neither null nor NaN), slot after slot, each
    slot in the rows' order. A release is known by what it drops, not by its slot: in a
    release-time sweep slot 1 is the left store in one flight, the right in another and both in a
    third."""
    measured = []
    for slot in range(1, release_slots + 1):
        stores, time, excursion = (release_column(slot, name) for name in ("stores", "time", "excursion"))
        for row in rows:
            if known(row.get(excursion)):
                measured.append(MeasuredRelease(row[stores], row[time], row[excursion], row))
    return measured


def store_kinds(releases: Sequence[MeasuredRelease]) -> list[str]:
    """The store sets released, single stores first, then by name."""
    return sorted({r.stores for r in releases}, key=lambda s: (s.count("+"), s))


def release_kinds(releases: Sequence[MeasuredRelease]) -> list[tuple[str, str]]:
    """Each kind of release (`MeasuredRelease.stores`) with its label: `left (150-200 s)`."""
    return [(kind, kind_label(releases, kind)) for kind in store_kinds(releases)]


def excursions(releases: Sequence[MeasuredRelease], kind: str) -> list[float]:
    """The excursions [m] of the releases of one kind, in `releases`' order."""
    return [r.excursion for r in releases if r.stores == kind]


def kind_label(releases: Sequence[MeasuredRelease], kind: str) -> str:
    times = [r.time for r in releases if r.stores == kind]
    which = " + ".join(s.removeprefix("t_release_") for s in kind.split("+"))
    when = f"{times[0]:g} s" if len(set(times)) == 1 else f"{min(times):g}-{max(times):g} s"
    together = "both " if "+" in kind else ""
    return f"{together}{which} ({when})"


def known(value: Any) -> bool:
    """Neither null nor NaN (what pandas calls not NA)."""
    return value is not None and not (isinstance(value, float) and math.isnan(value))
