"""The study's published figures and the side-by-side comparison with ours (`vtol-cosim paper`).

The seed text has the captions and the numbers of its figures, not the images: these are its numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from vtol_cosim.outputs.files import write_atomic
from vtol_cosim.study.summary import RECOVERY_FRACTION, FlightSummary


@dataclass(frozen=True)
class PaperFigure:
    """One number the study reports, where it reports it, and from when a flight can show it
    (`reached_at`: the release it follows, 0 if any flight shows it)."""

    scenario: str
    quantity: str
    paper: float
    unit: str
    where: str
    reached_at: float = 0.0


PAPER_FIGURES = (
    PaperFigure(
        "simultaneous",
        "altitude excursion after releasing both stores at 200 s",
        1.6,
        "m",
        "Fig. 6, text",
        200.0,
    ),
    PaperFigure(
        "staggered",
        "altitude excursion after releasing the right store at 100 s",
        0.8,
        "m",
        "Fig. 7, text",
        100.0,
    ),
    PaperFigure(
        "staggered",
        "altitude excursion after releasing the left store at 200 s",
        0.8,
        "m",
        "Fig. 7, text",
        200.0,
    ),
    PaperFigure(
        "staggered", "recovery time after a single release (at least)", 25.0, "s", "Sec. IV text", 100.0
    ),
    PaperFigure("simultaneous", "mass before the releases", 40.47, "kg", "Table 1"),
    PaperFigure("simultaneous", "mass after the releases", 32.47, "kg", "Table 1", 200.0),
    PaperFigure("staggered", "mass between the releases", 36.47, "kg", "Table 1", 100.0),
)

RECOVERY_NOTE = (
    "Recovery: the time after a release from which |z - z_ref - e_pre| stays within "
    f"{RECOVERY_FRACTION:g} x the excursion + 2 x the noise before the release (summary.py; "
    "docs/orchestrator.md). The study does not define its band; a narrower band gives a longer time."
)


def our_value(figure: PaperFigure, summaries: dict[str, FlightSummary]) -> float | None:
    """Our number for one of the paper's figures (None if that flight did not run or did not get there)."""
    summary = summaries.get(figure.scenario)
    if summary is None or summary.end_time < figure.reached_at:
        return None
    releases = summary.releases
    if figure.quantity.startswith("altitude excursion"):
        release = next((r for r in releases if abs(r.time - figure.reached_at) < 1e-6), None)
        return None if release is None else release.excursion
    if figure.quantity.startswith("recovery time"):
        return min(
            (r.recovery_time for r in releases if r.recovery_time is not None and r.recovered), default=None
        )
    if figure.quantity == "mass before the releases":
        return summary.mass_initial
    if figure.quantity == "mass after the releases":
        return summary.mass_final
    if figure.quantity == "mass between the releases":
        return releases[0].mass_after if releases else None
    return None


def _ours(figure: PaperFigure, summaries: dict[str, FlightSummary]) -> str:
    """Our figure as the table shows it: the number, or why there is none; a recovery against the
    study's lower bound says which side of it it falls."""
    summary = summaries.get(figure.scenario)
    if summary is None:
        return "not run"
    ours = our_value(figure, summaries)
    if ours is None:
        return f"not reached (the flight ended at {summary.end_time:g} s, stop time {summary.stop_time:g} s)"
    text = f"{ours:.4g} {figure.unit}"
    if figure.quantity.startswith("recovery time"):
        text += ", as long or longer" if ours >= figure.paper else ", shorter (see the note on recovery)"
    return text


def comparison_markdown(summaries: dict[str, FlightSummary]) -> str:
    """A Markdown table: each of the paper's figures beside ours; then how recovery is measured."""
    lines = ["| flight | quantity | paper | ours | where in the paper |", "|---|---|---|---|---|"]
    for figure in PAPER_FIGURES:
        lines.append(
            f"| {figure.scenario} | {figure.quantity} | {figure.paper:g} {figure.unit} | "
            f"{_ours(figure, summaries)} | {figure.where} |"
        )
    for name, summary in summaries.items():
        lines.append(
            f"| {name} | tracking RMSE (3-D), peak roll / pitch | - | {summary.tracking_rmse:.3g} m, "
            f"{summary.peak_roll:.3g} / {summary.peak_pitch:.3g} rad "
            f"({math.degrees(summary.peak_roll):.3g} / {math.degrees(summary.peak_pitch):.3g} deg) | "
            "Figs. 5, 8 (no numbers) |"
        )
    return "\n".join(lines) + "\n\n" + RECOVERY_NOTE + "\n"


def write_comparison(summaries: dict[str, FlightSummary], out_dir: Path) -> Path:
    text = "# Our flights beside the study's figures\n\n" + comparison_markdown(summaries)
    return write_atomic(out_dir / "comparison.md", text.encode("utf-8"))
