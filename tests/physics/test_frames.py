"""Frames of the seed paper: Eq. 1, Eq. 4, quaternions, yaw unwrapping.

References are independent of frames.py: scipy's Rotation for the ZYX composition, numerical
derivatives of R for the body rates. Tolerances: 1e-13 for closed-form identities (a few ulps of
products of sines), 1e-8 for central differences with step 1e-6 (truncation ~1e-12, round-off
~1e-10 scaled by the entries).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from vtol_physics.frames import (
    euler_from_quaternion,
    quaternion_from_euler,
    rotation_matrix,
    rotation_matrix_from_quaternion,
    unwrap_angle,
    w_eta,
    w_eta_dot,
)

RNG = np.random.default_rng(20240611)
ANGLES = [
    (RNG.uniform(-math.pi, math.pi), RNG.uniform(-1.5, 1.5), RNG.uniform(-math.pi, math.pi))
    for _ in range(25)
]


@pytest.mark.parametrize("phi, theta, psi", ANGLES)
def test_eq1_is_rz_ry_rx_body_to_inertial(phi: float, theta: float, psi: float) -> None:
    # intrinsic Z-Y-X (upper case in scipy) with angles (psi, theta, phi) is Rz(psi) Ry(theta) Rx(phi)
    reference = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()
    r = np.array(rotation_matrix(phi, theta, psi))
    assert np.allclose(r, reference, atol=1e-13)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-13)


def test_eq1_maps_body_thrust_to_inertial() -> None:
    # pitch nose-down by +theta about body y (left): thrust along body +z tilts towards inertial +x
    r = np.array(rotation_matrix(0.0, 0.3, 0.0))
    assert np.allclose(r @ [0, 0, 1], [math.sin(0.3), 0.0, math.cos(0.3)], atol=1e-15)
    # roll by +phi about body x (forward): thrust tilts towards inertial -y
    r = np.array(rotation_matrix(0.3, 0.0, 0.0))
    assert np.allclose(r @ [0, 0, 1], [0.0, -math.sin(0.3), math.cos(0.3)], atol=1e-15)


@pytest.mark.parametrize("phi, theta, psi", ANGLES)
def test_quaternion_round_trip(phi: float, theta: float, psi: float) -> None:
    q = quaternion_from_euler(phi, theta, psi)
    assert math.isclose(sum(c * c for c in q), 1.0, rel_tol=1e-14)
    assert np.allclose(rotation_matrix_from_quaternion(*q), rotation_matrix(phi, theta, psi), atol=1e-13)
    assert np.allclose(euler_from_quaternion(*q), (phi, theta, psi), atol=1e-11)


@pytest.mark.parametrize("theta", [math.pi / 2, -math.pi / 2])
def test_gimbal_lock_outputs_reproduce_the_attitude(theta: float) -> None:
    q = quaternion_from_euler(0.4, theta, -1.1)
    phi_out, theta_out, psi_out = euler_from_quaternion(*q)
    assert all(math.isfinite(v) for v in (phi_out, theta_out, psi_out))
    assert theta_out == pytest.approx(theta, abs=1e-12)
    assert np.allclose(
        rotation_matrix(phi_out, theta_out, psi_out), rotation_matrix_from_quaternion(*q), atol=1e-7
    )  # near the lock the attitude is well defined, the split phi/psi is not


@pytest.mark.parametrize("phi, theta, psi", ANGLES[:10])
def test_eq4_gives_body_rates(phi: float, theta: float, psi: float) -> None:
    """S(nu) = R^T R_dot: body rates from a numerical derivative of Eq. 1 equal W_eta eta_dot."""
    eta = np.array([phi, theta, psi])
    eta_dot = RNG.normal(size=3)
    dt = 1e-6
    r_dot = (
        np.array(rotation_matrix(*(eta + dt * eta_dot))) - np.array(rotation_matrix(*(eta - dt * eta_dot)))
    ) / (2 * dt)
    s = np.array(rotation_matrix(*eta)).T @ r_dot
    nu_numeric = np.array([s[2, 1], s[0, 2], s[1, 0]])
    assert np.allclose(nu_numeric, np.array(w_eta(phi, theta)) @ eta_dot, atol=1e-8)
    assert np.allclose(s + s.T, 0.0, atol=1e-8)


@pytest.mark.parametrize("phi, theta, psi", ANGLES[:10])
def test_w_eta_dot_is_the_time_derivative(phi: float, theta: float, psi: float) -> None:
    eta_dot = RNG.normal(size=3)
    dt = 1e-6
    forward = np.array(w_eta(phi + dt * eta_dot[0], theta + dt * eta_dot[1]))
    backward = np.array(w_eta(phi - dt * eta_dot[0], theta - dt * eta_dot[1]))
    assert np.allclose(
        (forward - backward) / (2 * dt), w_eta_dot(phi, theta, eta_dot[0], eta_dot[1]), atol=1e-8
    )


def test_unwrap_keeps_yaw_continuous() -> None:
    assert unwrap_angle(-math.pi + 0.1, math.pi - 0.1) == pytest.approx(math.pi + 0.1, abs=1e-15)
    assert unwrap_angle(0.2, 4 * math.pi + 0.1) == pytest.approx(4 * math.pi + 0.2, abs=1e-14)
    assert unwrap_angle(0.2, 0.1) == 0.2
