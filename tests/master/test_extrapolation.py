"""Input extrapolation (master/extrapolation.py) on toy signals, against the polynomials it must reproduce.

Order k passes a polynomial through the last k + 1 points: a polynomial of degree k is extrapolated
exactly (to rounding), one of degree k + 1 is not, and its error falls as h^(k+1).
"""

from __future__ import annotations

import numpy as np
import pytest
from vtol_cosim.master.extrapolation import Extrapolator, lagrange_weights


def signal(degree: int, t: float) -> float:
    """A polynomial of the given degree with no zero coefficient."""
    return sum((0.7 + j) * (t - 0.3) ** j for j in range(degree + 1))


def extrapolated(order: int, degree: int, h: float, lead: float, t_last: float = 2.0) -> float:
    """Order `order` through the signal at t_last, t_last - h, ..., predicted at t_last + lead * h."""
    extrapolator = Extrapolator(np.array([order]), np.array([lead]))
    for j in range(3, -1, -1):
        t = t_last - j * h
        extrapolator.push(t, np.array([signal(degree, t)]))
    out = np.array([np.nan])
    extrapolator.predict(h, out)
    return float(out[0])


@pytest.mark.parametrize("order", [1, 2])
@pytest.mark.parametrize("lead", [0.5, 1.0, 1.5])
def test_a_polynomial_of_degree_k_is_extrapolated_exactly_by_order_k(order, lead):
    h = 0.1
    exact = signal(order, 2.0 + lead * h)
    assert extrapolated(order, order, h, lead) == pytest.approx(exact, rel=1e-13, abs=1e-13)
    assert abs(extrapolated(order - 1 or 1, order + 1, h, lead) - signal(order + 1, 2.0 + lead * h)) > 1e-6


@pytest.mark.parametrize("order", [1, 2])
def test_the_error_on_a_higher_degree_falls_as_h_to_the_order_plus_one(order):
    errors = [abs(extrapolated(order, 4, h, 0.5) - signal(4, 2.0 + 0.5 * h)) for h in (0.02, 0.01)]
    assert errors[0] / errors[1] == pytest.approx(2 ** (order + 1), rel=0.1)


def test_order_zero_holds_the_last_value_and_predict_leaves_it_alone():
    extrapolator = Extrapolator(np.array([0, 1]), np.array([0.5, 0.5]))
    for t in (0.0, 0.1):
        extrapolator.push(t, np.array([t, 10 * t]))
    out = np.array([0.1, 1.0])
    extrapolator.predict(0.1, out)
    assert out[0] == 0.1 and out[1] == pytest.approx(1.5)  # 1.0 + 0.5 * (1.0 - 0.0)


def test_weights_on_uneven_points_reproduce_a_parabola():
    times = [1.0, 0.7, 0.2]
    weights = lagrange_weights(times, 1.35)
    assert np.dot(weights, [t * t - 3 * t for t in times]) == pytest.approx(1.35**2 - 3 * 1.35, rel=1e-14)


def test_the_history_of_inputs_fed_by_an_event_restarts_at_it():
    """A store's mass jumps at a release: after it the mass is held (no overshoot); a continuous
    input fed by another component keeps its history through the event."""
    extrapolator = Extrapolator(np.array([1, 1]), np.array([1.0, 1.0]), ((1.0, np.array([0])),))
    for t, mass in ((0.8, 5.0), (0.9, 5.0), (1.0, 3.0)):
        extrapolator.push(t, np.array([mass, t]))
    out = np.zeros(2)
    extrapolator.predict(0.1, out)
    assert out[0] == 3.0  # not 3 + (3 - 5)
    assert out[1] == pytest.approx(1.1)
