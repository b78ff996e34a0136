"""Lost flights (issue 26): the envelope rules of study/envelope.py on flights made up to cross each
one at a known time, the summary they give (no figures after the loss), and the command's exit code
and summary line on the flight the issue reported (the trim switched off: the aircraft goes down)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from vtol_cosim.cli import main
from vtol_cosim.errors import EXIT_FLIGHT_LOST, ConfigurationError
from vtol_cosim.outputs.recorders import Result
from vtol_cosim.plan.resolve import EventTime
from vtol_cosim.study.envelope import DEFAULT_LIMITS, Envelope, find_loss
from vtol_cosim.study.summary import LOST, OK, summarize

STEP = 0.01


def flight(stop: float = 60.0, **changes) -> dict[str, np.ndarray]:
    """A calm flight: climb to 10 m in 10 s, hold; rotors at 9 rad/s, level. `changes` replace columns."""
    t = np.arange(round(stop / STEP) + 1) * STEP
    z_ref = np.minimum(t, 10.0)
    columns = {
        "time": t,
        "Plant.x": np.zeros_like(t),
        "Plant.y": np.zeros_like(t),
        "Plant.z": z_ref + 0.01 * np.sin(t),
        "Trajectory.x_ref": np.zeros_like(t),
        "Trajectory.y_ref": np.zeros_like(t),
        "Trajectory.z_ref": z_ref,
        "Plant.phi": np.zeros_like(t),
        "Plant.theta": np.zeros_like(t),
        "Plant.psi": np.zeros_like(t),
        "PayloadRelease.mass": np.where(t < 30.0, 40.0, 36.0),
        **{f"Controller.omega{k}": np.full_like(t, 9.0) for k in range(1, 5)},
    }
    columns["Plant.z"][0] = 0.0
    columns.update({name: make(t) for name, make in changes.items()})
    return columns


def result_of(columns: dict[str, np.ndarray]) -> Result:
    names = tuple(n for n in columns if n != "time")
    return Result(columns["time"], names, np.column_stack([columns[n] for n in names]))


def loss(**changes):
    return find_loss(result_of(flight(**changes)), DEFAULT_LIMITS)


def test_a_calm_flight_is_not_lost_and_standing_on_the_ground_before_take_off_is_no_loss():
    assert loss() is None
    assert loss(**{"Plant.z": lambda t: np.where(t < 5.0, 0.0, np.minimum(t - 5.0, 10.0))}) is None


def test_touching_the_ground_after_take_off_is_a_loss_at_the_contact():
    found = loss(**{"Plant.z": lambda t: np.where(t < 40.0, np.minimum(t, 10.0), np.maximum(50.0 - t, 0.0))})
    assert found.cause == "ground contact" and found.time == pytest.approx(50.0, abs=STEP)


def test_a_landing_the_trajectory_asks_for_is_no_loss():
    down = {
        name: (lambda t: np.clip(np.minimum(t, 10.0) - np.maximum(t - 40.0, 0.0), 0.0, None))
        for name in ("Plant.z", "Trajectory.z_ref")
    }
    assert loss(**down) is None


@pytest.mark.parametrize("column, word", [("Plant.phi", "roll"), ("Plant.theta", "pitch")])
def test_an_attitude_past_the_controllers_tilt_limit_is_a_loss(column, word):
    limit = math.radians(30.0)
    found = loss(**{column: lambda t: -0.02 * np.maximum(t - 20.0, 0.0)})  # -0.02 rad/s from 20 s
    assert word in found.cause
    crossing = 20.0 + limit / 0.02
    assert crossing + 1.0 <= found.time < crossing + 1.0 + STEP + 1e-9  # held for attitude_time, 1 s
    assert loss(**{column: lambda t: np.full_like(t, 0.99 * limit)}) is None
    gust = {column: lambda t: np.where((t > 30.0) & (t < 30.9), 1.2 * limit, 0.0)}  # past it for 0.9 s
    assert loss(**gust) is None


def test_leaving_the_altitude_band_is_a_loss():
    found = loss(**{"Plant.z": lambda t: np.minimum(t, 10.0) + np.where(t > 30.0, 0.5 * (t - 30.0), 0.0)})
    assert "altitude" in found.cause and found.time == pytest.approx(50.0, abs=STEP)


def test_a_rotor_saturated_for_the_saturation_time_is_lost_then_and_a_shorter_saturation_is_not():
    held = loss(**{"Controller.omega3": lambda t: np.where((t >= 20.0) & (t < 30.0), 13.0, 9.0)})
    assert "rotor 3 at its maximum" in held.cause and held.time == pytest.approx(22.0, abs=STEP)
    brief = {"Controller.omega1": lambda t: np.where((t >= 20.0) & (t < 21.5), 0.0, 9.0)}
    assert loss(**brief) is None


def test_the_first_crossing_decides_and_the_limits_are_parameters():
    columns = flight(**{"Plant.phi": lambda t: np.where(t > 40.0, 0.6, 0.0)})
    columns["Plant.z"] = np.where(columns["time"] > 45.0, 0.0, columns["Plant.z"])
    result = result_of(columns)
    assert "roll" in find_loss(result, DEFAULT_LIMITS).cause
    from dataclasses import replace

    assert find_loss(result, replace(DEFAULT_LIMITS, attitude_limit=0.7)).cause == "ground contact"


def test_a_rotor_held_beyond_a_limit_is_saturated_too():
    """A limit below the rotors' speed (omega_max 5 while they spin at 9) is saturation from the
    start, not never (the bound is a floor or ceiling, not a value to hit exactly)."""
    from dataclasses import replace

    above = find_loss(result_of(flight()), replace(DEFAULT_LIMITS, omega_max=5.0))
    assert "rotor 1 at its maximum 5" in above.cause and above.time == pytest.approx(2.0, abs=STEP)
    below = find_loss(result_of(flight()), replace(DEFAULT_LIMITS, omega_min=12.0))
    assert "rotor 1 at its minimum 12" in below.cause and below.time == pytest.approx(2.0, abs=STEP)


def test_inconsistent_or_repeated_limits_are_refused_naming_them(tmp_path, capsys):
    with pytest.raises(ConfigurationError, match="--envelope omega_max: omega_max is given twice"):
        Envelope.parse(["omega_max=5", "altitude_band=3", "omega_max=6"])
    assert main(["run", "calm", "--stop", "0.1", "--out", str(tmp_path / "o"), "--envelope", "omega_max=5",
                 "--envelope", "omega_min=20"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "omega_min 20 rad/s is not below omega_max 5 rad/s" in err, err
    assert (
        main(["run", "calm", "--stop", "0.1", "--out", str(tmp_path / "o"), "--envelope", "omega_min=20"])
        == 2
    )
    assert "is not below omega_max" in capsys.readouterr().err and not (tmp_path / "o").exists()


def test_envelope_items_are_checked():
    assert Envelope.parse(["attitude_limit=0.6", "altitude_band=15"]) == Envelope(
        attitude_limit=0.6, altitude_band=15.0
    )
    for bad in ("attitude=1", "altitude_band", "altitude_band=-1", "altitude_band=nan", "altitude_band=1_0"):
        with pytest.raises(ConfigurationError, match="--envelope"):
            Envelope.parse([bad])


def _summary(columns):
    events = (
        EventTime(30.0, "PayloadRelease", "t_release_right"),
        EventTime(50.0, "PayloadRelease", "t_release_left"),
    )
    common = dict(scenario="s", algorithm="jacobi", step_size=STEP, stop_time=60.0, wall_time=1.0)
    return summarize(result_of(columns), events, **common)


def test_a_lost_flight_has_no_figures_after_the_loss():
    crash = {"Plant.z": lambda t: np.where(t < 35.0, np.minimum(t, 10.0), np.maximum(45.0 - t, 0.0))}
    summary = _summary(flight(**crash))
    assert summary.outcome == LOST and summary.loss_time == pytest.approx(45.0, abs=STEP)
    first, second = summary.releases
    assert first.recovered is False and first.recovery_time is None  # its window ends at the loss
    assert first.lowest_altitude == pytest.approx(0.0, abs=0.02)
    assert second.time == 50.0 and second.mass_before == 36.0
    assert all(
        getattr(second, name) is None for name in ("excursion", "recovery_time", "recovered", "peak_roll")
    )
    record = json.loads(summary.to_json())
    assert record["outcome"] == "lost" and record["releases"][1]["excursion"] is None
    assert _summary(flight()).outcome == OK


def test_the_reported_flight_is_lost_and_the_command_says_so(tmp_path, capsys):
    """`run physical --set Controller.com_feedforward=false`: over before 110 s (the issue saw the
    aircraft on the ground at 107 s and an exit 0)."""
    out = tmp_path / "lost"
    code = main(
        ["run", "physical", "--set", "Controller.com_feedforward=false", "--stop", "210", "--out", str(out)]
    )
    assert code == EXIT_FLIGHT_LOST == 4
    lines = capsys.readouterr().out.splitlines()
    assert "aircraft LOST at t = " in lines[0]
    assert "after the loss of the aircraft: not measured" in lines[2]
    record = json.loads((out / "summary.json").read_text())
    assert record["outcome"] == "lost" and 100.0 < record["loss_time"] < 108.0
    assert record["loss_time"] < record["ground_contact_time"] < 110.0  # the issue: on the ground at ~107 s
    assert record["releases"][0]["recovered"] is False and record["releases"][1]["recovery_time"] is None


def test_a_campaign_row_carries_the_outcome_and_its_figures_leave_the_lost_flight_out(tmp_path, capsys):
    import pandas as pd

    out = tmp_path / "camp"
    argv = ["campaign", "physical", "--runs", "1", "--vary", "Controller.com_feedforward=true,false"]
    assert main([*argv, "--stop", "110", "--workers", "1", "--out", str(out)]) == 0
    rows = pd.read_parquet(out / "runs.parquet").set_index("Controller.com_feedforward")
    assert list(rows["status"]) == ["ok", "ok"]
    assert rows.loc["false", "outcome"] == "lost" and rows.loc["true", "outcome"] == "ok"
    cause = rows.loc["false", "loss_cause"]
    assert 100.0 < rows.loc["false", "loss_time"] < 108.0 and ("pitch" in cause or "roll" in cause)
    assert pd.isna(rows.loc["true", "loss_time"])
    printed = capsys.readouterr().out
    assert "1 lost flight (outcome lost in runs.parquet) left out" in printed
    kept = rows.loc["true", "release1_excursion"]
    assert f"mean {kept:.3f} m, min {kept:.3f}, max {kept:.3f} over 1 flight" in printed
