"""Rotor mixing of rotors.py against a direct sum of the rotor forces and moments.

Each rotor i is a force k w_i^2 along body +z at its hub r_i plus a reaction torque
-spin_i * h * w_i^2 about body z; the body wrench is sum(F_i) and sum(r_i x F_i + reaction_i).
Tolerance 1e-12 relative: the two differ only in the order of floating-point operations.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from vtol_physics.rotors import AZIMUTHS_DEG, SPIN_CCW, RotorLayout

RNG = np.random.default_rng(7)
LAYOUT = RotorLayout()  # Table 1: arm 0.5 m, k = 1.2, h = 0.083


def direct_wrench(layout: RotorLayout, omegas: np.ndarray) -> np.ndarray:
    total_force = np.zeros(3)
    total_moment = np.zeros(3)
    for (x, y), spin, w in zip(layout.positions(), SPIN_CCW, omegas):
        force = np.array([0.0, 0.0, layout.k_lift * w * w])
        total_force += force
        total_moment += np.cross([x, y, 0.0], force) + [0.0, 0.0, -spin * layout.k_drag * w * w]
    return np.array([total_force[2], *total_moment])


def test_layout_is_the_x_of_fig2() -> None:
    positions = np.array(LAYOUT.positions())
    assert np.allclose(np.hypot(positions[:, 0], positions[:, 1]), 0.5, rtol=1e-15)
    # 1 front-right, 2 front-left, 3 rear-left, 4 rear-right (x forward, y left)
    assert np.array_equal(np.sign(positions), [[1, -1], [1, 1], [-1, 1], [-1, -1]])
    assert AZIMUTHS_DEG == (-45.0, 45.0, 135.0, -135.0)
    # diagonal pairs spin the same way, neighbours opposite: equal speeds cancel the yaw torque
    assert SPIN_CCW[0] == SPIN_CCW[2] == -SPIN_CCW[1] == -SPIN_CCW[3]


@pytest.mark.parametrize("layout", [LAYOUT, RotorLayout(arm_length=0.8, k_lift=0.9, k_drag=0.05)])
def test_wrench_equals_direct_sum(layout: RotorLayout) -> None:
    for _ in range(50):
        omegas = RNG.uniform(0.0, 40.0, size=4)
        assert np.allclose(layout.wrench(*omegas), direct_wrench(layout, omegas), rtol=1e-12, atol=1e-12)


def test_equal_speeds_give_pure_thrust() -> None:
    w = math.sqrt(40.47 * 9.80665 / (4 * 1.2))
    thrust, tau_x, tau_y, tau_z = LAYOUT.wrench(w, w, w, w)
    assert thrust == pytest.approx(40.47 * 9.80665, rel=1e-14)
    assert (tau_x, tau_y, tau_z) == (0.0, 0.0, 0.0)


def test_speeds_squared_inverts_wrench() -> None:
    for _ in range(50):
        omegas = RNG.uniform(5.0, 40.0, size=4)
        wrench = LAYOUT.wrench(*omegas)
        assert np.allclose(LAYOUT.speeds_squared(*wrench), omegas**2, rtol=1e-12)
        demand = (RNG.uniform(300, 500), *RNG.uniform(-10, 10, size=3))
        squares = LAYOUT.speeds_squared(*demand)
        assert min(squares) > 0.0
        assert np.allclose(LAYOUT.wrench(*np.sqrt(squares)), demand, rtol=1e-12, atol=1e-10)


def test_torque_signs_follow_the_right_hand_rule() -> None:
    base = 20.0
    faster_left = LAYOUT.wrench(base, base + 1, base + 1, base)  # rotors 2, 3 on the left (+y)
    faster_front = LAYOUT.wrench(base + 1, base + 1, base, base)  # rotors 1, 2 in front (+x)
    faster_cw = LAYOUT.wrench(base, base + 1, base, base + 1)  # rotors 2, 4 spin clockwise
    assert faster_left[1] > 0.0  # left side up: positive roll about +x
    assert faster_front[2] < 0.0  # nose up: negative pitch about +y (y points left)
    assert faster_cw[3] > 0.0  # clockwise rotors push the body counter-clockwise: +z
