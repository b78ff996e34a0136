"""Controller core: allocation, saturation and anti-windup, the yaw wrap, and the linear analysis of
docs/controller-gains.md against closed loops with the Plant core."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal
from vtol_physics.airframe import Airframe, AirframeParameters
from vtol_physics.controller import Controller, ControllerParameters, wrap_angle
from vtol_physics.euler_lagrange import inertia_matrix
from vtol_physics.frames import rotation_matrix
from vtol_physics.rotors import RotorLayout
from vtol_physics.stores import EQ21_BOTH, EQ21_LEFT_ONLY, EQ21_NONE, PayloadReleaseParameters, Stores
from vtol_physics.trajectory import Reference

P = ControllerParameters()
ROTORS = RotorLayout(P.arm_length, P.k_lift, P.k_drag)
HOVER_THRUST = P.mass_nominal * P.g
PHASES = {"both": (40.47, EQ21_BOTH), "one": (36.47, EQ21_LEFT_ONLY), "none": (32.47, EQ21_NONE)}


class State:
    """A Plant state with the controller's input names."""

    def __init__(self, **values: float) -> None:
        for name in ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r"):
            setattr(self, name, values.get(name, 0.0))


def hold(x: float = 0.0, y: float = 0.0, z: float = 10.0, psi: float = 0.0) -> Reference:
    return Reference(x, y, z, psi, 0.0, 0.0, 0.0, 0.0)


# -- allocation -----------------------------------------------------------------------------------
def test_allocation_round_trip_through_the_rotor_model() -> None:
    """Feasible wrenches (seeded draws around hover): rotors.wrench of the allocated speeds gives the
    wrench back to 1e-9 relative, with nothing scaled."""
    controller = Controller()
    generator = np.random.default_rng(4)
    for thrust, tau_x, tau_y, tau_z in zip(
        generator.uniform(300, 500, 50),
        generator.uniform(-20, 20, 50),
        generator.uniform(-20, 20, 50),
        generator.uniform(-3, 3, 50),
    ):
        allocation = controller.allocate(thrust, tau_x, tau_y, tau_z)
        assert (allocation.attitude_scale, allocation.yaw_scale, allocation.thrust) == (1.0, 1.0, thrust)
        np.testing.assert_allclose(
            ROTORS.wrench(*allocation[:4]), (thrust, tau_x, tau_y, tau_z), rtol=1e-9, atol=1e-9 * thrust
        )


def within_limits(speeds) -> bool:
    return all(P.omega_min - 1e-12 <= w <= P.omega_max + 1e-12 for w in speeds)


def test_yaw_is_given_up_first_keeping_thrust_and_roll_pitch_exact() -> None:
    controller = Controller()
    allocation = controller.allocate(HOVER_THRUST, 5.0, -3.0, 80.0)
    assert 0.0 < allocation.yaw_scale < 1.0 and allocation.attitude_scale == 1.0
    speeds = allocation[:4]
    assert within_limits(speeds)
    assert (
        min(abs(w - P.omega_max) for w in speeds) < 1e-9 or min(abs(w - P.omega_min) for w in speeds) < 1e-9
    )
    np.testing.assert_allclose(
        ROTORS.wrench(*speeds), (HOVER_THRUST, 5.0, -3.0, 80.0 * allocation.yaw_scale), rtol=1e-9, atol=1e-9
    )


def test_roll_pitch_torque_beyond_the_speed_range_is_scaled_and_the_thrust_moved_to_fit() -> None:
    controller = Controller()
    allocation = controller.allocate(HOVER_THRUST, 400.0, 100.0, 0.0)
    assert 0.0 < allocation.attitude_scale < 1.0
    speeds = allocation[:4]
    assert within_limits(speeds)
    thrust, tau_x, tau_y, _ = ROTORS.wrench(*speeds)
    assert (tau_x, tau_y) == pytest.approx(
        (400.0 * allocation.attitude_scale, 100.0 * allocation.attitude_scale), rel=1e-9
    )
    assert thrust == pytest.approx(allocation.thrust, rel=1e-9)
    # the whole range is used: the rotors pushing hardest at omega_max, the others at omega_min
    assert max(speeds) == pytest.approx(P.omega_max, rel=1e-12) and min(speeds) == pytest.approx(
        P.omega_min, abs=1e-9
    )


@pytest.mark.parametrize("thrust, speed", [(1e4, P.omega_max), (-50.0, P.omega_min)])
def test_thrust_beyond_the_range_runs_every_rotor_at_its_limit(thrust: float, speed: float) -> None:
    allocation = Controller().allocate(thrust, 0.0, 0.0, 0.0)
    assert allocation[:4] == pytest.approx((speed,) * 4, abs=1e-12)
    assert allocation.thrust == pytest.approx(4 * P.k_lift * speed * speed, abs=1e-9)


# -- anti-windup and limits -------------------------------------------------------------------------
def integrate(controller: Controller, state: State, ref: Reference, steps: int, h: float = 0.01) -> None:
    for n in range(steps):
        controller.update(n * h, h, state, ref)


def test_altitude_integrator_stops_while_the_thrust_is_saturated_in_the_error_direction() -> None:
    """100 m below the reference the thrust demand (25 N/m * 100 m over the hover) is beyond omega_max:
    the integral stays 0; 0.5 m below (thrust within range) it grows by e h per step (to rounding)."""
    saturated = Controller()
    integrate(saturated, State(z=0.0), hold(z=100.0), 100)
    assert saturated.integrals[2] == 0.0
    free = Controller()
    integrate(free, State(z=9.5), hold(z=10.0), 100)
    assert free.integrals[2] == pytest.approx(0.5 * 0.01 * 100, rel=1e-12)


def test_altitude_integrator_runs_when_the_error_points_out_of_the_saturation() -> None:
    """Thrust saturated high by a fast descent (vz = -20 m/s) while 1 m above the reference: the
    integral winds down (error -1 m), which brings the thrust back into range."""
    controller = Controller()
    state, ref = State(z=11.0, vz=-20.0), hold(z=10.0)
    out = controller.update(0.0, 0.01, state, ref)
    assert out.thrust < 110.0 * 20.0  # limited
    assert controller.integrals[2] == pytest.approx(-0.01, rel=1e-12)


def test_tilt_is_limited_and_the_horizontal_integrators_stop_there() -> None:
    """50 m behind the reference the demanded acceleration (25 N/m * 50 m / 40.47 kg = 3.1 g) would tilt
    the thrust 72 deg: the pitch set-point stops at tilt_max and the x integral stays 0."""
    controller = Controller()
    state = State(z=10.0)
    for n in range(50):
        out = controller.update(n * 0.01, 0.01, state, hold(x=50.0))
    assert out.theta_setpoint == pytest.approx(P.tilt_max, rel=1e-12)
    assert controller.integrals[0] == 0.0


def test_thrust_tilts_along_the_demanded_acceleration_at_any_heading() -> None:
    """R(phi_sp, theta_sp, psi) e_z is parallel to (a_x, a_y, g + a_z), a = PID force / mass_nominal
    (Eq. 1 frames; 1e-12)."""
    for psi in (0.0, 0.7, -2.5, 4.0):
        controller = Controller()
        state, ref = State(z=10.0, psi=psi), hold(x=0.4, y=-0.3, z=10.2, psi=psi)
        out = controller.update(0.0, 0.01, state, ref)
        demanded = np.array([P.Kp_t * 0.4, P.Kp_t * -0.3, HOVER_THRUST + P.Kp_t * 0.2]) / P.mass_nominal
        axis = np.array(rotation_matrix(out.phi_setpoint, out.theta_setpoint, psi))[:, 2]
        np.testing.assert_allclose(axis, demanded / np.linalg.norm(demanded), rtol=0, atol=1e-12)


def test_hover_at_the_nominal_mass_needs_equal_rotor_speeds_and_no_torque() -> None:
    out = Controller().update(0.0, 0.01, State(z=10.0), hold())
    hover_speed = math.sqrt(HOVER_THRUST / (4 * P.k_lift))
    assert out[:4] == pytest.approx((hover_speed,) * 4, rel=1e-12)
    assert (out.torque_x, out.torque_y, out.torque_z) == (0.0, 0.0, 0.0)


# -- release-aware trim for an offset centre of mass ---------------------------------------------------
class Offset:
    """PayloadRelease's CoM outputs."""

    def __init__(self, com_x: float, com_y: float) -> None:
        self.com_x, self.com_y = com_x, com_y


def closed_form_split(thrust: float, com_x: float, com_y: float) -> np.ndarray:
    """Rotor thrusts that hold a hover with the CoM at (c_x, c_y) from the rotor-cross centre: sum T,
    no moment about the CoM, no yaw: T_i = T/4 (1 + (c_x x_i + c_y y_i)/d^2), d = l/sqrt(2)."""
    d = ROTORS.half_span
    return np.array([thrust / 4 * (1 + (com_x * x + com_y * y) / d**2) for x, y in ROTORS.positions()])


GEOMETRY = Stores(PayloadReleaseParameters(from_geometry=True))
GEOMETRY_OFFSETS = [
    (GEOMETRY.phase(*a).com_x, GEOMETRY.phase(*a).com_y)
    for a in ((True, False), (False, True), (False, False))
]


@pytest.mark.parametrize("com", [*GEOMETRY_OFFSETS, (0.0, 0.15), (-0.05, -0.1)])
def test_feedforward_trim_at_hover_is_the_closed_form_thrust_split(com: tuple[float, float]) -> None:
    """At rest on the reference, the trimmed allocation gives each rotor the closed-form share (1e-12):
    the rotor moments about the shifted CoM vanish (direct sum of (r_i - c) x F_i), the total is T."""
    out = Controller(ControllerParameters(com_feedforward=True)).update(
        0.0, 0.01, State(z=10.0), hold(), Offset(*com)
    )
    thrusts = P.k_lift * np.array(out[:4]) ** 2
    np.testing.assert_allclose(thrusts, closed_form_split(HOVER_THRUST, *com), rtol=1e-12)
    arms = np.array([(x - com[0], y - com[1], 0.0) for x, y in ROTORS.positions()])
    moment = sum(np.cross(arm, (0.0, 0.0, f)) for arm, f in zip(arms, thrusts))
    np.testing.assert_allclose(moment, 0.0, atol=1e-12 * HOVER_THRUST)
    assert (out.torque_x, out.torque_y) == pytest.approx((com[1] * HOVER_THRUST, -com[0] * HOVER_THRUST))


@pytest.mark.parametrize("com", GEOMETRY_OFFSETS)
def test_trimmed_hover_puts_no_moment_on_the_plant_with_the_shifted_com(com: tuple[float, float]) -> None:
    """The Plant core with the CoM offset input: the trimmed speeds give no angular acceleration
    (1e-12 rad/s^2) and the untrimmed ones the moment c x T (the paper's controller: -c_y T in roll)."""
    state = State(z=10.0)
    plant = Airframe(AirframeParameters(z0=10.0))
    mass, inertia = 36.47, EQ21_LEFT_ONLY
    for feedforward in (True, False):
        out = Controller(ControllerParameters(com_feedforward=feedforward)).update(
            0.0, 0.01, state, hold(), Offset(*com)
        )
        acc = plant.accelerations(omega=out[:4], mass=mass, inertia=inertia, com=(*com, 0.0))
        expected = np.linalg.solve(
            np.array(inertia_matrix(inertia)), [-com[1] * HOVER_THRUST, com[0] * HOVER_THRUST, 0.0]
        )
        np.testing.assert_allclose(
            (acc.p_dot, acc.q_dot, acc.r_dot), 0.0 if feedforward else expected, rtol=1e-12, atol=1e-12
        )


def test_without_feedforward_the_offset_input_is_ignored() -> None:
    """The paper's controller: the same output, bit for bit, whatever the CoM offset input says."""
    state, ref = State(z=10.3, vx=0.2, phi=0.01, q=0.02), hold(x=0.5)
    assert Controller().update(0.0, 0.01, state, ref, Offset(0.0117, 0.0786)) == Controller().update(
        0.0, 0.01, state, ref
    )


# -- yaw wrap --------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "psi_ref, psi, error",
    [
        (6 * math.pi + 0.1, 0.0, 0.1),  # an unwrapped reference three turns on
        (math.pi - 0.05, -math.pi + 0.05, -0.1),  # across the +-pi seam: the short way
        (0.2, 4 * math.pi - 0.1, 0.3),  # an unwrapped Plant yaw
    ],
)
def test_yaw_error_is_wrapped_the_short_way(psi_ref: float, psi: float, error: float) -> None:
    out = Controller().update(0.0, 0.01, State(z=10.0, psi=psi), hold(psi=psi_ref))
    assert out.torque_z == pytest.approx(P.Izz_nominal * P.Kp_r * error, rel=1e-9)


def test_wrap_angle_range_is_minus_pi_exclusive_to_pi_inclusive() -> None:
    assert wrap_angle(math.pi) == math.pi and wrap_angle(-math.pi) == math.pi
    assert wrap_angle(3 * math.pi) == pytest.approx(math.pi) and wrap_angle(-0.5) == -0.5


# -- the linear analysis (docs/controller-gains.md) --------------------------------------------------
def altitude_polynomial(mass: float, force_reading: bool = True) -> np.ndarray:
    """Characteristic polynomial of the altitude loop m s^3 + Kd s^2 + Kp s + Ki (force reading), or
    of s^3 + (m_nom/m)(Kd s^2 + Kp s + Ki) with the gains read as accelerations."""
    if force_reading:
        return np.array([mass, P.Kd_t, P.Kp_t, P.Ki_t])
    return np.array([1.0, *(P.mass_nominal / mass * np.array([P.Kd_t, P.Kp_t, P.Ki_t]))])


def altitude_drop_response(drop: float, mass_after: float, t: np.ndarray, force_reading: bool = True):
    """z(t) after a mass drop at hover: the impulse response of drop g / (m s^3 + Kd s^2 + Kp s + Ki)."""
    den = altitude_polynomial(mass_after, force_reading)
    num = [drop * P.g] if force_reading else [drop * P.g / mass_after]
    return signal.impulse(signal.lti(num, den), T=t)[1]


def test_gain_readings_altitude_excursions_of_the_linear_analysis() -> None:
    """docs/controller-gains.md: gains read as forces give the paper's 1.6 m (8 kg) and 0.8 m (4 kg)
    within 5 %, 5 % recovery in 30-35 s; read as accelerations 40-45 times less (0.04 m)."""
    t = np.linspace(0.0, 120.0, 120001)
    eight = altitude_drop_response(8.0, 32.47, t)
    four = altitude_drop_response(4.0, 36.47, t)
    assert eight.max() == pytest.approx(1.6, rel=0.05) and four.max() == pytest.approx(0.8, rel=0.05)
    recovery = t[np.nonzero(np.abs(eight) > 0.05 * eight.max())[0][-1]]
    assert 30.0 < recovery < 35.0
    ratio = eight.max() / altitude_drop_response(8.0, 32.47, t, force_reading=False).max()
    assert 40.0 < ratio < 45.0


def attitude_loop_matrix(
    axis: str, inertia: float, torque_reading: bool = False, derivative_on_error: bool = True
) -> np.ndarray:
    """Linear cascade about hover for one lateral axis, states (position, velocity, integral of the
    position error, angle, angle rate, integral of the angle error), reference at 0. Translational PID
    as forces over mass_nominal (set-point angle = sign a / g, sign -1 for roll/y); rotational PID as
    angular accelerations times the nominal inertia (or as torques), derivative on the error (the
    set-point rate enters) or on the angle rate only."""
    m, g = P.mass_nominal, P.g
    nominal = P.Ixx_nominal if axis == "y" else P.Iyy_nominal
    gain = 1.0 / inertia if torque_reading else nominal / inertia
    sign = -1.0 if axis == "y" else 1.0
    setpoint = sign * np.array([-P.Kp_t, -P.Kd_t, P.Ki_t, 0, 0, 0]) / (m * g)
    setpoint_rate = sign * np.array([-P.Ki_t, -P.Kp_t, 0, -P.Kd_t * sign * g, 0, 0]) / (m * g)
    angle_error = setpoint - np.eye(6)[3]
    rate_error = (setpoint_rate if derivative_on_error else 0.0) - np.eye(6)[4]
    a = np.zeros((6, 6))
    a[0, 1], a[1, 3], a[2, 0], a[3, 4] = 1.0, sign * g, -1.0, 1.0
    a[4] = gain * (P.Kp_r * angle_error + P.Kd_r * rate_error + P.Ki_r * np.eye(6)[5])
    a[5] = angle_error
    return a


@pytest.mark.parametrize("phase", PHASES)
def test_gain_readings_attitude_stability_of_the_linear_analysis(phase: str) -> None:
    """Rotational gains as angular accelerations with the derivative on the error: every pole in the
    left half plane in each inertia phase, the attitude pair damped zeta > 0.6; as torques, roll is
    unstable while both stores hang (Ixx 12.5 kg m^2), and so is a derivative on the rate alone."""
    ixx, iyy = PHASES[phase][1][0], PHASES[phase][1][1]
    for axis, inertia in (("y", ixx), ("x", iyy)):
        poles = np.linalg.eigvals(attitude_loop_matrix(axis, inertia))
        assert poles.real.max() < -0.05
        fastest = poles[np.argmin(poles.real)]
        assert -fastest.real / abs(fastest) > 0.6
        assert (
            np.linalg.eigvals(attitude_loop_matrix(axis, inertia, derivative_on_error=False)).real.max() > 0
        )
    if phase != "none":
        assert np.linalg.eigvals(attitude_loop_matrix("y", ixx, torque_reading=True)).real.max() > 0.05


def hover_flight(
    steps: int,
    h: float,
    airframe: Airframe,
    controller: Controller,
    ref: Reference,
    mass=lambda t: 40.47,
    inertia=lambda t: EQ21_BOTH,
) -> np.ndarray:
    """Jacobi coupling as in the co-simulation: the control computed from the state at t drives the
    plant over the next step. Rows: t, x, y, z, phi, theta."""
    out = controller.reset(0.0, airframe.state, ref)
    rows = []
    for n in range(steps):
        t, s = n * h, airframe.state
        rows.append((t, s.x, s.y, s.z, s.phi, s.theta))
        new = controller.update(t, h, s, ref)
        airframe.step(h, omega=out[:4], mass=mass(t), inertia=inertia(t))
        out = new
    return np.array(rows)


def test_altitude_after_a_mass_drop_follows_the_transfer_function() -> None:
    """Hover at 10 m, 8 kg gone at 2 s (Eq. 21 tensor too): the Plant core's z(t) - 10 m matches the
    scipy.signal prediction within 1 % of the 1.66 m peak at the 10 ms step, the peak itself within
    0.2 %. The co-simulation's one-step coupling delay (1.5 h on average) shifts the curve by 15 ms:
    at the steepest 0.6 m/s that is 9 mm, 0.55 % of the peak."""
    h, drop_time = 0.01, 2.0
    rows = hover_flight(
        6000,
        h,
        Airframe(AirframeParameters(z0=10.0)),
        Controller(),
        hold(),
        mass=lambda t: 40.47 if t < drop_time - 1e-9 else 32.47,
        inertia=lambda t: EQ21_BOTH if t < drop_time - 1e-9 else EQ21_NONE,
    )
    after = rows[:, 0] >= drop_time
    predicted = altitude_drop_response(8.0, 32.47, rows[after, 0] - drop_time)
    measured = rows[after, 3] - 10.0
    assert np.abs(measured - predicted).max() < 0.01 * predicted.max()
    assert measured.max() == pytest.approx(predicted.max(), rel=0.002)
    assert np.abs(rows[~after, 3] - 10.0).max() < 1e-9


def lateral_mismatch(axis: str, tensor, h: float) -> tuple[float, float]:
    """Largest deviation of the Plant core's position and angle from the linear cascade's response to a
    0.5 m offset at hover (scipy.signal.lsim), relative to the offset and to the peak angle."""
    steps = round(30.0 / h)
    airframe = Airframe(AirframeParameters(z0=10.0, **{f"{axis}0": -0.5}))
    rows = hover_flight(steps, h, airframe, Controller(), hold(), inertia=lambda t: tensor)
    inertia = tensor[0] if axis == "y" else tensor[1]
    model = signal.StateSpace(
        attitude_loop_matrix(axis, inertia), np.zeros((6, 1)), np.eye(6)[[0, 3]], np.zeros((2, 1))
    )
    _, predicted, _ = signal.lsim(model, np.zeros(steps), rows[:, 0], X0=[-0.5, 0, 0, 0, 0, 0])
    position, angle = rows[:, 1 if axis == "x" else 2], rows[:, 4 if axis == "y" else 5]
    return (
        np.abs(position - predicted[:, 0]).max() / 0.5,
        np.abs(angle - predicted[:, 1]).max() / np.abs(predicted[:, 1]).max(),
    )


@pytest.mark.parametrize("axis, phase", [("y", "both"), ("y", "none"), ("x", "both"), ("x", "one")])
def test_lateral_recovery_from_an_offset_follows_the_linear_cascade(axis: str, phase: str) -> None:
    """0.5 m off the hover point, at the take-off mass with the phase's inertia: at the 10 ms step the
    Plant core's position follows the linear cascade within 0.4 % of the offset and its roll (pitch)
    within 4 % of the peak angle; both deviations halve with the step (first order: the coupling delay
    of the co-simulation, not a modelling difference)."""
    tensor = PHASES[phase][1]
    position, angle = lateral_mismatch(axis, tensor, 0.01)
    assert position < 0.004 and angle < 0.04
    finer_position, finer_angle = lateral_mismatch(axis, tensor, 0.005)
    assert finer_position < 0.6 * position and finer_angle < 0.6 * angle


@pytest.mark.parametrize(
    "change, message",
    [
        ({"omega_min": 14.0}, "omega_min"),
        ({"mass_nominal": 0.0}, "mass_nominal must be > 0"),
        ({"Kp_t": math.nan}, "Kp_t must be finite"),
        ({"tilt_max": 2.0}, "tilt_max"),
        ({"Ki_r": -0.1}, "Ki_r must be >= 0"),
    ],
)
def test_bad_parameters_are_refused_with_their_name(change: dict, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        ControllerParameters(**change)
