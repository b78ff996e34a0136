"""Physics of the Plant core (vtol_physics.airframe) against theory and independent references.

Every test states its tolerance. RK4 at the default 10 ms sub-step has a global error of a few
1e-9 on 30 s of tumbling at ~1 rad/s (measured against DOP853 at rtol 1e-12), so comparisons with
references use 1e-7; motions RK4 integrates exactly (constant acceleration) use 1e-9 relative.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from vtol_physics import airframe as airframe_module
from vtol_physics.airframe import Airframe, AirframeParameters, check_inertia, principal_moments
from vtol_physics.euler_lagrange import coriolis, euler_accelerations, inertia_matrix, jacobian
from vtol_physics.frames import rotation_matrix, rotation_matrix_from_quaternion, w_eta, w_eta_dot

# Eq. 21 (entries as printed), Table 1 masses
BOTH_STORES = (12.5298, 1.6518, 14.0937, 0.0, 0.0855, 0.0)
ONE_STORE = (10.4760, 1.4343, 11.8535, 0.3404, 0.0572, 0.1771)
NO_STORES = (8.3268, 1.2168, 9.5178, 0.0, 0.0288, 0.0)
M_LOADED, M_ONE, M_EMPTY = 40.47, 36.47, 32.47
DEFAULTS = AirframeParameters()
G = DEFAULTS.g
IDLE = (0.0, 0.0, 0.0, 0.0)


def hover_omega(mass: float, k_lift: float = DEFAULTS.k_lift) -> float:
    return math.sqrt(mass * G / (4.0 * k_lift))


def run(airframe: Airframe, seconds: float, h: float = 0.01, **inputs):
    states = [airframe.step(h, **inputs) for _ in range(round(seconds / h))]
    return states


def rotation_of(airframe: Airframe) -> np.ndarray:
    return np.array(rotation_matrix_from_quaternion(*airframe.quaternion))


def rigid_body_reference(inertia: np.ndarray, r0: np.ndarray, nu0: np.ndarray, times: np.ndarray):
    """Torque-free rigid body with a rotation-matrix state, R_dot = R S(nu), DOP853 at rtol 1e-12."""
    inverse = np.linalg.inv(inertia)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        r, nu = y[:9].reshape(3, 3), y[9:]
        s = np.array([[0.0, -nu[2], nu[1]], [nu[2], 0.0, -nu[0]], [-nu[1], nu[0], 0.0]])
        return np.concatenate([(r @ s).ravel(), inverse @ -np.cross(nu, inertia @ nu)])

    solution = solve_ivp(
        rhs,
        (0.0, times[-1]),
        np.concatenate([r0.ravel(), nu0]),
        method="DOP853",
        rtol=1e-12,
        atol=1e-12,
        t_eval=times,
    )
    return solution.y[:9].T.reshape(-1, 3, 3), solution.y[9:].T


# -- equilibrium and translation ---------------------------------------------------------------
def test_hover_equilibrium_holds_for_60_s() -> None:
    """omega = sqrt(m g / 4k) balances the weight; equal speeds give no torque: nothing moves.

    Bound 1e-8 m: the only drift is the round-off of T - m g (~1e-13 m/s^2 over 60 s -> 2e-10 m).
    """
    airframe = Airframe(replace(DEFAULTS, x0=3.0, y0=-2.0, z0=50.0, psi0=0.7))
    w = hover_omega(M_LOADED)
    for state in run(airframe, 60.0, omega=(w,) * 4, mass=M_LOADED, inertia=BOTH_STORES):
        assert abs(state.z - 50.0) < 1e-8 and abs(state.x - 3.0) < 1e-8 and abs(state.y + 2.0) < 1e-8
        assert max(abs(state.phi), abs(state.theta), abs(state.psi - 0.7)) < 1e-12
    assert not state.on_ground and state.speed < 1e-9


@pytest.mark.parametrize("mass", [M_LOADED, M_EMPTY])
def test_vertical_acceleration_is_4kw2_over_m_minus_g(mass: float) -> None:
    """From the ground, z(t) = a t^2 / 2 with a = 4 k w^2 / m - g for the mass at the input.

    RK4 is exact for constant acceleration: 1e-9 relative.
    """
    w = 1.15 * hover_omega(M_LOADED)
    expected = 4 * DEFAULTS.k_lift * w * w / mass - G
    airframe = Airframe()
    states = run(airframe, 3.0, omega=(w,) * 4, mass=mass, inertia=BOTH_STORES)
    for n, state in enumerate(states, start=1):
        t = 0.01 * n
        assert state.z == pytest.approx(0.5 * expected * t * t, rel=1e-9)
        assert state.vz == pytest.approx(expected * t, rel=1e-9)
    assert airframe.accelerations(omega=(w,) * 4, mass=mass, inertia=BOTH_STORES).az == pytest.approx(
        expected, rel=1e-12
    )


def test_tilted_thrust_follows_eq7() -> None:
    """xi_dd = R [0 0 T]^T / m - g i_z at any attitude (1e-12 relative, one evaluation)."""
    eta = (0.3, -0.4, 2.0)
    airframe = Airframe(replace(DEFAULTS, z0=10.0, phi0=eta[0], theta0=eta[1], psi0=eta[2]))
    w = 22.0
    acc = airframe.accelerations(omega=(w,) * 4, mass=M_ONE, inertia=ONE_STORE)
    expected = np.array(rotation_matrix(*eta)) @ [0.0, 0.0, 4 * DEFAULTS.k_lift * w * w] / M_ONE - [0, 0, G]
    assert np.allclose([acc.ax, acc.ay, acc.az], expected, rtol=1e-12, atol=1e-12)


# -- rotation with the full tensor ---------------------------------------------------------------
def torque_free_setup(inertia_entries, nu0=(0.4, -0.7, 1.1), eta0=(0.2, -0.3, 0.5)):
    params = replace(
        DEFAULTS, g=0.0, z0=100.0, phi0=eta0[0], theta0=eta0[1], psi0=eta0[2], p0=nu0[0], q0=nu0[1], r0=nu0[2]
    )
    return Airframe(params), np.array(rotation_matrix(*eta0)), np.array(nu0)


def test_torque_free_rotation_conserves_momentum_and_energy_and_matches_reference() -> None:
    """One-store tensor (Eq. 21, phase 2), no torque, 30 s of tumbling.

    Inertial angular momentum R I nu and energy nu.I nu/2 conserved to 1e-8 relative, attitude
    and body rates within 1e-7 of a DOP853 integration of R_dot = R S(nu) (measured: 3e-9).
    """
    inertia = inertia_matrix(ONE_STORE)
    airframe, r0, nu0 = torque_free_setup(ONE_STORE)
    times = np.arange(1, 3001) * 0.01
    r_ref, nu_ref = rigid_body_reference(inertia, r0, nu0, times)
    momentum0 = r0 @ inertia @ nu0
    energy0 = 0.5 * nu0 @ inertia @ nu0
    for k in range(len(times)):
        state = airframe.step(0.01, omega=IDLE, mass=M_ONE, inertia=ONE_STORE)
        r, nu = rotation_of(airframe), np.array([state.p, state.q, state.r])
        assert np.linalg.norm(r @ inertia @ nu - momentum0) < 1e-8 * np.linalg.norm(momentum0)
        assert abs(0.5 * nu @ inertia @ nu - energy0) < 1e-8 * energy0
        assert np.abs(r - r_ref[k]).max() < 1e-7
        assert np.abs(nu - nu_ref[k]).max() < 1e-7
    assert np.ptp(nu_ref, axis=0).min() > 0.1  # the motion is a real tumble, not a steady spin


def test_dropping_the_off_diagonal_terms_would_be_detected() -> None:
    """The same tumble with only the diagonal of the tensor ends > 0.1 away: 1e6 times the tolerance
    of the test above, so a core that ignored Ixy, Ixz, Iyz could not pass it."""
    inertia = inertia_matrix(ONE_STORE)
    _, r0, nu0 = torque_free_setup(ONE_STORE)
    times = np.arange(1, 3001) * 0.01
    r_full, nu_full = rigid_body_reference(inertia, r0, nu0, times)
    r_diag, nu_diag = rigid_body_reference(np.diag(np.diag(inertia)), r0, nu0, times)
    assert max(np.abs(r_full - r_diag).max(), np.abs(nu_full - nu_diag).max()) > 0.1


@pytest.mark.parametrize("entries", [BOTH_STORES, ONE_STORE])
def test_angular_acceleration_uses_the_full_tensor(entries) -> None:
    """At rest a pure roll torque gives nu_dot = I^-1 tau: with Ixz != 0 the aircraft also yaws.

    1e-12 relative against numpy's solve; the cross-coupled components are > 1e-3 of the roll
    component, so they would be caught if dropped.
    """
    airframe = Airframe(replace(DEFAULTS, z0=10.0))
    layout = airframe.rotors
    w2 = layout.speeds_squared(400.0, 5.0, 0.0, 0.0)
    acc = airframe.accelerations(omega=tuple(math.sqrt(v) for v in w2), mass=M_LOADED, inertia=entries)
    expected = np.linalg.solve(inertia_matrix(entries), [5.0, 0.0, 0.0])
    assert np.allclose([acc.p_dot, acc.q_dot, acc.r_dot], expected, rtol=1e-12, atol=1e-12 * abs(expected[0]))
    assert abs(expected[2]) > 1e-3 * abs(expected[0])


def random_rotational_cases(count: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        eta = np.array(
            [rng.uniform(-math.pi, math.pi), rng.uniform(-1.3, 1.3), rng.uniform(-math.pi, math.pi)]
        )
        eta_dot = rng.normal(scale=1.0, size=3)
        torque = rng.uniform(-8.0, 8.0, size=3) * [1.0, 1.0, 0.5]
        yield eta, eta_dot, torque


@pytest.mark.parametrize("entries", [BOTH_STORES, ONE_STORE, NO_STORES])
def test_newton_euler_core_agrees_with_euler_lagrange(entries) -> None:
    """eta_dd from the core (nu_dot -> eta_dd = W^-1 (nu_dot - W_dot eta_dot)) equals the solution
    of J eta_dd + C eta_dot = W^T tau_B, for random states and rotor torques: 1e-9 relative
    (both are exact; the difference is round-off amplified by cond(J) at |theta| <= 1.3)."""
    inertia = inertia_matrix(entries)
    for eta, eta_dot, torque in random_rotational_cases(20):
        w = np.array(w_eta(eta[0], eta[1]))
        nu = w @ eta_dot
        params = replace(
            DEFAULTS, z0=10.0, phi0=eta[0], theta0=eta[1], psi0=eta[2], p0=nu[0], q0=nu[1], r0=nu[2]
        )
        airframe = Airframe(params)
        squares = airframe.rotors.speeds_squared(420.0, *torque)
        omega = tuple(math.sqrt(v) for v in squares)
        acc = airframe.accelerations(omega=omega, mass=M_LOADED, inertia=entries)
        torque_applied = np.array(airframe.rotors.wrench(*omega)[1:])
        w_dot = np.array(w_eta_dot(eta[0], eta[1], eta_dot[0], eta_dot[1]))
        eta_dd_ne = np.linalg.solve(w, np.array([acc.p_dot, acc.q_dot, acc.r_dot]) - w_dot @ eta_dot)
        eta_dd_el = euler_accelerations(eta, eta_dot, inertia, torque_applied)
        assert np.allclose(eta_dd_ne, eta_dd_el, rtol=1e-9, atol=1e-9 * np.abs(eta_dd_el).max())


def test_coriolis_matrix_is_the_lagrangian_one() -> None:
    """C eta_dot equals the Christoffel-symbol form from derivatives of J(eta) (the Lagrangian
    derivation of Eq. 16 done numerically), and J_dot - 2C is skew along the motion.
    Central differences of step 1e-6: 1e-6 relative."""
    inertia = inertia_matrix(ONE_STORE)
    step = 1e-6
    for eta, eta_dot, _ in random_rotational_cases(10, seed=11):
        d_j = []  # d_j[i] = dJ/deta_i
        for i in range(3):
            e = np.zeros(3)
            e[i] = step
            d_j.append((jacobian(eta + e, inertia) - jacobian(eta - e, inertia)) / (2 * step))
        christoffel = np.zeros((3, 3))
        for k in range(3):
            for j in range(3):
                christoffel[k, j] = sum(
                    0.5 * (d_j[i][k, j] + d_j[j][k, i] - d_j[k][i, j]) * eta_dot[i] for i in range(3)
                )
        c = coriolis(eta, eta_dot, inertia)
        scale = np.abs(christoffel @ eta_dot).max()
        assert np.allclose(c @ eta_dot, christoffel @ eta_dot, atol=1e-6 * scale)
        j_dot = sum(d_j[i] * eta_dot[i] for i in range(3))
        assert abs(eta_dot @ (j_dot - 2 * c) @ eta_dot) < 1e-6 * scale * np.abs(eta_dot).max()


def test_euler_lagrange_with_tau_b_instead_of_w_t_tau_b_is_wrong_away_from_hover() -> None:
    """The often transcribed tau in place of W^T tau_B: the check above can tell them apart
    (differences well above its tolerance at a 0.5 rad attitude)."""
    inertia = inertia_matrix(BOTH_STORES)
    eta, eta_dot, torque = np.array([0.5, 0.4, 0.0]), np.zeros(3), np.array([5.0, 0.0, 0.0])
    right = euler_accelerations(eta, eta_dot, inertia, torque)
    w = np.array(w_eta(eta[0], eta[1]))
    wrong = np.linalg.solve(jacobian(eta, inertia), torque)
    assert np.abs(right - wrong).max() > 1e-2 * np.abs(right).max()
    assert np.allclose(w @ right, np.linalg.solve(inertia, torque), rtol=1e-12)


# -- attitude representation ----------------------------------------------------------------------
def test_flying_through_90_deg_pitch_does_not_blow_up() -> None:
    """A pure pitch spin about the principal y axis (both-stores tensor) passes +-90 deg many times:
    R(t) = Ry(q t) R0 within 1e-9, outputs finite, quaternion unit."""
    q_rate = 1.0
    airframe = Airframe(replace(DEFAULTS, g=0.0, z0=100.0, q0=q_rate))
    thetas = []
    for n in range(1, 1001):
        state = airframe.step(0.01, omega=IDLE, mass=M_LOADED, inertia=BOTH_STORES)
        angle = q_rate * 0.01 * n
        expected = np.array(rotation_matrix(0.0, angle, 0.0))
        assert np.abs(rotation_of(airframe) - expected).max() < 1e-9
        assert all(math.isfinite(v) for v in (state.phi, state.theta, state.psi, state.p, state.q, state.r))
        assert np.abs(np.array(rotation_matrix(state.phi, state.theta, state.psi)) - expected).max() < 1e-6
        thetas.append(state.theta)
    assert max(thetas) > math.pi / 2 - 0.01 and min(thetas) < -math.pi / 2 + 0.01
    assert math.isclose(sum(c * c for c in airframe.quaternion), 1.0, rel_tol=1e-14)


def test_tumbling_through_90_deg_pitch_keeps_momentum() -> None:
    """A tumble with a large pitch rate and the asymmetric tensor: momentum kept to 1e-7 relative."""
    inertia = inertia_matrix(ONE_STORE)
    airframe, r0, nu0 = torque_free_setup(ONE_STORE, nu0=(0.1, 2.0, 0.05), eta0=(0.0, 1.4, 0.0))
    momentum0 = r0 @ inertia @ nu0
    for _ in range(2000):
        state = airframe.step(0.01, omega=IDLE, mass=M_ONE, inertia=ONE_STORE)
        nu = np.array([state.p, state.q, state.r])
        assert np.linalg.norm(rotation_of(airframe) @ inertia @ nu - momentum0) < 1e-7 * np.linalg.norm(
            momentum0
        )


def test_yaw_output_is_continuous() -> None:
    """A steady yaw spin of 1 rad/s about a principal z axis for 20 s: psi = psi0 + r t with no
    2 pi jumps (1e-9 rad)."""
    airframe = Airframe(replace(DEFAULTS, g=0.0, z0=10.0, psi0=3.0, r0=1.0))
    diagonal = (10.0, 2.0, 11.0, 0.0, 0.0, 0.0)
    for n, state in enumerate(run(airframe, 20.0, omega=IDLE, mass=M_LOADED, inertia=diagonal), start=1):
        assert state.psi == pytest.approx(3.0 + 0.01 * n, abs=1e-9)


# -- ground contact ----------------------------------------------------------------------------
def test_resting_on_the_ground_with_zero_thrust_does_not_sink() -> None:
    """Exactly z = 0 and at rest, whatever the wind (held by the gear while pressed down)."""
    airframe = Airframe()
    for state in run(airframe, 10.0, omega=IDLE, mass=M_LOADED, inertia=BOTH_STORES, wind=(3.0, -2.0, -1.0)):
        assert (state.z, state.vz, state.speed, state.p, state.q, state.r) == (0.0,) * 6
        assert state.on_ground


def test_lift_off_only_when_thrust_exceeds_weight() -> None:
    """Thrust 1 % below the weight: stays at z = 0; 1 % above: leaves at once with
    a = T/m - g (1e-9 relative)."""
    below = Airframe()
    w_below = math.sqrt(0.99) * hover_omega(M_LOADED)
    assert all(s.z == 0.0 for s in run(below, 2.0, omega=(w_below,) * 4, mass=M_LOADED, inertia=BOTH_STORES))
    above = Airframe()
    w_above = math.sqrt(1.01) * hover_omega(M_LOADED)
    state = run(above, 2.0, omega=(w_above,) * 4, mass=M_LOADED, inertia=BOTH_STORES)[-1]
    assert state.z == pytest.approx(0.5 * 0.01 * G * 2.0**2, rel=1e-9)
    assert not state.on_ground


def test_touch_down_is_plastic_and_never_below_ground() -> None:
    """Dropped from 5 m with rotors idle: z >= 0 at every step, lands within one sub-step of
    sqrt(2 h / g), then stays at rest (no bounce)."""
    airframe = Airframe(replace(DEFAULTS, z0=5.0))
    states = run(airframe, 3.0, omega=IDLE, mass=M_LOADED, inertia=BOTH_STORES)
    assert min(s.z for s in states) >= 0.0
    landing = next(n for n, s in enumerate(states, start=1) if s.on_ground) * 0.01
    assert abs(landing - math.sqrt(2 * 5.0 / G)) <= 0.01
    assert all(s.z == 0.0 and s.speed == 0.0 for s in states if s.on_ground)
    assert all(s.on_ground for s in states[int(landing / 0.01) :])


# -- inputs that change in flight ----------------------------------------------------------------
def test_mass_step_changes_acceleration_not_velocity() -> None:
    """Hover thrust for the loaded aircraft, then the mass drops to the empty one (both stores
    gone with zero relative velocity): vz continuous, acceleration jumps by T/m_new - T/m_old.
    1e-9 relative (RK4 exact for constant acceleration)."""
    w = hover_omega(M_LOADED)
    thrust = 4 * DEFAULTS.k_lift * w * w
    airframe = Airframe(replace(DEFAULTS, z0=20.0, vz0=0.5))
    inputs = {"omega": (w,) * 4, "inertia": BOTH_STORES}
    before = run(airframe, 1.0, mass=M_LOADED, **inputs)[-1]
    acc_old = airframe.accelerations(mass=M_LOADED, **inputs).az
    acc_new = airframe.accelerations(mass=M_EMPTY, inertia=NO_STORES, omega=(w,) * 4).az
    assert acc_new - acc_old == pytest.approx(thrust / M_EMPTY - thrust / M_LOADED, rel=1e-9)
    first = airframe.step(1e-6, omega=(w,) * 4, mass=M_EMPTY, inertia=NO_STORES)
    assert first.vz - before.vz == pytest.approx(acc_new * 1e-6, rel=1e-6)  # no jump: only a dt's worth
    after = run(airframe, 1.0, omega=(w,) * 4, mass=M_EMPTY, inertia=NO_STORES)
    for n, state in enumerate(after, start=1):
        t = 0.01 * n
        assert state.vz == pytest.approx(first.vz + acc_new * t, rel=1e-9)


def test_inertia_step_keeps_body_rates_continuous() -> None:
    """Rolling at 0.5 rad/s when one store leaves: nu continuous (changes by O(dt) in a 1 us step)."""
    airframe = Airframe(replace(DEFAULTS, g=0.0, z0=10.0, p0=0.5, r0=0.1))
    before = run(airframe, 0.5, omega=IDLE, mass=M_LOADED, inertia=BOTH_STORES)[-1]
    after = airframe.step(1e-6, omega=IDLE, mass=M_ONE, inertia=ONE_STORE)
    jump = max(abs(after.p - before.p), abs(after.q - before.q), abs(after.r - before.r))
    assert jump < 1e-5  # |nu_dot| * 1e-6 s ~ 1e-6; a momentum-conserving jump would be ~0.1


def test_inertia_inverse_is_cached_until_the_input_changes(monkeypatch: pytest.MonkeyPatch) -> None:
    calls = []
    original = airframe_module.inverse_inertia
    monkeypatch.setattr(airframe_module, "inverse_inertia", lambda e: calls.append(e) or original(e))
    airframe = Airframe(replace(DEFAULTS, z0=10.0))
    run(airframe, 1.0, omega=IDLE, mass=M_LOADED, inertia=BOTH_STORES)
    run(airframe, 1.0, omega=IDLE, mass=M_ONE, inertia=ONE_STORE)
    assert calls == [BOTH_STORES, ONE_STORE]


def test_thrust_acts_at_the_rotor_cross_centre_when_the_com_moves() -> None:
    """With the CoM 8 cm to the left, equal rotor speeds roll the aircraft: tau_x = -c_y T
    (1e-12 relative); the position output does not jump when the offset steps in flight."""
    w = hover_omega(M_ONE)
    thrust = 4 * DEFAULTS.k_lift * w * w
    airframe = Airframe(replace(DEFAULTS, z0=10.0, p0=0.3, q0=-0.2))
    before = run(airframe, 0.2, omega=(w,) * 4, mass=M_ONE, inertia=ONE_STORE)[-1]
    acc = airframe.accelerations(omega=(w,) * 4, mass=M_ONE, inertia=ONE_STORE, com=(0.0, 0.08, 0.0))
    nu = np.array([airframe.state.p, airframe.state.q, airframe.state.r])
    inertia = inertia_matrix(ONE_STORE)
    expected = np.linalg.solve(inertia, [-0.08 * thrust, 0.0, 0.0] - np.cross(nu, inertia @ nu))
    assert np.allclose([acc.p_dot, acc.q_dot, acc.r_dot], expected, rtol=1e-12)
    after = airframe.step(1e-6, omega=(w,) * 4, mass=M_ONE, inertia=ONE_STORE, com=(0.0, 0.08, 0.0))
    assert max(abs(after.x - before.x), abs(after.y - before.y), abs(after.z - before.z)) < 1e-5
    assert max(abs(after.vx - before.vx), abs(after.vy - before.vy), abs(after.vz - before.vz)) < 1e-4


# -- wind drag ----------------------------------------------------------------------------------
def test_wind_drag_is_eq20_in_body_axes_with_sign_kept() -> None:
    """Yawed 90 deg left, an inertial wind along -x blows along body +y: F_y = c rho S_y W|W|/2 > 0
    in body, i.e. along inertial -x, and M_y = l F_y (1e-12 relative)."""
    p = DEFAULTS
    airframe = Airframe(replace(p, z0=10.0, g=0.0, psi0=math.pi / 2))
    acc = airframe.accelerations(omega=IDLE, mass=M_LOADED, inertia=NO_STORES, wind=(-4.0, 0.0, 0.0))
    force = 0.5 * p.drag_coeff * p.air_density * p.area_y * 16.0
    assert np.allclose([acc.ax, acc.ay, acc.az], [-force / M_LOADED, 0.0, 0.0], rtol=1e-12, atol=1e-12)
    expected = np.linalg.solve(inertia_matrix(NO_STORES), [0.0, p.drag_arm * force, 0.0])
    assert np.allclose([acc.p_dot, acc.q_dot, acc.r_dot], expected, rtol=1e-12, atol=1e-14)
    upward = Airframe(replace(p, z0=10.0, g=0.0)).accelerations(
        omega=IDLE, mass=M_LOADED, inertia=NO_STORES, wind=(0.0, 0.0, -2.0)
    )
    assert upward.az == pytest.approx(
        -0.5 * p.drag_coeff * p.air_density * p.area_z * 4.0 / M_LOADED, rel=1e-12
    )


def test_relative_wind_drag_vanishes_when_moving_with_the_air() -> None:
    params = replace(DEFAULTS, z0=10.0, g=0.0, vx0=3.0, vy0=-1.0, wind_drag_relative=True)
    acc = Airframe(params).accelerations(omega=IDLE, mass=M_LOADED, inertia=NO_STORES, wind=(3.0, -1.0, 0.0))
    assert (acc.ax, acc.ay, acc.az, acc.p_dot, acc.q_dot, acc.r_dot) == (0.0,) * 6


# -- integration -------------------------------------------------------------------------------
def manoeuvre(h: float, seconds: float = 10.0, hold: float = 0.05) -> np.ndarray:
    """A flight under seeded piecewise-constant inputs that change every `hold` seconds: collective
    thrust around the weight and torque doublets (+tau then -tau) that keep the attitude bounded,
    in a gusty wind. Returns the state at the end of every hold."""
    rng = np.random.default_rng(42)
    airframe = Airframe(replace(DEFAULTS, z0=100.0))
    layout = airframe.rotors
    per_hold = round(hold / h)
    states = []
    torque = np.zeros(3)
    for k in range(round(seconds / hold)):
        torque = rng.uniform(-3.0, 3.0, size=3) if k % 2 == 0 else -torque
        thrust = M_LOADED * G * (1.0 + 0.05 * rng.standard_normal())
        omega = tuple(math.sqrt(v) for v in layout.speeds_squared(thrust, *torque))
        wind = tuple(rng.normal(scale=2.0, size=3))
        for _ in range(per_hold):
            state = airframe.step(h, omega=omega, mass=M_LOADED, inertia=ONE_STORE, wind=wind)
        states.append(state)
    assert not any(s.on_ground for s in states)
    return np.array([[s.x, s.y, s.z, s.vx, s.vy, s.vz, s.phi, s.theta, s.psi, s.p, s.q, s.r] for s in states])


def test_results_depend_on_the_communication_step_only_within_the_stated_bound() -> None:
    """Same inputs, h = 1, 10, 50 ms: differences at every 50 ms point stay within the bound of
    docs/plant.md, 1e-6 (m, m/s, rad, rad/s) over 10 s; 50 ms (5 sub-steps of 10 ms) equals 10 ms
    to round-off (1e-9)."""
    fine, medium, coarse = manoeuvre(0.001), manoeuvre(0.01), manoeuvre(0.05)
    assert np.abs(fine - medium).max() < 1e-6
    assert np.abs(coarse - medium).max() < 1e-9
    assert np.ptp(fine[:, 6:9], axis=0).max() > 0.05  # it did manoeuvre


# -- bad input ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "inputs, message",
    [
        ({"mass": 0.0}, "mass"),
        ({"mass": float("nan")}, "mass"),
        ({"omega": (1.0, float("inf"), 1.0, 1.0)}, "omega2"),
        ({"wind": (0.0, 0.0, float("nan"))}, "wind_z"),
        ({"inertia": (1.0, 1.0, 3.0, 0.0, 0.0, 0.0)}, "not physical"),
        ({"inertia": (1.0, 1.0, 1.0, 2.0, 0.0, 0.0)}, "not positive definite"),
    ],
)
def test_bad_inputs_are_named(inputs, message) -> None:
    base = {"omega": IDLE, "mass": M_LOADED, "inertia": BOTH_STORES}
    with pytest.raises(ValueError, match=message):
        Airframe().step(0.01, **{**base, **inputs})


@pytest.mark.parametrize("field, value", [("k_lift", 0.0), ("area_z", -1.0), ("z0", -0.1), ("x0", math.inf)])
def test_bad_parameters_are_named(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        replace(DEFAULTS, **{field: value})


def test_principal_moments_match_numpy() -> None:
    for entries in (BOTH_STORES, ONE_STORE, NO_STORES):
        assert np.allclose(
            principal_moments(entries), np.linalg.eigvalsh(inertia_matrix(entries)), rtol=1e-12
        )
        check_inertia(entries)
