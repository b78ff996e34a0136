"""Dryden turbulence of MIL-F-8785C (Eqs. 18-19 of the study) with an exact, step-independent sampler.

Frames. The turbulence lives in wind axes: u along the mean wind (horizontal, towards
`wind_direction`), v cross-wind (horizontal, 90 deg counter-clockwise from u seen from above), w vertical
and positive **up**, so (u, v, w) is right-handed like the z-up inertial frame. `wind_direction` is the
direction the mean wind blows *towards*, measured from inertial +x towards +y. The sampler's outputs
`wind_x wind_y wind_z` are inertial.

Scales. h and L are in feet inside the standard's formulas, SI at this module's interface. Below
1000 ft: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, sigma_w = 0.1 W20,
sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4, with h clipped to 10 ft. Above 2000 ft:
L = 1750 ft and sigma_u = sigma_v = sigma_w from the standard's probability-of-exceedance chart
(Fig. 7 of MIL-F-8785C) for the curve W20 selects; linear interpolation in h between the two.

Process. Each component is a frozen field convected past the vehicle at V = max(airspeed,
mean wind speed at h, min_airspeed), so it has time scale tau = L / V. The filter state is normalised
to unit stationary variance in a realisation whose stationary covariance does not depend on tau
(u: one unit Ornstein-Uhlenbeck state; v, w: two cascaded unit lags), and the output is sigma(h)
times a fixed combination of it. Each step of any length advances the state exactly,
x <- e^{A h} x + n with n ~ N(0, P - e^{A h} P e^{A^T h}), in closed form, so the samples have exactly
the Dryden variance and autocorrelation at every step size, and a change of h, L or V between steps
leaves the state in its stationary distribution. The derivation is in docs/wind.md.
"""

from __future__ import annotations

import copy
import math
from bisect import bisect_right
from dataclasses import dataclass

import numpy as np

FOOT = 0.3048  # m
KNOT = 1852.0 / 3600.0  # m/s
LOW_ALTITUDE_TOP = 1000.0 * FOOT  # m, top of the low-altitude model
HIGH_ALTITUDE_BOTTOM = 2000.0 * FOOT  # m, bottom of the medium/high-altitude model
MIN_TURBULENCE_HEIGHT = 10.0 * FOOT  # m, h is clipped to this below
HIGH_ALTITUDE_SCALE = 1750.0 * FOOT  # m, L_u = L_v = L_w above 2000 ft
PROFILE_HEIGHTS = (3.0 * FOOT, 1000.0 * FOOT)  # m, range of the standard's logarithmic mean-wind profile
CATEGORY_C_ROUGHNESS = 0.15 * FOOT  # m, z0 of the profile for take-off and landing (category C)
ROUGHNESS_RANGE = (1e-6, PROFILE_HEIGHTS[0])  # m, z0 <= 3 ft keeps the profile >= 0 over its range
LOWEST_MIN_AIRSPEED = 0.1  # m/s, smallest allowed floor of the convection speed
MAX_SEED = 2**31 - 1  # the FMI Integer range

# MIL-F-8785C Fig. 7: RMS turbulence amplitude [ft/s] against altitude [ft] for the probabilities of
# exceedance 1e-2, 1e-3 and 1e-5, which the standard calls light, moderate and severe, as it does
# W20 = 15, 30 and 45 kt at low altitude.
CHART_ALTITUDES_FT = (
    500.0,
    1750.0,
    3750.0,
    7500.0,
    15000.0,
    25000.0,
    35000.0,
    45000.0,
    55000.0,
    65000.0,
    75000.0,
    80000.0,
)
CHART_SIGMA_FT_S = {
    15.0: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    30.0: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    45.0: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}

_SQRT3 = math.sqrt(3.0)
_C1 = _SQRT3 / math.sqrt(2.0)  # output y = C1 z1 + C2 z2 of the transverse filter
_C2 = (1.0 - _SQRT3) / math.sqrt(2.0)
# Below x = 2 h / tau = _SERIES_LIMIT the innovation covariance is summed as a series,
# P(n+1, x) = e^{-x} x^{n+1} / (n+1)! (1 + sum_{j=1..10} x^j (n+1)! / (n+1+j)!): truncation < 2e-17
# relative there, while the closed forms above it lose at most 6 / x^3 ulps (< 5e-14) to cancellation.
_SERIES_LIMIT = 0.25
_P2_SERIES = tuple(math.factorial(2) / math.factorial(2 + j) for j in range(1, 11))
_P3_SERIES = tuple(math.factorial(3) / math.factorial(3 + j) for j in range(1, 11))
_BLOCK = 1024  # normals drawn per refill of a stream (the sequence is the same)


@dataclass(frozen=True)
class DrydenParameters:
    """Parameters of the turbulence model; defaults are the study's (light turbulence, no mean wind)."""

    W20: float = 7.72  # m/s, mean wind at 20 ft: 15/30/45 kt light/moderate/severe
    wind_direction: float = 0.0  # rad, direction the mean wind blows towards, from +x towards +y
    seed: int = 1  # seed of the three independent normal streams (u, v, w)
    mean_wind: bool = False  # add the steady logarithmic mean wind to the turbulence
    roughness_length: float = CATEGORY_C_ROUGHNESS  # m, z0 of the mean-wind profile
    min_airspeed: float = 1.0  # m/s, lowest convection speed V

    def __post_init__(self) -> None:
        checks = (
            (
                math.isfinite(self.W20) and self.W20 >= 0.0,
                f"W20 must be a finite speed >= 0 m/s, got {self.W20}",
            ),
            (math.isfinite(self.wind_direction), f"wind_direction must be finite, got {self.wind_direction}"),
            (
                isinstance(self.seed, int) and 0 <= self.seed <= MAX_SEED,
                f"seed must be an integer in [0, {MAX_SEED}], got {self.seed!r}",
            ),
            (
                ROUGHNESS_RANGE[0] <= self.roughness_length <= ROUGHNESS_RANGE[1],
                f"roughness_length must lie in [{ROUGHNESS_RANGE[0]:g}, {ROUGHNESS_RANGE[1]:.4f}] m, "
                + f"at most 3 ft, got {self.roughness_length}",
            ),
            (
                math.isfinite(self.min_airspeed) and self.min_airspeed >= LOWEST_MIN_AIRSPEED,
                f"min_airspeed must be a finite speed >= {LOWEST_MIN_AIRSPEED} m/s, got {self.min_airspeed}",
            ),
        )
        for ok, message in checks:
            if not ok:
                raise ValueError(message)


@dataclass(frozen=True)
class TurbulenceScales:
    """Scale lengths [m] and intensities [m/s] of the three components at one altitude."""

    L_u: float
    L_v: float
    L_w: float
    sigma_u: float
    sigma_v: float
    sigma_w: float


def high_altitude_sigmas(W20: float) -> tuple[float, ...]:
    """RMS amplitude [m/s] at the chart altitudes for this W20: the chart's light, moderate and severe
    curves at 15, 30 and 45 kt, linear in W20 between them and proportional to W20 outside."""
    knots = W20 / KNOT
    light, moderate, severe = (CHART_SIGMA_FT_S[k] for k in (15.0, 30.0, 45.0))
    if knots <= 15.0:
        row = tuple(s * knots / 15.0 for s in light)
    elif knots <= 30.0:
        f = (knots - 15.0) / 15.0
        row = tuple(a + f * (b - a) for a, b in zip(light, moderate))
    elif knots <= 45.0:
        f = (knots - 30.0) / 15.0
        row = tuple(a + f * (b - a) for a, b in zip(moderate, severe))
    else:
        row = tuple(s * knots / 45.0 for s in severe)
    return tuple(s * FOOT for s in row)


_CHART_ALTITUDES = tuple(a * FOOT for a in CHART_ALTITUDES_FT)


def _chart_sigma(altitude: float, sigmas: tuple[float, ...]) -> float:
    """Linear interpolation of the chart row `sigmas` at `altitude` [m], held beyond its ends."""
    heights = _CHART_ALTITUDES
    if altitude <= heights[0]:
        return sigmas[0]
    if altitude >= heights[-1]:
        return sigmas[-1]
    i = bisect_right(heights, altitude) - 1
    f = (altitude - heights[i]) / (heights[i + 1] - heights[i])
    return sigmas[i] + f * (sigmas[i + 1] - sigmas[i])


class _ScaleModel:
    """L and sigma against altitude for one W20, in plain floats (used every step)."""

    def __init__(self, W20: float) -> None:
        self.W20 = W20
        self.chart = high_altitude_sigmas(W20)
        self.sigma_2000 = _chart_sigma(HIGH_ALTITUDE_BOTTOM, self.chart)

    def scales(self, altitude: float) -> tuple[float, float, float, float]:
        """(L_uv, L_w, sigma_uv, sigma_w) at `altitude` [m]: L_u = L_v, sigma_u = sigma_v."""
        if altitude <= LOW_ALTITUDE_TOP:
            h_ft = max(altitude, MIN_TURBULENCE_HEIGHT) / FOOT
            d04 = (0.177 + 0.000823 * h_ft) ** 0.4
            sigma_w = 0.1 * self.W20
            return h_ft * FOOT / (d04 * d04 * d04), h_ft * FOOT, sigma_w / d04, sigma_w
        if altitude < HIGH_ALTITUDE_BOTTOM:
            # at 1000 ft the low-altitude model gives L = 1000 ft and sigma = 0.1 W20 for all three
            f = (altitude - LOW_ALTITUDE_TOP) / (HIGH_ALTITUDE_BOTTOM - LOW_ALTITUDE_TOP)
            length = LOW_ALTITUDE_TOP + f * (HIGH_ALTITUDE_SCALE - LOW_ALTITUDE_TOP)
            sigma = 0.1 * self.W20 + f * (self.sigma_2000 - 0.1 * self.W20)
            return length, length, sigma, sigma
        sigma = _chart_sigma(altitude, self.chart)
        return HIGH_ALTITUDE_SCALE, HIGH_ALTITUDE_SCALE, sigma, sigma


def turbulence_scales(altitude: float, W20: float) -> TurbulenceScales:
    """Scale lengths and intensities of MIL-F-8785C at `altitude` [m] for the wind `W20` [m/s] at 20 ft."""
    L_uv, L_w, sigma_uv, sigma_w = _ScaleModel(W20).scales(altitude)
    return TurbulenceScales(L_uv, L_uv, L_w, sigma_uv, sigma_uv, sigma_w)


def mean_wind_speed(altitude: float, W20: float, roughness_length: float = CATEGORY_C_ROUGHNESS) -> float:
    """MIL-F-8785C mean wind [m/s]: W20 ln(h / z0) / ln(20 ft / z0), h clipped to its 3..1000 ft range."""
    h = min(max(altitude, PROFILE_HEIGHTS[0]), PROFILE_HEIGHTS[1])
    return W20 * math.log(h / roughness_length) / math.log(20.0 * FOOT / roughness_length)


def longitudinal_psd(frequency: np.ndarray, sigma: float, scale: float) -> np.ndarray:
    """One-sided Dryden spectrum of u: sigma^2 (2 s / pi) / (1 + (s f)^2); integrates to sigma^2.

    Spatial with f = Omega [rad/m] and s = L [m], or temporal with f = omega [rad/s] and s = L / V [s].
    """
    x = np.asarray(frequency, dtype=float) * scale
    return sigma**2 * (2.0 * scale / math.pi) / (1.0 + x * x)


def transverse_psd(frequency: np.ndarray, sigma: float, scale: float) -> np.ndarray:
    """One-sided Dryden spectrum of v or w: sigma^2 (s / pi) (1 + 3 (s f)^2) / (1 + (s f)^2)^2."""
    x2 = (np.asarray(frequency, dtype=float) * scale) ** 2
    return sigma**2 * (scale / math.pi) * (1.0 + 3.0 * x2) / (1.0 + x2) ** 2


def longitudinal_autocorrelation(lag: np.ndarray, sigma: float, scale: float) -> np.ndarray:
    """Autocovariance of u: sigma^2 exp(-|lag| / s) (lag in m with s = L, or in s with s = L / V)."""
    r = np.abs(np.asarray(lag, dtype=float)) / scale
    return sigma**2 * np.exp(-r)


def transverse_autocorrelation(lag: np.ndarray, sigma: float, scale: float) -> np.ndarray:
    """Autocovariance of v or w: sigma^2 (1 - |lag| / (2 s)) exp(-|lag| / s)."""
    r = np.abs(np.asarray(lag, dtype=float)) / scale
    return sigma**2 * (1.0 - 0.5 * r) * np.exp(-r)


def transverse_step(b: float) -> tuple[float, float, float, float]:
    """Exact one-step coefficients of the unit transverse state for b = h / tau > 0.

    State z = (z1, z2): dz1 = -z1/tau dt + sqrt(2/tau) dW, dz2 = (z1 - z2)/tau dt, stationary covariance
    P = [[1, 1/2], [1/2, 1/2]] for every tau. Over one step e^{A h} = e^{-b} [[1, 0], [b, 1]] and the
    innovation covariance is Q = 2 int_0^b e^{-2s} [[1, s], [s, s^2]] ds, i.e. with x = 2b and
    P(n, x) the regularised lower incomplete gamma function, Q = [[P(1,x), P(2,x)/2], [., P(3,x)/2]].
    Below x = _SERIES_LIMIT the P are summed as series (the closed forms lose digits to cancellation
    there); both ways are accurate to better than 1e-13 relative. Returns (e^{-b}, l11, l21, l22),
    the Cholesky factor of Q; l11 = sqrt(1 - e^{-2b}) is also the innovation of the unit u state.
    """
    x = 2.0 * b
    e = math.exp(-b)
    ex = e * e
    if x < _SERIES_LIMIT:
        c, d = _P2_SERIES, _P3_SERIES
        q11 = -math.expm1(-x)
        q12 = (
            0.25
            * ex
            * x
            * x
            * (
                1.0
                + x
                * (
                    c[0]
                    + x
                    * (
                        c[1]
                        + x
                        * (
                            c[2]
                            + x
                            * (
                                c[3]
                                + x * (c[4] + x * (c[5] + x * (c[6] + x * (c[7] + x * (c[8] + x * c[9])))))
                            )
                        )
                    )
                )
            )
        )
        q22 = (
            ex
            * x
            * x
            * x
            / 12.0
            * (
                1.0
                + x
                * (
                    d[0]
                    + x
                    * (
                        d[1]
                        + x
                        * (
                            d[2]
                            + x
                            * (
                                d[3]
                                + x * (d[4] + x * (d[5] + x * (d[6] + x * (d[7] + x * (d[8] + x * d[9])))))
                            )
                        )
                    )
                )
            )
        )
    else:
        q11 = 1.0 - ex
        q12 = 0.5 * (1.0 - ex * (1.0 + x))
        q22 = 0.5 * (1.0 - ex * (1.0 + x + 0.5 * x * x))
    l11 = math.sqrt(q11)
    l21 = q12 / l11
    return e, l11, l21, math.sqrt(max(q22 - l21 * l21, 0.0))


class _NormalStream:
    """One seeded stream of standard normals, drawn in blocks and handed out as plain floats."""

    def __init__(self, seed_sequence: np.random.SeedSequence) -> None:
        self._generator = np.random.Generator(np.random.PCG64(seed_sequence))
        self._buffer: list[float] = []
        self._next = 0

    def __deepcopy__(self, memo: dict) -> _NormalStream:
        """A copy for an FMU state: the generator copied, the drawn block shared, as it is replaced
        by a new list when used up and never changed in place (copying its floats one by one took
        most of the time of saving the Wind FMU's state)."""
        copied = object.__new__(_NormalStream)
        copied._generator = copy.deepcopy(self._generator, memo)
        copied._buffer = self._buffer
        copied._next = self._next
        return copied

    def one(self) -> float:
        if self._next >= len(self._buffer):
            self._buffer = self._generator.standard_normal(_BLOCK).tolist()
            self._next = 0
        self._next += 1
        return self._buffer[self._next - 1]


class DrydenTurbulence:
    """The wind at the vehicle: Dryden turbulence (plus the optional mean wind), inertial frame.

    Construct it with the altitude and airspeed at the start: the state is drawn from the stationary
    distribution, so `wind_x wind_y wind_z` are a valid sample at once. `step(h, altitude, airspeed)`
    advances by h seconds with the inputs held over the step (the co-simulation's zero-order hold).
    """

    def __init__(self, params: DrydenParameters, altitude: float, airspeed: float) -> None:
        self.params = params
        self._scale_model = _ScaleModel(params.W20)
        self._cos = math.cos(params.wind_direction)
        self._sin = math.sin(params.wind_direction)
        streams = np.random.SeedSequence(params.seed).spawn(3)
        self._u_noise, self._v_noise, self._w_noise = (_NormalStream(s) for s in streams)
        self._zu = self._u_noise.one()
        # stationary (z1, z2) ~ N(0, [[1, 1/2], [1/2, 1/2]]), whose Cholesky factor is [[1, 0], [1/2, 1/2]]
        self._zv1 = self._v_noise.one()
        self._zv2 = 0.5 * self._zv1 + 0.5 * self._v_noise.one()
        self._zw1 = self._w_noise.one()
        self._zw2 = 0.5 * self._zw1 + 0.5 * self._w_noise.one()
        self.u = self.v = self.w = 0.0
        self.wind_x = self.wind_y = self.wind_z = 0.0
        self.convection_speed = 0.0
        self.step(0.0, altitude, airspeed)

    def _conditions(self, altitude: float, airspeed: float) -> tuple[float, ...]:
        """(L_uv, L_w, sigma_uv, sigma_w, mean wind, convection speed V) for these inputs."""
        if not (math.isfinite(altitude) and math.isfinite(airspeed)):
            raise ValueError(
                f"altitude and airspeed must be finite, got altitude={altitude}, airspeed={airspeed}"
            )
        L_uv, L_w, sigma_uv, sigma_w = self._scale_model.scales(altitude)
        mean = mean_wind_speed(altitude, self.params.W20, self.params.roughness_length)
        return L_uv, L_w, sigma_uv, sigma_w, mean, max(airspeed, mean, self.params.min_airspeed)

    def step(self, h: float, altitude: float, airspeed: float) -> None:
        """Advance by h [s] with `altitude` [m] and `airspeed` [m/s] held over the step; h = 0 only
        re-evaluates the outputs for new inputs (state and noise streams untouched)."""
        if not (h >= 0.0 and math.isfinite(h)):
            raise ValueError(f"step size must be finite and >= 0 s, got {h}")
        L_uv, L_w, sigma_uv, sigma_w, mean, V = self._conditions(altitude, airspeed)
        if h > 0.0:
            b = h * V / L_uv  # u and v share L, hence b
            e, l11, l21, l22 = transverse_step(b)
            self._zu = e * self._zu + l11 * self._u_noise.one()
            n1, n2 = self._v_noise.one(), self._v_noise.one()
            self._zv1, self._zv2 = (
                e * self._zv1 + l11 * n1,
                e * (b * self._zv1 + self._zv2) + l21 * n1 + l22 * n2,
            )
            b = h * V / L_w
            e, l11, l21, l22 = transverse_step(b)
            n1, n2 = self._w_noise.one(), self._w_noise.one()
            self._zw1, self._zw2 = (
                e * self._zw1 + l11 * n1,
                e * (b * self._zw1 + self._zw2) + l21 * n1 + l22 * n2,
            )
        self.convection_speed = V
        self.u = u = sigma_uv * self._zu
        self.v = v = sigma_uv * (_C1 * self._zv1 + _C2 * self._zv2)
        self.w = sigma_w * (_C1 * self._zw1 + _C2 * self._zw2)
        if self.params.mean_wind:
            u += mean
        self.wind_x = u * self._cos - v * self._sin
        self.wind_y = u * self._sin + v * self._cos
        self.wind_z = self.w
