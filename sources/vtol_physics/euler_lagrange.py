"""The paper's Euler-Lagrange form of the rotational dynamics, for a full inertia tensor.

    J(eta) eta_dd + C(eta, eta_dot) eta_dot = W_eta^T tau_B,      J = W_eta^T I W_eta   (Eqs. 9, 14)
    C = W_eta^T I W_eta_dot + W_eta^T S(W_eta eta_dot) I W_eta,  S(a) b = a x b

This is Newton-Euler, I nu_dot + nu x (I nu) = tau_B, rewritten with nu = W_eta eta_dot and
projected by W_eta^T, so the generalized torque is W_eta^T tau_B, not tau_B. It is singular at
theta = +-90 deg. The Plant integrates Newton-Euler (airframe.py); this module is its independent
check and is not on a hot path, hence numpy.
"""

from __future__ import annotations

import numpy as np

from .frames import w_eta, w_eta_dot


def inertia_matrix(entries: tuple[float, float, float, float, float, float]) -> np.ndarray:
    """The symmetric 3x3 matrix of the entries (Ixx, Iyy, Izz, Ixy, Ixz, Iyz) as printed in Eq. 21."""
    ixx, iyy, izz, ixy, ixz, iyz = entries
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)


def skew(a: np.ndarray) -> np.ndarray:
    """S(a), the matrix with S(a) b = a x b."""
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def jacobian(eta: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Eq. 14: J = W_eta^T I W_eta."""
    w = np.array(w_eta(eta[0], eta[1]))
    return w.T @ inertia @ w


def coriolis(eta: np.ndarray, eta_dot: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """C(eta, eta_dot) of Eq. 9 for the full tensor (gyroscopic and centripetal terms)."""
    w = np.array(w_eta(eta[0], eta[1]))
    w_dot = np.array(w_eta_dot(eta[0], eta[1], eta_dot[0], eta_dot[1]))
    return w.T @ inertia @ w_dot + w.T @ skew(w @ eta_dot) @ inertia @ w


def euler_accelerations(
    eta: np.ndarray, eta_dot: np.ndarray, inertia: np.ndarray, torque_body: np.ndarray
) -> np.ndarray:
    """eta_dd from J eta_dd = W_eta^T tau_B - C eta_dot."""
    eta, eta_dot, torque_body = (np.asarray(v, dtype=float) for v in (eta, eta_dot, torque_body))
    w = np.array(w_eta(eta[0], eta[1]))
    rhs = w.T @ torque_body - coriolis(eta, eta_dot, inertia) @ eta_dot
    return np.linalg.solve(jacobian(eta, inertia), rhs)
