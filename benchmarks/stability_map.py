"""Stability map of an asymmetric release: where the aircraft is lost, with and without the trim.

    python benchmarks/stability_map.py --out camp/stability            # the map of docs/release-stability.md
    python benchmarks/stability_map.py --offsets 0,8 --times 30 --out /tmp/map   # a quick look (4 flights)

One `vtol-cosim campaign physical` (stores from their geometry, CoM shift, air-relative drag, wind at the
default W20 and seed), one flight per combination of: the right store's lateral pylon position
`PayloadRelease.store_y`, set so that the CoM moves by the given lateral offset when it goes
(`store_x = 0`: a purely lateral shift); its release time `PayloadRelease.t_release_right` (the left
store stays on: its release is past the stop time); `Controller.com_feedforward` true (release-aware
trim) and false (the paper's controller). A flight is **lost** when it leaves its flight envelope
(runs.parquet's `outcome`: |roll| or |pitch| past the Controller's tilt_max, 0.524 rad, ground
contact, ...: docs/orchestrator.md); the table says **ground** for a lost flight that hit the
ground within the flight (`ground_contact_time`).
Flights stop STOP_AFTER seconds after the last release time: short flights, to keep
the campaign small on a shared 2-core machine. Prints the markdown table; writes the figure.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from vtol_cosim.campaign.run import prepare_campaign, run_campaign
from vtol_cosim.campaign.runner import LocalPool
from vtol_cosim.campaign.spec import Variation
from vtol_physics.stores import PayloadReleaseParameters, Stores

LOST_ROLL = 0.5  # rad: the top of the figure's colour scale (a lost flight's cell says "lost")
STOP_AFTER = 30.0  # s after the last release time
OFFSET, TIME, TRIM = "PayloadRelease.store_y", "PayloadRelease.t_release_right", "Controller.com_feedforward"


def lateral_shift(store_y: float) -> float:
    """CoM shift to the left [m] when the right store goes, pylons at +-store_y [m], store_x = 0."""
    params = PayloadReleaseParameters(from_geometry=True, store_x=0.0, store_y=store_y)
    return Stores(params).phase(True, False).com_y


def pylon_for_offset(offset: float) -> float:
    """store_y [m] that moves the CoM by `offset` [m] to the left when the right store goes."""
    return offset / lateral_shift(1.0)  # the shift is linear in store_y: m store_y / (m_uav + m)


def fly(offsets_cm: list[float], times: list[float], out: Path, workers: int) -> pd.DataFrame:
    variations = (
        Variation("PayloadRelease", "store_x", ("0",)),
        Variation(
            "PayloadRelease", "store_y", tuple(repr(round(pylon_for_offset(c / 100), 6)) for c in offsets_cm)
        ),
        Variation("PayloadRelease", "t_release_right", tuple(repr(t) for t in times)),
        Variation("Controller", "com_feedforward", ("true", "false")),
    )
    prepared = prepare_campaign("physical", 1, variations=variations, stop_time=max(times) + STOP_AFTER)
    result = run_campaign(prepared, out, LocalPool(workers), say=print, plots=False)
    table = result.table.to_pandas()
    table["offset_cm"] = [round(100 * lateral_shift(y), 3) for y in table[OFFSET]]
    table["ground"] = table["ground_contact_time"].notna()
    table["lost"] = table["outcome"] == "lost"
    return table


def markdown(table: pd.DataFrame) -> str:
    lines = [
        "| lateral CoM offset [cm] | "
        + " | ".join(
            f"{t:g} s: {'trim' if trim == 'true' else 'paper'}"
            for trim in ("true", "false")
            for t in sorted(table[TIME].unique())
        )
        + " |"
    ]
    lines.append("|---" * (1 + 2 * table[TIME].nunique()) + "|")
    for offset, rows in table.groupby("offset_cm"):
        cells = []
        for trim in ("true", "false"):
            for t in sorted(table[TIME].unique()):
                row = rows[(rows[TIME] == t) & (rows[TRIM] == trim)].iloc[0]
                roll = row["release1_peak_roll"]
                verdict = "**ground**" if row["ground"] else "**lost**"
                cells.append(verdict if row["lost"] else f"{roll:.3f}")
        lines.append(f"| {offset:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def figure(table: pd.DataFrame, path: Path) -> None:
    """Two maps, offset across and release time up: each cell the peak roll, lost cells marked."""
    offsets, times = sorted(table["offset_cm"].unique()), sorted(table[TIME].unique())
    fig, axes = plt.subplots(1, 2, figsize=(12, 1.4 + 0.6 * len(times)), sharey=True)
    norm = matplotlib.colors.LogNorm(vmin=3e-3, vmax=LOST_ROLL)
    for ax, trim, title in zip(axes, ("true", "false"), ("release-aware trim", "paper's controller")):
        rows = table[table[TRIM] == trim]
        roll = rows.pivot(index=TIME, columns="offset_cm", values="release1_peak_roll").loc[times, offsets]
        lost = rows.pivot(index=TIME, columns="offset_cm", values="lost").loc[times, offsets]
        image = ax.imshow(
            np.minimum(roll.to_numpy(), LOST_ROLL), norm=norm, cmap="viridis", aspect="auto", origin="lower"
        )
        for (i, j), gone in np.ndenumerate(lost.to_numpy()):
            ax.text(
                j,
                i,
                "lost" if gone else f"{1000 * roll.iloc[i, j]:.0f}",
                ha="center",
                va="center",
                fontsize=8,
                color="white" if gone or roll.iloc[i, j] < 0.05 else "black",
                weight="bold" if gone else None,
            )
            if gone:
                ax.add_patch(plt.Rectangle((j - 0.5, i - 0.5), 1, 1, color="tab:red", alpha=0.85))
        ax.set_xticks(range(len(offsets)), [f"{o:g}" for o in offsets])
        ax.set_yticks(range(len(times)), [f"{t:g}" for t in times])
        ax.set_xlabel("lateral CoM offset after the release [cm]")
        ax.set_title(f"{title} (cells: peak |roll| in mrad)")
    axes[0].set_ylabel("release time [s]")
    fig.colorbar(image, ax=axes, label="peak |roll| after the release [rad]", shrink=0.9)
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--offsets", default="0,1,2,3,4,5,6,8,10,12,15", help="lateral CoM offsets [cm]")
    parser.add_argument("--times", default="15,30,60,90", help="release times of the right store [s]")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", type=Path, required=True, help="campaign folder (runs.parquet, the figure)")
    parser.add_argument("--figure", type=Path, help="where to write the PNG (default: OUT/stability_map.png)")
    args = parser.parse_args()
    table = fly(
        [float(v) for v in args.offsets.split(",")],
        [float(v) for v in args.times.split(",")],
        args.out,
        args.workers,
    )
    figure(table, args.figure or args.out / "stability_map.png")
    print(markdown(table))
    lost, ground = int(table["lost"].sum()), int(table["ground"].sum())
    print(
        f"\n{len(table)} flights, {lost} lost ({ground} on the ground); "
        f"flight wall times sum to {table['wall_time'].sum():.0f} s"
    )


if __name__ == "__main__":
    main()
