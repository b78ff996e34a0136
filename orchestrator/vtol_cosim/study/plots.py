"""PNG plots of a flight, after the study's figures (matplotlib's Agg canvas: no screen needed).

Fast without dropping a sample (docs/performance.md): figures are made with
`matplotlib.figure.Figure` and a fixed layout (no pyplot, no `tight_layout`, legends at fixed
places instead of "best", which scans every point of every line); Agg's own path simplification
already skips what a pixel cannot show, so every sample is handed to it. They are drawn by the
plot process (plot_process.py, its loop `serve` here): with a second CPU it forks when a flight
arrives, and the fork draws half of the figures (`_drawn_in_two`), while other work leaves a CPU
free.

Angles are plotted in degrees (the axis labels say so); summary.json gives them in radians.
Every PNG is written by `save_png`.
"""

from __future__ import annotations

import json
import os
import pickle
import sys
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vtol_cosim.outputs.files import atomic_file
from vtol_cosim.study.plot_process import Drawing, Plotter

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from vtol_cosim.outputs.recorders import Result
    from vtol_cosim.study.summary import FlightSummary

DPI = 110
LEGEND_ROOM = 0.3  # the top part of a zoom kept free of curves for its legend
ZOOM_BEFORE, ZOOM_AFTER = 10.0, 50.0
ATTITUDE_ZOOM_BEFORE, ATTITUDE_ZOOM_AFTER = 2.0, 10.0
DIAGONAL, OFF_DIAGONAL = ("Ixx", "Iyy", "Izz"), ("Ixy", "Ixz", "Iyz")
PLOTTED = (
    ("Trajectory.x_ref", "Trajectory.y_ref", "Trajectory.z_ref", "Trajectory.psi_ref")
    + ("Plant.x", "Plant.y", "Plant.z", "Plant.phi", "Plant.theta", "Plant.psi")
    + ("Wind.wind_x", "Wind.wind_y", "Wind.wind_z", "PayloadRelease.mass")
    + tuple(f"PayloadRelease.{name}" for name in DIAGONAL + OFF_DIAGONAL)
)


@dataclass(frozen=True)
class ReleaseMark:
    """A release as the plots show it: when, and the captions of its zooms by plot ("altitude",
    "attitude"; the attitude zoom adds the peak roll of the seconds it shows)."""

    time: float
    captions: dict[str, str]


@dataclass(frozen=True)
class FlightData:
    """The columns the plots draw, the releases they mark and when the aircraft was lost (None: it
    was not), small enough to send to `PlotProcess`."""

    scenario: str
    time: np.ndarray
    columns: dict[str, np.ndarray]
    releases: tuple[ReleaseMark, ...]
    loss_time: float | None = None

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns


def _altitude_caption(r, which: str) -> str:  # noqa: ANN001 - a study.summary.Release
    if r.excursion is None:
        return f"release of {which} at {r.time:g} s: after the loss"
    recovery = "lost before recovering" if r.recovery_time is None else f"recovery {r.recovery_time:.0f} s"
    return f"release of {which} at {r.time:g} s: {r.excursion:.2f} m, {recovery}"


def flight_data(result: Result, summary: FlightSummary) -> FlightData:
    columns = {name: np.ascontiguousarray(result[name]) for name in PLOTTED if name in result}

    def stores(r) -> str:
        return ", ".join(s.removeprefix("t_release_") for s in r.stores)

    releases = tuple(
        ReleaseMark(
            r.time,
            {"altitude": _altitude_caption(r, stores(r)), "attitude": f"{stores(r)} store at {r.time:g} s"},
        )
        for r in summary.releases
    )
    return FlightData(
        summary.scenario, np.ascontiguousarray(result.time), columns, releases, summary.loss_time
    )


def _mark_loss(ax, data: FlightData, label: str | None = None) -> None:  # noqa: ANN001 - an Axes
    """A red line where the aircraft was lost (nothing if it was not, or if `ax` does not show it)."""
    if data.loss_time is not None and ax.get_xlim()[0] <= data.loss_time <= ax.get_xlim()[1]:
        ax.axvline(data.loss_time, color="tab:red", lw=1.2, label=label)


def _peak_roll_caption(t: np.ndarray, roll: np.ndarray, at: float) -> str:
    """The peak |roll| over what a zoom shows after the release at `at`, and when it occurs."""
    after = t >= at
    if not after.any():
        return "no point after it"
    peak = int(np.argmax(np.abs(roll[after])))
    value, delay = float(np.degrees(np.abs(roll[after][peak]))), float(t[after][peak] - at)
    return f"max |roll| in this zoom {value:.2f} deg, {delay:.1f} s after"


# -- the plots ----------------------------------------------------------------------------------------
def _figure(width: float, height: float, **margins: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width, height), dpi=DPI)
    FigureCanvasAgg(figure)
    figure.subplots_adjust(**margins)
    return figure


def save_png(figure: Figure, path: Path) -> Path:
    """Write one plot (every PNG of a flight goes through here), as outfiles.atomic_file writes:
    a link planted at `path` is replaced, not followed, and the file is whole or absent."""
    with atomic_file(path) as stream:
        figure.savefig(stream, format="png", dpi=DPI)
    return path


def trajectory_3d(data: FlightData, path: Path, title: str) -> Path:
    """Fig. 5: desired and actual trajectory in 3-D (orthographic), with a top view beside it:
    in 3-D alone, the climb at a release on the circle's near side lands on the spiral behind it."""
    fig = _figure(12, 5.6, left=0.0, right=0.97, bottom=0.1, top=0.9, wspace=0.22)
    fig.suptitle(title)
    space = fig.add_subplot(1, 2, 1, projection="3d", proj_type="ortho")
    top = fig.add_subplot(1, 2, 2)
    desired = (data["Trajectory.x_ref"], data["Trajectory.y_ref"], data["Trajectory.z_ref"])
    actual = (data["Plant.x"], data["Plant.y"], data["Plant.z"])
    at = [int(np.searchsorted(data.time, r.time)) for r in data.releases if r.time <= data.time[-1]]
    for ax, dims in ((space, 3), (top, 2)):
        ax.plot(*desired[:dims], "--", color="tab:red")
        ax.plot(*actual[:dims], color="tab:blue")
        if at:
            ax.plot(*(c[at] for c in actual[:dims]), "o", color="black", ms=5, ls="none")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    space.set_zlabel("z [m]")
    space.set_title("3-D (orthographic)", fontsize=10)
    top.set_aspect("equal", adjustable="datalim")
    top.set_title("seen from above", fontsize=10)
    names = ["desired", "actual"] + (["release"] if at else [])
    top.legend(names, loc="upper right", fontsize=9)
    return save_png(fig, path)


def altitude(data: FlightData, path: Path, title: str) -> Path:
    """Figs. 6-7: altitude and its reference, with a zoom at each release."""
    releases = data.releases
    fig = _figure(
        10,
        7 if releases else 4,
        left=0.08,
        right=0.98,
        bottom=0.08 if releases else 0.13,
        top=0.93 if releases else 0.9,
        hspace=0.35,
        wspace=0.25,
    )
    grid = fig.add_gridspec(2 if releases else 1, max(1, len(releases)))
    ax = fig.add_subplot(grid[0, :])
    t, z_ref, z = data.time, data["Trajectory.z_ref"], data["Plant.z"]
    ax.plot(t, z_ref, "--", color="tab:red", label="desired z_ref")
    ax.plot(t, z, color="tab:blue", label="actual z")
    for r in releases:
        ax.axvline(r.time, color="grey", lw=0.8, ls=":")
    _mark_loss(ax, data, "aircraft lost")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("altitude [m]")
    ax.set_title(title)
    ax.legend(loc="lower right")
    for k, r in enumerate(releases):
        zoom = fig.add_subplot(grid[1, k])
        near = (t >= r.time - ZOOM_BEFORE) & (t <= r.time + ZOOM_AFTER)
        zoom.plot(t[near], z_ref[near], "--", color="tab:red", label="desired z_ref")
        zoom.plot(t[near], z[near], color="tab:blue", label="actual z")
        zoom.axvline(r.time, color="grey", lw=0.8, ls=":", label="release")
        _mark_loss(zoom, data)
        _headroom(zoom, np.concatenate((z_ref[near], z[near])))
        zoom.set_title(r.captions["altitude"], fontsize=9)
        zoom.set_xlabel("time [s]")
        zoom.set_ylabel("altitude [m]")
        zoom.legend(loc="upper right", fontsize=8, ncol=2)
    return save_png(fig, path)


def _headroom(ax, values: np.ndarray) -> None:  # noqa: ANN001 - an Axes
    """Y limits with the top LEGEND_ROOM of a zoom above every curve: the legend goes there, never
    over a curve."""
    low, high = (float(values.min()), float(values.max())) if len(values) else (0.0, 1.0)
    span = max(high - low, 1e-3)
    ax.set_ylim(low - 0.05 * span, high + span * LEGEND_ROOM / (1.0 - LEGEND_ROOM))


def attitude(data: FlightData, path: Path, title: str) -> Path:
    """Fig. 8: roll, pitch and yaw, in degrees; a zoom on roll and pitch at each release, from 2 s
    before to 10 s after, so that the response to the release (mrad in the paper's model) shows."""
    releases = data.releases
    if not releases:
        fig = _figure(9, 7, left=0.1, right=0.98, bottom=0.08, top=0.94, hspace=0.1)
        axes = fig.subplots(3, 1, sharex=True)
    else:
        fig = _figure(9, 10, left=0.1, right=0.98, bottom=0.06, top=0.96)
        rows = fig.add_gridspec(2, 1, height_ratios=(3, 1), hspace=0.22)
        axes = rows[0].subgridspec(3, 1, hspace=0.1).subplots(sharex=True)
        zooms = rows[1].subgridspec(1, len(releases), wspace=0.3).subplots(squeeze=False)[0]
        t = data.time
        for zoom, r in zip(zooms, releases):
            near = (t >= r.time - ATTITUDE_ZOOM_BEFORE) & (t <= r.time + ATTITUDE_ZOOM_AFTER)
            angles = [np.degrees(data[f"Plant.{name}"][near]) for name in ("phi", "theta")]
            for angle, label in zip(angles, ("roll", "pitch")):
                zoom.plot(t[near], angle, label=label)
            zoom.axvline(r.time, color="grey", lw=0.8, ls=":")
            _mark_loss(zoom, data)
            _headroom(zoom, np.concatenate(angles))
            peak = _peak_roll_caption(t[near], data["Plant.phi"][near], r.time)
            zoom.set_title(f"{r.captions['attitude']}\n{peak}", fontsize=9)
            zoom.set_xlabel("time [s]")
            zoom.set_ylabel("angle [deg]")
            zoom.legend(fontsize=8, loc="upper left", ncol=2)
    for ax, name, label in zip(axes, ("phi", "theta", "psi"), ("roll phi", "pitch theta", "yaw psi")):
        ax.plot(data.time, np.degrees(data[f"Plant.{name}"]), color="tab:blue", label=label)
        if name == "psi" and "Trajectory.psi_ref" in data:
            reference = np.degrees(data["Trajectory.psi_ref"])
            ax.plot(data.time, reference, "--", color="tab:red", label="psi_ref")
        ax.set_ylabel(f"{label} [deg]")
        _mark_loss(ax, data, "aircraft lost")
        ax.legend(loc="upper left")
    axes[0].set_title(title)
    axes[-1].set_xlabel("time [s]")
    return save_png(fig, path)


def wind(data: FlightData, path: Path, title: str) -> Path:
    """Fig. 3: the wind components the plant felt."""
    fig = _figure(9, 4, left=0.09, right=0.98, bottom=0.13, top=0.9)
    ax = fig.subplots()
    for axis in "xyz":
        ax.plot(data.time, data[f"Wind.wind_{axis}"], lw=0.8, label=f"wind_{axis}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("wind velocity [m/s] (inertial)")
    ax.set_title(title)
    ax.legend(loc="upper right", ncol=3, fontsize=9)
    return save_png(fig, path)


def mass_inertia(data: FlightData, path: Path, title: str) -> Path:
    """Mass and the inertia-matrix entries of Eq. 21 over time; the off-diagonal entries (what the
    PayloadRelease FMU outputs as Ixy, Ixz, Iyz: minus the products of inertia), two orders of
    magnitude below the moments, on an axis of their own."""
    fig = _figure(9, 8, left=0.1, right=0.98, bottom=0.07, top=0.95, hspace=0.1)
    mass, moments, products = fig.subplots(3, 1, sharex=True)
    mass.plot(data.time, data["PayloadRelease.mass"], color="tab:blue")
    mass.set_ylabel("mass [kg]")
    mass.set_title(title)
    groups = ((moments, DIAGONAL, ("C0", "C1", "C2")), (products, OFF_DIAGONAL, ("C3", "C4", "C5")))
    for ax, names, colors in groups:
        for name, color in zip(names, colors):
            ax.plot(data.time, data[f"PayloadRelease.{name}"], color=color, label=name)
        ax.legend(loc="center left", ncol=3)
    moments.set_ylabel("moment of inertia [kg m$^2$]")
    products.set_ylabel("off-diagonal entry\n(minus product of inertia) [kg m$^2$]")
    products.set_xlabel("time [s]")
    return save_png(fig, path)


def flight_plots(data: FlightData, out_dir: Path) -> list[Path]:
    """Every plot of a flight into `out_dir`, for the columns it has, drawn in this process."""
    return [draw(data, path, title) for draw, path, title in _plots(data, Path(out_dir))]


def _plots(data: FlightData, out_dir: Path) -> list[tuple[Callable[..., Path], Path, str]]:
    name = data.scenario
    plots = [
        (trajectory_3d, out_dir / "trajectory_3d.png", f"{name}: desired and actual trajectory"),
        (altitude, out_dir / "altitude.png", f"{name}: altitude"),
        (attitude, out_dir / "attitude.png", f"{name}: roll, pitch and yaw"),
    ]
    if "Wind.wind_x" in data:
        plots.append((wind, out_dir / "wind.png", f"{name}: wind components"))
    if "PayloadRelease.mass" in data:
        plots.append((mass_inertia, out_dir / "mass_inertia.png", f"{name}: mass and inertia"))
    return plots


# -- two processes ------------------------------------------------------------------------------------
FORKED = ("trajectory_3d.png", "altitude.png", "wind.png")  # about half the drawing time of a flight


def _can_fork() -> bool:
    """Whether `_drawn_in_two` may fork: Linux (where fork is what multiprocessing long defaulted to),
    a second CPU to draw on, and this process single-threaded (a fork copies only the calling thread;
    the plot process runs with one BLAS thread so that numpy starts none)."""
    if not sys.platform.startswith("linux") or len(os.sched_getaffinity(0)) < 2:
        return False
    try:
        return len(os.listdir("/proc/self/task")) == 1
    except OSError:
        return False


def _drawn_in_two(data: FlightData, out_dir: Path, fork: bool) -> list[Path]:
    """Every plot of a flight; with `fork` (and `_can_fork`), `FORKED` drawn by a fork of this process
    and the rest here at the same time: matplotlib is already imported and the data are in memory, so
    the fork starts at once. The same functions draw the same pixels either way. If plots fail, this
    process ends with the error of the first of them (in the order of `_plots`) as its last line on
    stderr, wherever it was drawn."""
    plots = list(enumerate(_plots(data, out_dir)))
    forked = [(k, plot) for k, plot in plots if plot[1].name in FORKED]
    if not (fork and forked and _can_fork()):
        return [draw(data, path, title) for _, (draw, path, title) in plots]
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:  # the fork: draw its share, hand a failure to the parent through the pipe, never return
        status = 1
        try:
            os.close(read_end)
            failure = _first_failure(data, forked)
            os.write(write_end, b"" if failure is None else f"{failure[0]} {failure[1]}".encode())
            status = 0
        finally:
            os._exit(status)
    os.close(write_end)
    try:
        failures: list[tuple[int, str] | None] = [
            _first_failure(data, [plot for plot in plots if plot not in forked])
        ]
    finally:
        with os.fdopen(read_end, "rb") as pipe:
            reported = pipe.read().decode("utf-8", "replace")
        _, status = os.waitpid(pid, 0)
    if reported:
        index, message = reported.split(" ", 1)
        failures.append((int(index), message))
    elif status != 0:
        failures.append((-1, f"the process drawing {', '.join(FORKED)} ended with status {status}"))
    failed = [f for f in failures if f is not None]
    if failed:
        sys.exit(min(failed)[1])  # one line on stderr, exit 1: PlotProcess reads it as the reason
    return [path for _, (_, path, _) in plots]


def _first_failure(data: FlightData, share: list) -> tuple[int, str] | None:
    """Draw the (index, plot) pairs of `share` in turn; the first that fails as (index, its error)."""
    for index, (draw, path, title) in share:
        try:
            draw(data, path, title)
        except Exception as error:  # noqa: BLE001 - reported by _drawn_in_two as the process's last line
            return index, traceback.format_exception_only(error)[-1].strip()
    return None


# -- the plot process's loop -------------------------------------------------------------------------
def serve() -> None:
    """The loop of `PlotProcess`: import matplotlib first, then draw each flight that arrives."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import matplotlib.backends.backend_agg  # noqa: F401 - the imports are what is done ahead of the flight
    import matplotlib.figure  # noqa: F401
    import mpl_toolkits.mplot3d  # noqa: F401

    source = sys.stdin.buffer
    while True:
        try:
            data, out_dir, fork = pickle.load(source)
        except EOFError:
            return
        paths = _drawn_in_two(data, Path(out_dir), fork)
        sys.stdout.write(json.dumps([str(p) for p in paths]) + "\n")
        sys.stdout.flush()


def write_flight_plots(result: Result, summary: FlightSummary, out_dir: Path, plotter: Plotter) -> Drawing:
    """Hand a flight's plots to the plot process of `plotter` (the session's, plot_process.py);
    `.wait()` gives the files."""
    data = flight_data(result, summary)
    return plotter.submit_flight(data, out_dir, tuple(path for _, path, _ in _plots(data, Path(out_dir))))
