"""comparison.md: a row for every figure of the study, with our number, or "not run" for a flight
that did not run, or "not reached" for one that stopped before the release the figure follows;
our recovery is set against the study's lower bound with the band that defines it."""

from __future__ import annotations

from dataclasses import replace

from vtol_cosim.study.paper import PAPER_FIGURES, comparison_markdown
from vtol_cosim.study.summary import FlightSummary, Release


def flight(name: str, end: float, releases: tuple[Release, ...] = ()) -> FlightSummary:
    return FlightSummary(
        scenario=name, algorithm="jacobi", step_size=0.01, stop_time=end, end_time=end, mass_initial=40.47,
        mass_final=40.47 if not releases else releases[-1].mass_after, releases=releases, tracking_rmse=0.1,
        altitude_rmse=0.05, peak_roll=0.01, peak_pitch=0.02, peak_yaw_error=0.0, wall_time=1.0,
        real_time_factor=20.0,
    )  # fmt: skip


RIGHT = Release(100.0, ("t_release_right",), 40.47, 36.47, 0.83, 3.0, 21.2, True, 0.0, 0.01, 0.001, 1.0, 9.9)


def rows(markdown: str) -> dict[str, str]:
    """quantity -> our column."""
    cells = [line.split(" | ") for line in markdown.splitlines() if line.startswith("| ")]
    return {c[1]: c[3] for c in cells[1:]}


def test_a_flight_stopped_at_20_s_has_its_rows_not_reached_and_none_not_run():
    table = rows(comparison_markdown({"simultaneous": flight("simultaneous", 20.0),
                                      "staggered": flight("staggered", 20.0)}))  # fmt: skip
    assert table["mass before the releases"] == "40.47 kg"
    reached_later = [f.quantity for f in PAPER_FIGURES if f.reached_at > 20.0]
    assert len(reached_later) == 6
    for quantity in reached_later:
        assert table[quantity] == "not reached (the flight ended at 20 s, stop time 20 s)"
    assert "not run" not in "".join(table.values())


def test_a_flight_that_did_not_run_says_so():
    table = rows(comparison_markdown({"staggered": flight("staggered", 20.0)}))
    assert table["mass after the releases"] == "not run"


def test_recovery_is_set_against_the_studys_lower_bound_with_our_band():
    staggered = flight("staggered", 150.0, (RIGHT,))
    markdown = comparison_markdown({"staggered": staggered})
    assert rows(markdown)["recovery time after a single release (at least)"] == (
        "21.2 s, shorter (see the note on recovery)"
    )
    assert "within 0.1 x the excursion + 2 x the noise before the release" in markdown
    longer = replace(staggered, releases=(replace(RIGHT, recovery_time=30.0),))
    assert rows(comparison_markdown({"staggered": longer}))[
        "recovery time after a single release (at least)"] == "30 s, as long or longer"  # fmt: skip
    unsettled = replace(staggered, releases=(replace(RIGHT, recovered=False),))
    assert rows(comparison_markdown({"staggered": unsettled}))[
        "recovery time after a single release (at least)"].startswith("not reached")  # fmt: skip
    assert rows(markdown)["mass between the releases"] == "36.47 kg"
