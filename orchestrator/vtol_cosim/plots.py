"""PNG plots of a flight, after the study's figures (matplotlib, Agg backend: no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from .observers import Result
from .summary import FlightSummary

ZOOM_BEFORE, ZOOM_AFTER = 10.0, 50.0


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trajectory_3d(result: Result, path: Path, title: str) -> Path:
    """Fig. 5: desired and actual trajectory in 3-D."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(
        result["Trajectory.x_ref"],
        result["Trajectory.y_ref"],
        result["Trajectory.z_ref"],
        "--",
        color="tab:red",
        label="desired",
    )
    ax.plot(result["Plant.x"], result["Plant.y"], result["Plant.z"], color="tab:blue", label="actual")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_title(title)
    ax.legend()
    return _save(fig, path)


def altitude(result: Result, summary: FlightSummary, path: Path, title: str) -> Path:
    """Figs. 6-7: altitude and its reference, with a zoom at each release."""
    releases = summary.releases
    fig = plt.figure(figsize=(10, 7 if releases else 4))
    grid = fig.add_gridspec(2 if releases else 1, max(1, len(releases)))
    ax = fig.add_subplot(grid[0, :])
    t = result.time
    ax.plot(t, result["Trajectory.z_ref"], "--", color="tab:red", label="desired z_ref")
    ax.plot(t, result["Plant.z"], color="tab:blue", label="actual z")
    for r in releases:
        ax.axvline(r.time, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("altitude [m]")
    ax.set_title(title)
    ax.legend(loc="lower right")
    for k, r in enumerate(releases):
        zoom = fig.add_subplot(grid[1, k])
        near = (t >= r.time - ZOOM_BEFORE) & (t <= r.time + ZOOM_AFTER)
        zoom.plot(t[near], result["Trajectory.z_ref"][near], "--", color="tab:red")
        zoom.plot(t[near], result["Plant.z"][near], color="tab:blue")
        zoom.axvline(r.time, color="grey", lw=0.8, ls=":")
        zoom.set_title(
            f"release of {', '.join(s.removeprefix('t_release_') for s in r.stores)} at {r.time:g} s:"
            f" {r.excursion:.2f} m, recovery {r.recovery_time:.0f} s",
            fontsize=9,
        )
        zoom.set_xlabel("time [s]")
        zoom.set_ylabel("altitude [m]")
    return _save(fig, path)


ATTITUDE_ZOOM_BEFORE, ATTITUDE_ZOOM_AFTER = 2.0, 10.0


def _attitude_zooms(fig, grid, result: Result, summary: FlightSummary) -> None:
    """One panel per release in the grid's last row: roll and pitch from 2 s before to 10 s after,
    so that the response to the release (mrad in the paper's model) is visible."""
    t = result.time
    for k, r in enumerate(summary.releases):
        zoom = fig.add_subplot(grid[-1, k])
        near = (t >= r.time - ATTITUDE_ZOOM_BEFORE) & (t <= r.time + ATTITUDE_ZOOM_AFTER)
        for name, label in (("phi", "roll"), ("theta", "pitch")):
            zoom.plot(t[near], np.degrees(result[f"Plant.{name}"][near]), label=label)
        zoom.axvline(r.time, color="grey", lw=0.8, ls=":")
        stores = ", ".join(s.removeprefix("t_release_") for s in r.stores)
        zoom.set_title(f"{stores} store at {r.time:g} s; max |roll| in its window "
                       f"{np.degrees(r.peak_roll):.2f} deg", fontsize=9)
        zoom.set_xlabel("time [s]")
        zoom.set_ylabel("angle [deg]")
        zoom.legend(fontsize=8, loc="upper left")


def attitude(result: Result, path: Path, title: str, summary: FlightSummary | None = None) -> Path:
    """Fig. 8: roll, pitch and yaw; with a summary, a zoom on roll and pitch at each release."""
    releases = summary.releases if summary is not None else ()
    fig = plt.figure(figsize=(9, 10 if releases else 7))
    grid = fig.add_gridspec(4 if releases else 3, max(1, len(releases)))
    axes = [fig.add_subplot(grid[0, :])]
    axes += [fig.add_subplot(grid[row, :], sharex=axes[0]) for row in (1, 2)]
    if releases:
        _attitude_zooms(fig, grid, result, summary)
    for ax, name, label in zip(axes, ("phi", "theta", "psi"), ("roll phi", "pitch theta", "yaw psi")):
        ax.plot(result.time, np.degrees(result[f"Plant.{name}"]), color="tab:blue", label=label)
        if name == "psi" and "Trajectory.psi_ref" in result:
            ax.plot(
                result.time, np.degrees(result["Trajectory.psi_ref"]), "--", color="tab:red", label="psi_ref"
            )
        ax.set_ylabel(f"{label} [deg]")
        ax.legend(loc="upper left")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return _save(fig, path)


def wind(result: Result, path: Path, title: str) -> Path:
    """Fig. 3: the wind components the plant felt."""
    fig, ax = plt.subplots(figsize=(9, 4))
    for axis in "xyz":
        ax.plot(result.time, result[f"Wind.wind_{axis}"], lw=0.8, label=f"wind_{axis}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wind velocity [m/s] (inertial)")
    ax.set_title(title)
    ax.legend()
    return _save(fig, path)


def mass_inertia(result: Result, path: Path, title: str) -> Path:
    """Mass and the six inertia-matrix entries of Eq. 21 over time."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    top.plot(result.time, result["PayloadRelease.mass"], color="tab:blue")
    top.set_ylabel("mass [kg]")
    top.set_title(title)
    for name in ("Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz"):
        bottom.plot(result.time, result[f"PayloadRelease.{name}"], label=name)
    bottom.set_ylabel("inertia entry [kg m$^2$]")
    bottom.set_xlabel("time [s]")
    bottom.legend(ncol=3)
    return _save(fig, path)


def flight_plots(result: Result, summary: FlightSummary, out_dir: Path) -> list[Path]:
    """Every plot of a flight into `out_dir`, for the columns it has."""
    name = summary.scenario
    paths = [
        trajectory_3d(result, out_dir / "trajectory_3d.png", f"{name}: desired and actual trajectory"),
        altitude(result, summary, out_dir / "altitude.png", f"{name}: altitude"),
        attitude(result, out_dir / "attitude.png", f"{name}: roll, pitch and yaw", summary),
    ]
    if "Wind.wind_x" in result:
        paths.append(wind(result, out_dir / "wind.png", f"{name}: wind components"))
    if "PayloadRelease.mass" in result:
        paths.append(mass_inertia(result, out_dir / "mass_inertia.png", f"{name}: mass and inertia"))
    return paths
