"""Frames and attitude of the seed paper, in plain floats.

Inertial frame: x, y horizontal, z up. Body frame: x forward, y left, z up (thrust along +z).
Attitude by ZYX Euler angles eta = (phi, theta, psi): R = Rz(psi) Ry(theta) Rx(phi) (Eq. 1) maps
body components to inertial ones. Body rates nu = (p, q, r) = W_eta(phi, theta) eta_dot (Eq. 4).
Quaternions are (w, x, y, z), scalar first, unit, and represent the same body-to-inertial rotation.

Matrices are row-major tuples of three row tuples. Plain floats, not numpy: these run per step.
"""

from __future__ import annotations

import math

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
Quaternion = tuple[float, float, float, float]

TWO_PI = 2.0 * math.pi


def rotation_matrix(phi: float, theta: float, psi: float) -> Matrix3:
    """Eq. 1: the body-to-inertial rotation for ZYX Euler angles [rad]."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        (ct * cp, st * cp * sf - sp * cf, st * cp * cf + sp * sf),
        (ct * sp, st * sp * sf + cp * cf, st * sp * cf - cp * sf),
        (-st, ct * sf, ct * cf),
    )


def w_eta(phi: float, theta: float) -> Matrix3:
    """Eq. 4: body rates from Euler-angle rates, nu = W_eta eta_dot (singular at theta = +-90 deg)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return ((1.0, 0.0, -st), (0.0, cf, ct * sf), (0.0, -sf, ct * cf))


def w_eta_dot(phi: float, theta: float, phi_dot: float, theta_dot: float) -> Matrix3:
    """Time derivative of W_eta along a motion with Euler-angle rates phi_dot, theta_dot."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    return (
        (0.0, 0.0, -ct * theta_dot),
        (0.0, -sf * phi_dot, -st * sf * theta_dot + ct * cf * phi_dot),
        (0.0, -cf * phi_dot, -st * cf * theta_dot - ct * sf * phi_dot),
    )


def quaternion_from_euler(phi: float, theta: float, psi: float) -> Quaternion:
    """The unit quaternion of Rz(psi) Ry(theta) Rx(phi), scalar first, with w >= 0 at eta = 0."""
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return (
        cf * ct * cp + sf * st * sp,
        sf * ct * cp - cf * st * sp,
        cf * st * cp + sf * ct * sp,
        cf * ct * sp - sf * st * cp,
    )


def rotation_matrix_from_quaternion(w: float, x: float, y: float, z: float) -> Matrix3:
    """The body-to-inertial rotation of a unit quaternion."""
    return (
        (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)),
        (2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)),
        (2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)),
    )


def euler_from_quaternion(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """ZYX Euler angles (phi, theta, psi) of a unit quaternion; phi, psi in (-pi, pi].

    At the gimbal lock (|theta| = 90 deg) only phi -+ psi is defined: phi is set to 0 there and
    psi carries the whole heading, so the outputs stay finite and R is reproduced exactly.
    """
    r31 = 2.0 * (x * z - w * y)
    if r31 >= 1.0 - 1e-12 or r31 <= -1.0 + 1e-12:
        theta = -math.copysign(0.5 * math.pi, r31)
        psi = math.atan2(-2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z))
        return 0.0, theta, psi
    phi = math.atan2(2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y))
    theta = math.asin(-r31)
    psi = math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))
    return phi, theta, psi


def unwrap_angle(angle: float, previous: float) -> float:
    """`angle` shifted by a multiple of 2 pi to lie within pi of `previous` (keeps psi continuous)."""
    return angle + TWO_PI * round((previous - angle) / TWO_PI)
