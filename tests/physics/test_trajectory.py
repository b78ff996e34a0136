"""Trajectory core: smoothness (C2), rates that are the derivatives, timing and shape of the mission."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vtol_physics.trajectory import Trajectory, TrajectoryParameters

DEFAULT = Trajectory()
P = TrajectoryParameters()
JUNCTIONS = (0.0, P.takeoff_duration, P.circle_start_time)
POSITIONS = ("x_ref", "y_ref", "z_ref", "psi_ref")
RATES = ("vx_ref", "vy_ref", "vz_ref", "r_ref")


def values(t: float, names=POSITIONS + RATES) -> np.ndarray:
    ref = DEFAULT.at(t)
    return np.array([getattr(ref, n) for n in names])


def test_rates_are_the_time_derivatives_of_the_positions() -> None:
    """Central differences over +-1 ms at 500 times across the flight: the truncation error is
    jerk * dt^2 / 6 < 1e-9, rounding 1e-16 * 30 m / 1 ms = 3e-12, so 1e-7 is a wide bound."""
    dt = 1e-3
    for t in np.linspace(0.01, 299.99, 500):
        slope = (values(t + dt, POSITIONS) - values(t - dt, POSITIONS)) / (2 * dt)
        np.testing.assert_allclose(slope, values(t, RATES), rtol=0, atol=1e-7, err_msg=f"t = {t}")


@pytest.mark.parametrize("t", JUNCTIONS)
def test_position_velocity_and_acceleration_are_continuous_at_the_phase_junctions(t: float) -> None:
    """C2: position and velocity agree across each junction to rounding, and the one-sided
    accelerations (differences of the velocity over 1 ms on each side) agree to jerk * 1 ms < 1e-4
    m/s^2; a C1-only join (cubic smoothstep) would jump by 6 * 10 m / (20 s)^2 = 0.15 m/s^2 at take-off."""
    eps, dt = 1e-9, 1e-3
    np.testing.assert_allclose(values(t + eps), values(t - eps), rtol=0, atol=1e-7)
    left = (values(t - eps, RATES) - values(t - dt, RATES)) / dt
    right = (values(t + dt, RATES) - values(t + eps, RATES)) / dt
    np.testing.assert_allclose(left, right, rtol=0, atol=1e-4)


def test_vertical_take_off_from_the_origin() -> None:
    heights = [DEFAULT.at(t) for t in np.linspace(0.0, P.takeoff_duration, 201)]
    assert all(r.x_ref == 0.0 and r.y_ref == 0.0 and r.psi_ref == 0.0 for r in heights)
    z = np.array([r.z_ref for r in heights])
    assert z[0] == 0.0 and z[-1] == pytest.approx(P.takeoff_altitude, abs=1e-12)
    assert np.all(np.diff(z) > 0.0)


def test_the_100_s_release_of_the_staggered_flight_happens_during_the_ascent() -> None:
    """Section II: one store goes during the ascent. At 100 s, halfway through the climb, the
    smoothstep is exactly 1/2: z = (10 + 30) / 2 m, still climbing."""
    ref = DEFAULT.at(100.0)
    assert ref.z_ref == pytest.approx(0.5 * (P.takeoff_altitude + P.altitude), abs=1e-12)
    assert ref.vz_ref > 0.2


def test_on_the_circle_from_180_s_at_fixed_altitude_radius_and_speed() -> None:
    """From circle_start_time on: radius 30 m, altitude 30 m, speed 2 pi R / T (tolerance 1e-9, rounding);
    before it the reference is still inside the circle and below its altitude."""
    speed = 2 * math.pi * P.radius / P.circle_period
    for t in np.linspace(P.circle_start_time, 300.0, 121):
        ref = DEFAULT.at(t)
        assert math.hypot(ref.x_ref, ref.y_ref) == pytest.approx(P.radius, abs=1e-9)
        assert (ref.z_ref, ref.vz_ref) == (P.altitude, 0.0)
        assert math.hypot(ref.vx_ref, ref.vy_ref) == pytest.approx(speed, abs=1e-9)
    ref = DEFAULT.at(170.0)
    assert math.hypot(ref.x_ref, ref.y_ref) < P.radius and ref.z_ref < P.altitude


def test_the_last_120_s_fly_exactly_one_lap() -> None:
    np.testing.assert_allclose(
        values(300.0, ("x_ref", "y_ref", "z_ref")),
        values(180.0, ("x_ref", "y_ref", "z_ref")),
        rtol=0,
        atol=1e-9,
    )
    assert DEFAULT.at(300.0).psi_ref - DEFAULT.at(180.0).psi_ref == pytest.approx(2 * math.pi, abs=1e-12)


def test_heading_is_the_direction_of_flight_on_the_circle_or_fixed() -> None:
    for t in np.linspace(P.circle_start_time, 300.0, 25):
        ref = DEFAULT.at(t)
        course = math.atan2(ref.vy_ref, ref.vx_ref)
        assert math.remainder(ref.psi_ref - course, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    fixed = Trajectory(TrajectoryParameters(heading_along_path=False))
    assert all(fixed.at(t).psi_ref == 0.0 and fixed.at(t).r_ref == 0.0 for t in (0.0, 50.0, 200.0))


def test_a_reference_rests_on_the_ground_before_the_start() -> None:
    assert np.all(values(-5.0) == 0.0)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"takeoff_duration": 0.0}, "takeoff_duration must be > 0 s"),
        ({"circle_start_time": 10.0}, "circle_start_time"),
        ({"radius": -1.0}, "radius must be >= 0 m"),
        ({"altitude": math.nan}, "altitude must be finite"),
    ],
)
def test_bad_parameters_are_refused_with_their_name(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        TrajectoryParameters(**change)
