"""Dryden turbulence of MIL-F-8785C (Eqs. 18-19 of the study): one gust history at any step.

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
times a fixed combination of it. The driving white noise is one standard normal per component and
noise interval [k T, (k + 1) T) of a fixed grid (T = noise_period, from the start), drawn by random
access from (seed, k), held over its interval (scaled to unit intensity) and integrated exactly by
the filters' zero-order-hold solution over any piece of an interval: the wind at a time depends on
the seed, the parameters and the inputs, not on the communication steps taken to reach it. Held
noise band-limits the spectrum near 1 / (2 T); for T << tau the variance and the sampled spectrum are
Dryden's to O((T / tau)^2) (5e-4 at the shortest tau of the tests). The derivation is in docs/wind.md.
"""

from __future__ import annotations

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
# Below b = _SERIES_LIMIT the hold coefficient 1 - e^{-b} (1 + b) is summed as its series
# e^{-b} b^2 (1/2 + b/6 + ...) to b^7 (truncation < 1e-16 relative there).
_SERIES_LIMIT = 0.01
_HOLD_SERIES = tuple(1.0 / math.factorial(n) for n in range(2, 8))
_BLOCK = 1024  # noise intervals per block of the random-access noise
_NOISE_KEY, _INITIAL_KEY = 0, 1  # spawn keys of the noise blocks and of the initial state
_GRID_SNAP = 1e-9  # an end time this close (in noise periods) to a noise grid point is on it
NOISE_PERIOD_RANGE = (1e-4, 0.1)  # s, allowed noise_period


@dataclass(frozen=True)
class DrydenParameters:
    """Parameters of the turbulence model; defaults are the study's (light turbulence, no mean wind)."""

    W20: float = 7.72  # m/s, mean wind at 20 ft: 15/30/45 kt light/moderate/severe
    wind_direction: float = 0.0  # rad, direction the mean wind blows towards, from +x towards +y
    seed: int = 1  # seed of the three independent normal streams (u, v, w)
    mean_wind: bool = False  # add the steady logarithmic mean wind to the turbulence
    roughness_length: float = CATEGORY_C_ROUGHNESS  # m, z0 of the mean-wind profile
    min_airspeed: float = 1.0  # m/s, lowest convection speed V
    noise_period: float = 0.002  # s, period of the internal white-noise grid (independent of any step)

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
            (
                NOISE_PERIOD_RANGE[0] <= self.noise_period <= NOISE_PERIOD_RANGE[1],
                f"noise_period must lie in [{NOISE_PERIOD_RANGE[0]:g}, {NOISE_PERIOD_RANGE[1]:g}] s, "
                + f"got {self.noise_period}",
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


def segment_coefficients(b: float) -> tuple[float, float, float]:
    """Exact zero-order-hold coefficients of the unit filters over a stretch b = d / tau >= 0 with the
    noise held constant: (e^{-b}, 1 - e^{-b}, 1 - e^{-b} (1 + b)).

    With the forcing q held, the u state goes z <- e z + (1 - e) q, the transverse state
    (z1, z2) <- (e z1 + (1 - e) q, e (b z1 + z2) + (1 - e (1 + b)) q): the exact solution of
    dz1 = (q - z1) / tau, dz2 = (z1 - z2) / tau. The last coefficient is a difference of nearly
    equal numbers for small b, so below b = 0.01 it is summed as e^{-b} b^2 (1/2 + b/6 + ...)
    (truncation < 1e-16 relative there, cancellation above it < 5e-14).
    """
    e = math.exp(-b)
    if b < _SERIES_LIMIT:
        c = _HOLD_SERIES
        ramp = e * b * b * (c[0] + b * (c[1] + b * (c[2] + b * (c[3] + b * (c[4] + b * c[5])))))
    else:
        ramp = 1.0 - e * (1.0 + b)
    return e, -math.expm1(-b), ramp


class _GridNoise:
    """The standard normals (xi_u, xi_v, xi_w) of noise interval k, a pure function of (seed, k).

    Interval k's normals are row k mod _BLOCK of block k // _BLOCK, drawn by PCG64 from
    SeedSequence(seed, spawn_key=(_NOISE_KEY, k // _BLOCK)): any k is reached without drawing the
    ones before it. The block in hand is a cache, left out of copies and pickles (an FMU state
    is the filter state and the time; the block is drawn again when needed).
    """

    def __init__(self, seed: int) -> None:
        self._seed = seed
        self._block_index = -1
        self._block: list[tuple[float, float, float]] = []

    def __getstate__(self) -> dict:
        return {"_seed": self._seed, "_block_index": -1, "_block": []}

    def at(self, k: int) -> tuple[float, float, float]:
        block, row = divmod(k, _BLOCK)
        if block != self._block_index:
            sequence = np.random.SeedSequence(self._seed, spawn_key=(_NOISE_KEY, block))
            normals = np.random.Generator(np.random.PCG64(sequence)).standard_normal((_BLOCK, 3))
            self._block = [tuple(r) for r in normals.tolist()]
            self._block_index = block
        return self._block[row]


def initial_normals(seed: int) -> list[float]:
    """The five standard normals of the stationary initial state (u; v1, v2; w1, w2) for this seed."""
    sequence = np.random.SeedSequence(seed, spawn_key=(_INITIAL_KEY,))
    return np.random.Generator(np.random.PCG64(sequence)).standard_normal(5).tolist()


class DrydenTurbulence:
    """The wind at the vehicle: Dryden turbulence (plus the optional mean wind), inertial frame.

    Construct it with the altitude and airspeed at the start (time 0): the state is drawn from the
    stationary distribution, so `wind_x wind_y wind_z` are a valid sample at once.
    `advance_to(t, altitude, airspeed)` moves to time t [s since the start] with the inputs held
    (the co-simulation's zero-order hold); `step(h, ...)` is `advance_to(time + h, ...)`. The white
    noise is held over the intervals [k T, (k + 1) T) of its own grid (T = `noise_period`) and
    the filters are integrated exactly over each piece of a step, so the wind at a time does not
    depend on the steps taken to reach it (for the same inputs).
    """

    def __init__(self, params: DrydenParameters, altitude: float, airspeed: float) -> None:
        self.params = params
        self._scale_model = _ScaleModel(params.W20)
        self._cos = math.cos(params.wind_direction)
        self._sin = math.sin(params.wind_direction)
        self._period = params.noise_period
        self._noise = _GridNoise(params.seed)
        # stationary (z1, z2) ~ N(0, [[1, 1/2], [1/2, 1/2]]), whose Cholesky factor is [[1, 0], [1/2, 1/2]]
        n = initial_normals(params.seed)
        self._zu = n[0]
        self._zv1, self._zv2 = n[1], 0.5 * n[1] + 0.5 * n[2]
        self._zw1, self._zw2 = n[3], 0.5 * n[3] + 0.5 * n[4]
        self.time = 0.0  # s since the start
        self._interval = 0  # the noise interval k that the next advance starts in
        self.u = self.v = self.w = 0.0
        self.wind_x = self.wind_y = self.wind_z = 0.0
        self.convection_speed = 0.0
        self.advance_to(0.0, altitude, airspeed)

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
        re-evaluates the outputs for new inputs."""
        if not (h >= 0.0 and math.isfinite(h)):
            raise ValueError(f"step size must be finite and >= 0 s, got {h}")
        self.advance_to(self.time + h, altitude, airspeed)

    def advance_to(self, t_end: float, altitude: float, airspeed: float) -> None:
        """Advance to `t_end` [s since the start] with the inputs held; t_end = time only
        re-evaluates the outputs for new inputs (state untouched)."""
        if not (math.isfinite(t_end) and t_end >= self.time):
            raise ValueError(f"step size must be finite and >= 0 s, got an end {t_end} before {self.time}")
        L_uv, L_w, sigma_uv, sigma_w, mean, V = self._conditions(altitude, airspeed)
        if t_end > self.time:
            self._integrate(t_end, V / L_uv, V / L_w)
        self.convection_speed = V
        self.u = u = sigma_uv * self._zu
        self.v = v = sigma_uv * (_C1 * self._zv1 + _C2 * self._zv2)
        self.w = sigma_w * (_C1 * self._zw1 + _C2 * self._zw2)
        if self.params.mean_wind:
            u += mean
        self.wind_x = u * self._cos - v * self._sin
        self.wind_y = u * self._sin + v * self._cos
        self.wind_z = self.w

    def _integrate(self, t_end: float, rate_uv: float, rate_w: float) -> None:
        """The filters from `time` to `t_end`, piece by piece between noise grid points, exactly.

        The held noise of interval k is xi_k / sqrt(T) (unit-intensity white noise on the grid), so
        the forcing of a unit filter with time scale tau is q = sqrt(2 tau / T) xi_k. A whole interval
        is one piece of length T exactly (its coefficients computed once per call), so the pieces and
        their arithmetic do not depend on where the steps began or ended.
        """
        period = self._period
        snap = _GRID_SNAP * period
        gain_uv = math.sqrt(2.0 / (rate_uv * period))
        gain_w = math.sqrt(2.0 / (rate_w * period))
        noise = self._noise.at
        zu, zv1, zv2, zw1, zw2 = self._zu, self._zv1, self._zv2, self._zw1, self._zw2
        whole: tuple[float, ...] | None = None
        t, k = self.time, self._interval
        while t < t_end:
            start, boundary = k * period, (k + 1) * period
            reaches = t_end >= boundary - snap
            if reaches and t <= start + snap:
                if whole is None:
                    whole = (period * rate_uv, *segment_coefficients(period * rate_uv))
                    whole += (period * rate_w, *segment_coefficients(period * rate_w))
                b_uv, e_uv, rise_uv, ramp_uv, b_w, e_w, rise_w, ramp_w = whole
            else:
                d = (min(t_end, boundary) if reaches else t_end) - t
                b_uv, b_w = d * rate_uv, d * rate_w
                e_uv, rise_uv, ramp_uv = segment_coefficients(b_uv)
                e_w, rise_w, ramp_w = segment_coefficients(b_w)
            xu, xv, xw = noise(k)
            zu = e_uv * zu + rise_uv * gain_uv * xu
            q = gain_uv * xv
            zv1, zv2 = e_uv * zv1 + rise_uv * q, e_uv * (b_uv * zv1 + zv2) + ramp_uv * q
            q = gain_w * xw
            zw1, zw2 = e_w * zw1 + rise_w * q, e_w * (b_w * zw1 + zw2) + ramp_w * q
            if reaches:
                k += 1
                t = boundary if t_end > boundary + snap else t_end
            else:
                t = t_end
        self._zu, self._zv1, self._zv2, self._zw1, self._zw2 = zu, zv1, zv2, zw1, zw2
        self.time, self._interval = t_end, k
