"""The campaign's PNG plots (matplotlib, Agg): how the altitude excursion at each release spreads.

- `excursion_by_release.png`: the distribution of the excursion at each kind of release (the
  stores it drops: left, right, or both together) over every flight that ended ok and kept its
  aircraft (a violin where there are enough flights, every flight as a point, the mean as a bar);
  lost flights are left out, and counted in the title.
- `excursion_vs_<Component.parameter>.png` for each varied parameter: the same, one group per
  value, one panel per kind of release. Wind.W20 values at the MIL-F-8785C levels are labelled
  light / moderate / severe (15 / 30 / 45 kt = 7.72 / 15.4 / 23.2 m/s); release-time parameters
  (PayloadRelease.t_release_*) get their times on the axis like any number.
A release is known by the stores it drops, never by its slot number: in a sweep of the release
times, slot 1 is the left store in one flight, the right in another and both in a third.
Points are spread sideways by a fixed-seed jitter, so the same rows give the same picture.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from vtol_cosim.campaign.releases import (
    Row,
    excursions,
    flown_and_kept,
    kind_label,
    known,
    releases_by_stores,
    store_kinds,
)
from vtol_cosim.campaign.run import PreparedCampaign
from vtol_cosim.campaign.spec import Variation
from vtol_cosim.outputs.files import save_figure

W20_LEVELS = ((7.72, "light"), (15.4, "moderate"), (23.2, "severe"))
W20_MATCH = 0.01
JITTER_SEED = 0
MIN_VIOLIN = 5  # distinct values below which a kernel density says more than the data: points only


def _save(fig, path: Path) -> Path:
    try:
        return save_figure(fig, path)
    finally:
        plt.close(fig)


def _counted(flights: int, lost: int) -> str:
    """`12 flights` or `12 flights; 3 lost ones left out` (a title's count)."""
    plural = "flight" if flights == 1 else "flights"
    return f"{flights} {plural}" + (
        f"; {lost} lost {'one' if lost == 1 else 'ones'} left out" if lost else ""
    )


def _draw_groups(ax, groups: list[np.ndarray], positions: list[float], width: float) -> None:
    """A violin for each group of MIN_VIOLIN or more values, every value as a point, the mean as a bar."""
    rng = np.random.default_rng(JITTER_SEED)
    spread = [(g, p) for g, p in zip(groups, positions) if len(np.unique(g)) >= MIN_VIOLIN]
    if spread:
        parts = ax.violinplot(
            [g for g, _ in spread], positions=[p for _, p in spread], widths=width, showextrema=False
        )
        for body in parts["bodies"]:
            body.set_alpha(0.3)
    for values, position in zip(groups, positions):
        jitter = rng.uniform(-0.15, 0.15, len(values)) * width
        ax.plot(position + jitter, values, ".", color="tab:blue", ms=4)
        ax.plot([position - 0.3 * width, position + 0.3 * width], [values.mean()] * 2, color="black", lw=2)


def excursion_by_release(rows: Sequence[Row], release_slots: int, out_dir: Path, lost: int = 0) -> Path:
    releases = releases_by_stores(rows, release_slots)
    kinds = store_kinds(releases)
    fig, ax = plt.subplots(figsize=(max(5, 2.5 * len(kinds) + 2), 4.5))
    groups = [np.array(excursions(releases, k)) for k in kinds]
    _draw_groups(ax, groups, list(range(len(kinds))), 0.6)
    ax.set_xticks(range(len(kinds)), [kind_label(releases, k).replace(" (", "\n(") for k in kinds])
    ax.set_ylabel("altitude excursion [m]")
    ax.set_title(f"Altitude excursion at each release ({_counted(len(rows), lost)})")
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, out_dir / "excursion_by_release.png")


def _value_label(variation: Variation, value) -> str:
    if variation.name == "Wind.W20":
        level = next((name for w20, name in W20_LEVELS if abs(float(value) - w20) < W20_MATCH), None)
        if level is not None:
            return f"{level}\n{float(value):g}"
    return f"{value:g}" if isinstance(value, float) else str(value)


def excursion_against(
    rows: Sequence[Row], variation: Variation, unit: str, release_slots: int, out_dir: Path, lost: int = 0
) -> Path:
    releases = releases_by_stores(rows, release_slots)
    kinds = store_kinds(releases)
    values = sorted({row[variation.name] for row in rows if known(row[variation.name])})
    if variation.numeric:
        positions = [float(v) for v in values]
        gaps = np.diff(positions)
        width = 0.6 * float(gaps.min()) if len(gaps) else max(0.5, 0.3 * abs(positions[0]))
    else:
        positions, width = [float(i) for i in range(len(values))], 0.6
    fig, axes = plt.subplots(
        1, len(kinds), figsize=(max(5, 4.5 * len(kinds)), 4.5), sharey=True, squeeze=False
    )
    for ax, kind in zip(axes[0], kinds):
        of_kind = [r for r in releases if r.stores == kind]
        groups = [np.array([r.excursion for r in of_kind if r.flight[variation.name] == v]) for v in values]
        kept = [(g, p) for g, p in zip(groups, positions) if len(g)]
        _draw_groups(ax, [g for g, _ in kept], [p for _, p in kept], width)
        ax.set_xticks(positions, [_value_label(variation, v) for v in values])
        ax.set_xlabel(f"{variation.name}" + (f" [{unit}]" if unit else ""))
        ax.set_title(kind_label(releases, kind))
        ax.grid(axis="y", alpha=0.3)
    axes[0][0].set_ylabel("altitude excursion [m]")
    fig.suptitle(f"Altitude excursion against {variation.name} ({_counted(len(rows), lost)})")
    return _save(fig, out_dir / f"excursion_vs_{variation.name}.png")


def campaign_plots(rows: Sequence[Row], prepared: PreparedCampaign, out_dir: Path) -> list[Path]:
    """Every plot of the campaign from its rows (runs.parquet's, as dicts); none if no flight ended
    ok, aircraft kept, with a release."""
    ok, lost = flown_and_kept(rows)
    if not releases_by_stores(ok, prepared.release_slots):
        return []
    files = [excursion_by_release(ok, prepared.release_slots, out_dir, lost)]
    for variation in prepared.campaign.variations:
        unit = prepared.units.get(variation.name, "")
        files.append(excursion_against(ok, variation, unit, prepared.release_slots, out_dir, lost))
    return files
