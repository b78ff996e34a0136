"""The releases of a campaign's rows, grouped by the stores each drops: what the summary printed
after a campaign and its plots (plots.py) both read, with pandas only (no matplotlib: a campaign
with --no-plots never imports it)."""

from __future__ import annotations

import pandas as pd

from vtol_cosim.campaign.outcome import OK
from vtol_cosim.campaign.rows import release_column
from vtol_cosim.study.summary import LOST


def flown_and_kept(frame: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """The rows of flights that ended ok with their aircraft, and how many ended ok but lost it."""
    ok = frame[frame["status"] == OK]
    lost = ok["outcome"] == LOST
    return ok[~lost], int(lost.sum())


def releases_by_stores(frame: pd.DataFrame, release_slots: int) -> pd.DataFrame:
    """One row per release measured: its flight's row (index `flight`), `stores` (the stores released
    together, as runs.parquet joins them), `time` and `excursion`, with the flight's varied values.
    A release is known by what it drops, not by its slot: in a release-time sweep slot 1 is the
    left store in one flight, the right in another and both in a third."""
    parts = []
    for slot in range(1, release_slots + 1):
        columns = {release_column(slot, name): name for name in ("stores", "time", "excursion")}
        part = frame[list(columns)].rename(columns=columns)
        part = part.assign(flight=frame.index).join(
            frame.drop(columns=[c for c in frame if c.startswith("release")])
        )
        parts.append(part[part["excursion"].notna()])
    if not parts:
        return pd.DataFrame(columns=["flight", "stores", "time", "excursion"])
    return pd.concat(parts, ignore_index=True)


def store_kinds(releases: pd.DataFrame) -> list[str]:
    """The store sets released, single stores first, then by name."""
    return sorted(releases["stores"].unique(), key=lambda s: (s.count("+"), s))


def release_kinds(releases: pd.DataFrame) -> list[tuple[str, str]]:
    """Each kind of release (`releases_by_stores`' `stores`) with its label: `left (150-200 s)`."""
    return [(kind, kind_label(releases, kind)) for kind in store_kinds(releases)]


def kind_label(releases: pd.DataFrame, kind: str) -> str:
    times = releases.loc[releases["stores"] == kind, "time"]
    which = " + ".join(s.removeprefix("t_release_") for s in kind.split("+"))
    when = f"{times.iloc[0]:g} s" if times.nunique() == 1 else f"{times.min():g}-{times.max():g} s"
    together = "both " if "+" in kind else ""
    return f"{together}{which} ({when})"
