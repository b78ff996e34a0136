"""The flight plots: what each shows (issue 16's findings), that the fixed layout clips and overlaps
nothing, and that the plot process draws the very pixels the plain in-process drawing does."""

from __future__ import annotations

import os

import numpy as np
import pytest
from PIL import Image
from vtol_cosim.study import plots
from vtol_cosim.study.plot_process import PlotProcess
from vtol_cosim.study.plots import FlightData, ReleaseMark

STEP, STOP = 0.01, 300.0


def synthetic_flight(releases=(100.0, 200.0)) -> FlightData:
    """A 300 s flight shaped like ours: climb, spiral out to a 30 m circle, a bump after each release,
    seeded turbulence, the mass and inertia stepping down at each release."""
    t = np.arange(round(STOP / STEP) + 1) * STEP
    rng = np.random.default_rng(7)
    climb = 10.0 * (1 - np.cos(np.pi * np.minimum(t, 20) / 20)) / 2
    z_ref = np.minimum(30.0, climb + np.maximum(t - 20, 0) / 8)
    radius = np.minimum(30.0, np.maximum(t - 30, 0) / 5)
    x_ref, y_ref = radius * np.cos(t / 25), radius * np.sin(t / 25)
    bump = np.zeros_like(t) + sum(
        np.where(t > r, 0.8 * np.exp(-(t - r) / 8) * np.sin((t - r) / 4), 0.0) for r in releases
    )
    stores = np.zeros_like(t) + sum((t >= r).astype(float) for r in releases)
    columns = {
        "Trajectory.x_ref": x_ref,
        "Trajectory.y_ref": y_ref,
        "Trajectory.z_ref": z_ref,
        "Trajectory.psi_ref": np.zeros_like(t),
        "Plant.x": x_ref + 0.2 * np.sin(t / 3),
        "Plant.y": y_ref - 0.2 * np.cos(t / 3),
        "Plant.z": z_ref + bump,
        "Plant.phi": 0.01 * np.sin(t / 2),
        "Plant.theta": 0.02 * np.cos(t / 5),
        "Plant.psi": 0.005 * np.sin(t),
        "Wind.wind_x": np.cumsum(rng.normal(0, 0.05, t.size)),
        "Wind.wind_y": rng.normal(0, 0.5, t.size),
        "Wind.wind_z": rng.normal(0, 0.2, t.size),
        "PayloadRelease.mass": 40.47 - 4.0 * stores,
        "PayloadRelease.Ixx": 12.5 - 2.1 * stores,
        "PayloadRelease.Iyy": 1.7 - 0.25 * stores,
        "PayloadRelease.Izz": 14.1 - 2.3 * stores,
        "PayloadRelease.Ixy": np.zeros_like(t),
        "PayloadRelease.Ixz": 0.09 - 0.03 * stores,
        "PayloadRelease.Iyz": 0.34 * (stores == 1),
    }
    marks = tuple(
        ReleaseMark(
            r,
            {
                "altitude": f"release of store {k} at {r:g} s: 0.80 m, recovery 22 s",
                "attitude": f"store {k} at {r:g} s",
            },
        )
        for k, r in enumerate(releases)
    )
    return FlightData("synthetic", t, columns, marks)


@pytest.fixture
def figures(monkeypatch):
    """Every figure the plot functions make, drawn but not written."""
    made = {}

    def keep(figure, path):
        figure.canvas.draw()
        made[path.name] = figure
        return path

    monkeypatch.setattr(plots, "save_png", keep)
    return made


def test_the_products_of_inertia_have_their_own_axis(figures, tmp_path):
    plots.flight_plots(synthetic_flight(), tmp_path)
    mass, moments, products = figures["mass_inertia.png"].axes
    assert [line.get_label() for line in products.get_lines()] == ["Ixy", "Ixz", "Iyz"]
    assert "minus product of inertia" in products.get_ylabel()  # what the FMU outputs as Ixy, Ixz, Iyz
    low, high = products.get_ylim()
    assert -0.05 < low < 0 and 0.34 < high < 0.4  # scaled to 0..0.34 kg m^2, not to the moments' 0..14
    assert moments.get_ylim()[1] > 14


def test_every_altitude_zoom_has_a_legend(figures, tmp_path):
    plots.flight_plots(synthetic_flight(), tmp_path)
    main, *zooms = figures["altitude.png"].axes
    assert len(zooms) == 2
    for zoom in [main, *zooms]:
        names = [t.get_text() for t in zoom.get_legend().get_texts()]
        assert names[:2] == ["desired z_ref", "actual z"]


def test_no_zoom_legend_lies_over_a_curve(figures, tmp_path):
    """The issue saw legends over the curves: each zoom keeps its top free for the legend."""
    plots.flight_plots(synthetic_flight(), tmp_path)
    _, *zooms = figures["altitude.png"].axes
    for zoom in zooms + figures["attitude.png"].axes[3:]:
        legend = zoom.get_legend().get_window_extent()
        for line in zoom.get_lines()[
            :2
        ]:  # z_ref and z (the release line is vertical, under the legend's gap)
            points = zoom.transData.transform(np.column_stack(line.get_data()))
            assert not any(legend.contains(x, y) for x, y in points)


def test_an_attitude_zoom_quotes_the_peak_roll_it_shows(figures, tmp_path):
    """Not the peak of the release's 100 s window: a peak 30 s after the release is not in a 10 s zoom."""
    data = synthetic_flight()
    data.columns["Plant.phi"] = np.where(np.abs(data.time - 130.0) < 0.5, 0.5, data["Plant.phi"])
    plots.flight_plots(data, tmp_path)
    *_, first, second = figures["attitude.png"].axes
    near = (data.time >= 100.0) & (data.time <= 110.0)
    shown = np.degrees(np.abs(data["Plant.phi"][near])).max()
    assert f"max |roll| in this zoom {shown:.2f} deg" in first.get_title()
    assert "28.65" not in first.get_title()


def test_a_lost_flight_is_marked_where_it_was_lost(figures, tmp_path):
    from dataclasses import replace

    plots.flight_plots(replace(synthetic_flight(), loss_time=150.0), tmp_path)
    main = figures["altitude.png"].axes[0]
    assert "aircraft lost" in [t.get_text() for t in main.get_legend().get_texts()]
    lost = [line for line in main.get_lines() if line.get_label() == "aircraft lost"]
    assert list(lost[0].get_xdata()) == [150.0, 150.0]


def test_angles_are_plotted_in_degrees_and_labelled_so(figures, tmp_path):
    data = synthetic_flight()
    plots.flight_plots(data, tmp_path)
    roll, pitch, yaw, *zooms = figures["attitude.png"].axes
    for ax, name in zip((roll, pitch, yaw), ("phi", "theta", "psi")):
        assert ax.get_ylabel().endswith("[deg]")
        np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), np.degrees(data[f"Plant.{name}"]))
    assert len(zooms) == 2  # roll and pitch at each release, in degrees too
    for zoom, at in zip(zooms, (100.0, 200.0)):
        assert zoom.get_ylabel() == "angle [deg]"
        near = (data.time >= at - 2) & (data.time <= at + 10)
        np.testing.assert_allclose(zoom.get_lines()[0].get_ydata(), np.degrees(data["Plant.phi"][near]))


def test_the_trajectory_has_a_top_view_and_marks_the_releases(figures, tmp_path):
    data = synthetic_flight()
    plots.flight_plots(data, tmp_path)
    space, top = figures["trajectory_3d.png"].axes
    assert space.name == "3d" and top.name == "rectilinear"
    marks = top.get_lines()[-1]
    at = np.searchsorted(data.time, [100.0, 200.0])
    np.testing.assert_array_equal(marks.get_xdata(), data["Plant.x"][at])
    np.testing.assert_array_equal(marks.get_ydata(), data["Plant.y"][at])
    assert len(top.get_lines()[0].get_xdata()) == len(data.time)  # every sample drawn


@pytest.mark.parametrize("releases", [(100.0, 200.0), (200.0,), ()], ids=["two", "one", "none"])
def test_the_fixed_layout_clips_and_overlaps_nothing(figures, tmp_path, releases):
    """What tight_layout was for: every label inside the figure, no label over another's."""
    plots.flight_plots(synthetic_flight(releases), tmp_path)
    for name, figure in figures.items():
        renderer = figure.canvas.get_renderer()
        inside = figure.bbox.padded(1)
        boxes = [ax.get_tightbbox(renderer) for ax in figure.axes] + [
            t.get_window_extent(renderer) for t in figure.texts if t.get_text()
        ]
        for box in boxes:
            assert inside.contains(box.x0, box.y0) and inside.contains(box.x1, box.y1), (name, box)
        for k, a in enumerate(boxes):
            for b in boxes[k + 1 :]:
                assert not a.overlaps(b), (name, a, b)


def test_the_plot_process_draws_the_same_pixels(tmp_path):
    data = synthetic_flight()
    (tmp_path / "here").mkdir()
    (tmp_path / "there").mkdir()
    here = plots.flight_plots(data, tmp_path / "here")
    process = PlotProcess()
    try:
        process.submit(data, tmp_path / "there", fork=True)  # half of them by a fork, where there is one
        there = process.wait()
    finally:
        process.close()
    assert (
        [p.name for p in there]
        == [p.name for p in here]
        == ["trajectory_3d.png", "altitude.png", "attitude.png", "wind.png", "mass_inertia.png"]
    )
    for a, b in zip(here, there):
        pixels_a, pixels_b = np.asarray(Image.open(a)), np.asarray(Image.open(b))
        assert pixels_a.shape == pixels_b.shape and np.array_equal(pixels_a, pixels_b), a.name


def test_a_failing_plot_process_is_one_clear_error(tmp_path):
    process = PlotProcess()
    try:
        process.submit(synthetic_flight(), tmp_path / "no" / "such" / "folder")
        with pytest.raises(
            OSError, match="plots not written: .*trajectory_3d.png: cannot write: No such file"
        ):
            process.wait()
    finally:
        process.close()


def test_a_plot_failing_in_the_fork_is_named_and_the_others_are_written(tmp_path):
    """The fork draws FORKED (wind.png among them) while the plot process draws the rest: a folder in
    the place of wind.png fails there alone, is the reason given, and the other files are written."""
    assert "wind.png" in plots.FORKED and "attitude.png" not in plots.FORKED
    (tmp_path / "wind.png").mkdir()
    process = PlotProcess()
    try:
        process.submit(synthetic_flight(), tmp_path, fork=True)
        with pytest.raises(OSError, match="plots not written: .*wind.png"):
            process.wait()
    finally:
        process.close()
    drawn_before = {"trajectory_3d.png", "altitude.png", "attitude.png"}  # in the order of _plots
    drawn_beside = {"mass_inertia.png"} if len(os.sched_getaffinity(0)) > 1 else set()  # by the parent
    assert {p.name for p in tmp_path.glob("*.png") if p.is_file()} == drawn_before | drawn_beside
