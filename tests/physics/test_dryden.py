"""Physics tests of the Dryden core `vtol_physics.dryden` against MIL-F-8785C and stochastic theory.

Statistical tolerances are 4 standard errors (a false failure about once in 16 000 checks for an
arbitrary choice of seeds), the standard errors derived from the run length and the analytic
autocorrelation of the process (constant steps), or from batch means over batches much longer than
the correlation time (variable steps). Each such test also asserts that its tolerance is small
enough to catch a real error (a wrong noise scaling changes a variance by far more).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import scipy.linalg
import scipy.signal
from scipy.integrate import quad
from vtol_physics.dryden import (
    FOOT,
    KNOT,
    DrydenParameters,
    DrydenTurbulence,
    longitudinal_autocorrelation,
    longitudinal_psd,
    mean_wind_speed,
    segment_coefficients,
    transverse_autocorrelation,
    transverse_psd,
    turbulence_scales,
)

W20 = 7.72
# long runs: h = 1 m is clipped to 10 ft, so L_u = L_v = 23.0548 m, L_w = 3.048 m (hand values below);
# the airspeed exceeds the mean wind there (6.6 m/s), so V = 15 m/s: tau_u = 1.537 s, tau_w = 0.2032 s
ALTITUDE, AIRSPEED = 1.0, 15.0
L_UV, L_W, SIGMA_UV, SIGMA_W = 23.0548, 3.048, 1.51542, 0.772
TAU_UV, TAU_W = L_UV / AIRSPEED, L_W / AIRSPEED
SEEDS = (1, 2, 3, 4, 5, 6)
DURATION = 3000.0  # s per seed: >= 2000 correlation times of u
STEPS = (0.01, 0.05)  # s, the two communication steps
N_SE = 4.0  # tolerance in standard errors
COMPONENTS = ("u", "v", "w")


def autocorrelation(component: str, lag_s: np.ndarray) -> np.ndarray:
    """Analytic autocorrelation coefficient of a component of the long runs at lags in seconds."""
    if component == "u":
        return longitudinal_autocorrelation(lag_s, 1.0, TAU_UV)
    return transverse_autocorrelation(lag_s, 1.0, TAU_UV if component == "v" else TAU_W)


def sigma_of(component: str) -> float:
    return SIGMA_W if component == "w" else SIGMA_UV


def simulate(
    params: DrydenParameters, steps: np.ndarray, altitudes: np.ndarray, airspeeds: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Run the core; rows of (wind_x, wind_y, wind_z) at t0 and after each step, and the V of each step."""
    core = DrydenTurbulence(params, float(altitudes[0]), float(airspeeds[0]))
    rows = [(core.wind_x, core.wind_y, core.wind_z)]
    speeds = []
    step = core.step
    for h, altitude, airspeed in zip(steps.tolist(), altitudes.tolist(), airspeeds.tolist()):
        step(h, altitude, airspeed)
        rows.append((core.wind_x, core.wind_y, core.wind_z))
        speeds.append(core.convection_speed)
    return np.array(rows), np.array(speeds)


def constant_run(seed: int, dt: float, duration: float = DURATION, **params) -> np.ndarray:
    n = round(duration / dt)
    wind, _ = simulate(
        DrydenParameters(W20=W20, seed=seed, **params),
        np.full(n, dt),
        np.full(n, ALTITUDE),
        np.full(n, AIRSPEED),
    )
    return wind


@pytest.fixture(scope="module")
def long_runs() -> dict[float, np.ndarray]:
    """Per step size: array (seed, sample, component u/v/w), wind_direction 0 so that x, y, z = u, v, w."""
    return {dt: np.stack([constant_run(seed, dt) for seed in SEEDS]) for dt in STEPS}


def sum_rho(rho: np.ndarray, n: int) -> float:
    """sum over |k| < n of (1 - |k|/n) rho_k, given rho_k for k = 0, 1, ... (negligible beyond)."""
    k = np.arange(len(rho))
    return float(rho[0] + 2.0 * np.sum((1.0 - k[1:] / n) * rho[1:]))


def lag_coefficients(component: str, dt: float, n: int) -> np.ndarray:
    lags = np.arange(min(n, int(60.0 * TAU_UV / dt)))
    return autocorrelation(component, lags * dt)


# -- scales and the mean-wind profile: hand-computed values --------------------------------------------
# low altitude (Eqs. 18-19, h in ft): d = 0.177 + 0.000823 h, L_u = h / d^1.2, sigma_u = 0.1 W20 / d^0.4
#   h = 10 ft:   d = 0.18523, L_u = 75.639 ft = 23.0548 m, sigma_u = 0.772 / 0.50943 = 1.51542 m/s
#   h = 100 ft:  d = 0.2593,  L_u = 505.17 ft = 153.976 m, sigma_u = 1.32464 m/s
#   h = 500 ft:  d = 0.5885,  L_u = 944.66 ft = 287.932 m, sigma_u = 0.954374 m/s
#   h = 1000 ft: d = 1,       L_u = L_w = 1000 ft = 304.8 m, sigma_u = sigma_w = 0.772 m/s
# above 2000 ft (MIL-F-8785C Fig. 7, 15 kt = light = 1e-2 curve, ft/s at 1750/3750/7500 ft: 6.9/7.4/6.7):
#   2000 ft: 6.9 + 0.5 * 250/2000 = 6.9625 ft/s = 2.12217 m/s
#   5000 ft: 7.4 - 0.7/3 = 7.16667 ft/s = 2.18440 m/s
#   1500 ft (halfway): L = (1000 + 1750)/2 ft = 419.1 m, sigma = (0.771667 + 2.12217)/2 = 1.44692 m/s
#   30 kt (1e-3 curve) at 5000 ft: 10.6 - 0.5/3 = 10.4333 ft/s = 3.18008 m/s
#   45 kt (1e-5 curve) at 2000 ft: 17.6 + 5.4/8 = 18.275 ft/s = 5.57022 m/s
SCALE_CASES = [  # altitude [m], W20 [m/s], L_u = L_v, L_w [m], sigma_u = sigma_v, sigma_w [m/s]
    (-5.0, 7.72, 23.0548, 3.048, 1.51542, 0.772),  # below ground: clipped to 10 ft
    (1.0, 7.72, 23.0548, 3.048, 1.51542, 0.772),  # below 10 ft: clipped
    (10 * FOOT, 7.72, 23.0548, 3.048, 1.51542, 0.772),
    (100 * FOOT, 7.72, 153.976, 30.48, 1.32464, 0.772),
    (500 * FOOT, 7.72, 287.932, 152.4, 0.954374, 0.772),
    (1000 * FOOT, 7.72, 304.8, 304.8, 0.772, 0.772),
    (1500 * FOOT, 15 * KNOT, 419.1, 419.1, 1.44692, 1.44692),
    (2000 * FOOT, 15 * KNOT, 533.4, 533.4, 2.12217, 2.12217),
    (5000 * FOOT, 15 * KNOT, 533.4, 533.4, 2.18440, 2.18440),
    (5000 * FOOT, 30 * KNOT, 533.4, 533.4, 3.18008, 3.18008),
    (2000 * FOOT, 45 * KNOT, 533.4, 533.4, 5.57022, 5.57022),
]


@pytest.mark.parametrize("altitude, w20, L_uv, L_w, sigma_uv, sigma_w", SCALE_CASES)
def test_scales_against_hand_values(altitude, w20, L_uv, L_w, sigma_uv, sigma_w):
    """L and sigma of Eqs. 18-19, the clip, the 1000-2000 ft band and the chart (2e-5: the literals'
    rounding)."""
    s = turbulence_scales(altitude, w20)
    assert (s.L_u, s.L_v, s.L_w) == pytest.approx((L_uv, L_uv, L_w), rel=2e-5)
    assert (s.sigma_u, s.sigma_v, s.sigma_w) == pytest.approx((sigma_uv, sigma_uv, sigma_w), rel=2e-5)


@pytest.mark.parametrize("edge", [1000 * FOOT, 2000 * FOOT])
@pytest.mark.parametrize("w20", [5.0, 7.72, 15.4, 23.2, 30.0])
def test_scales_continuous_at_band_edges(edge, w20):
    """No jump where the low-altitude model hands over to the interpolation and that to the chart
    (1e-6 relative for a 1 mm step in altitude; the slopes are below 1e-2 per m)."""
    below, above = turbulence_scales(edge - 5e-4, w20), turbulence_scales(edge + 5e-4, w20)
    for name in ("L_u", "L_w", "sigma_u", "sigma_w"):
        assert getattr(above, name) == pytest.approx(getattr(below, name), rel=1e-5, abs=1e-12), name


@pytest.mark.parametrize(
    "altitude, expected",
    [
        (20 * FOOT, 7.72),  # the definition of W20
        (100 * FOOT, 10.259390),  # 7.72 ln(100/0.15) / ln(20/0.15) = 7.72 * 6.502290 / 4.892852
        (0.1, 4.726702),  # below 3 ft: clipped to 3 ft, 7.72 ln(20) / ln(133.33)
        (3000 * FOOT, 13.892436),  # above 1000 ft: held at 1000 ft
    ],
)
def test_mean_wind_profile(altitude, expected):
    """MIL-F-8785C logarithmic profile with z0 = 0.15 ft (category C); 1e-6: rounding of the literals."""
    assert mean_wind_speed(altitude, 7.72) == pytest.approx(expected, rel=1e-6)


# -- the analytic spectra and the exact discretisation --------------------------------------------
@pytest.mark.parametrize(
    "psd, acf",
    [(longitudinal_psd, longitudinal_autocorrelation), (transverse_psd, transverse_autocorrelation)],
)
def test_spectra_are_the_fourier_pairs_of_the_autocorrelations(psd, acf):
    """One-sided PSD integrates to sigma^2 and R(t) = int_0^inf Phi(omega) cos(omega t) d omega
    (quadrature to 1e-9; the test's tolerance 1e-7 leaves room for the oscillatory integrals)."""
    sigma, scale = 1.3, 2.5
    total = quad(lambda w: psd(w, sigma, scale), 0.0, np.inf, epsabs=1e-12)[0]
    assert total == pytest.approx(sigma**2, rel=1e-9)
    for lag in (0.3, 1.0, 4.0):
        value = quad(lambda w: psd(w, sigma, scale), 0.0, np.inf, weight="cos", wvar=lag, epsabs=1e-12)[0]
        assert value == pytest.approx(float(acf(lag, sigma, scale)), rel=1e-7, abs=1e-10)


def transverse_state_space(tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The core's unit transverse realisation: dz = A z dt + B dW, y = C z (see segment_coefficients)."""
    a = 1.0 / tau
    c = np.array([[math.sqrt(3.0), 1.0 - math.sqrt(3.0)]]) / math.sqrt(2.0)
    return np.array([[-a, 0.0], [a, -a]]), np.array([[math.sqrt(2.0 * a)], [0.0]]), c


@pytest.mark.parametrize("tau", [0.05, 1.0, 40.0])
def test_transverse_realisation_is_dryden(tau):
    """The realisation has the Dryden shape |C (i w - A)^-1 B|^2 / pi = Phi_v(w) with sigma = 1, and its
    stationary covariance (scipy's Lyapunov solver) is the tau-independent P = [[1, 1/2], [1/2, 1/2]]."""
    A, B, C = transverse_state_space(tau)
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    np.testing.assert_allclose(P, [[1.0, 0.5], [0.5, 0.5]], rtol=1e-12)
    omega = np.geomspace(1e-3, 1e3, 25) / tau
    gain = np.array([(C @ np.linalg.solve(1j * w * np.eye(2) - A, B))[0, 0] for w in omega])
    np.testing.assert_allclose(np.abs(gain) ** 2 / math.pi, transverse_psd(omega, 1.0, tau), rtol=1e-12)


@pytest.mark.parametrize("b", [0.0, 1e-9, 1e-6, 1e-3, 0.0099, 0.0101, 0.03, 0.7, 3.0, 40.0])
def test_segment_coefficients_are_the_exact_hold_solution(b):
    """Over a stretch d = b tau with the forcing held: e^{A d} against scipy's expm, and the forced
    response int_0^d e^{A s} ds (A tau) against the quadrature of the matrix exponential (1e-12)."""
    tau = 0.8
    d = b * tau
    A, _, _ = transverse_state_space(tau)
    e, rise, ramp = segment_coefficients(b)
    np.testing.assert_allclose(
        e * np.array([[1.0, 0.0], [b, 1.0]]), scipy.linalg.expm(A * d), rtol=1e-12, atol=1e-15
    )

    def response(i: int) -> float:
        return quad(lambda s: float((scipy.linalg.expm(A * s) @ [1.0, 0.0])[i]), 0.0, d, epsrel=1e-14)[0]

    # the unit forcing q enters z1 as q / tau
    assert rise == pytest.approx(response(0) / tau, rel=1e-12, abs=1e-300)
    assert ramp == pytest.approx(response(1) / tau, rel=1e-12, abs=1e-300)


def grid_points(step: float, stop: float) -> np.ndarray:
    return np.arange(1, round(stop / step) + 1) * step


def wind_at(points: np.ndarray, altitude=ALTITUDE, airspeed=AIRSPEED, **params) -> dict[float, np.ndarray]:
    """(wind_x, wind_y, wind_z) at each end time of `points`, the inputs held constant, keyed by the
    time rounded to 1 ns (the common times of different grids)."""
    core = DrydenTurbulence(DrydenParameters(W20=W20, seed=9, **params), altitude, airspeed)
    out = {}
    for t in points.tolist():
        core.advance_to(t, altitude, airspeed)
        out[round(t, 9)] = np.array((core.wind_x, core.wind_y, core.wind_z))
    return out


def largest_difference(a: dict[float, np.ndarray], b: dict[float, np.ndarray]) -> tuple[int, float]:
    common = sorted(set(a) & set(b))
    return len(common), max(float(np.max(np.abs(a[t] - b[t]))) for t in common)


@pytest.mark.parametrize("noise_period", [0.01, 0.004])
def test_one_gust_history_at_any_step(noise_period):
    """Steps of 5, 10, 20 ms, 3 ms (off the noise grid), and variable steps (1 ... 50 ms, random,
    through the 50 ms points) see the same wind at their common times over 20 s: to rounding
    (1e-11 m/s over thousands of pieces; a different noise draw would differ by about sigma)."""
    stop = 20.0
    reference = wind_at(grid_points(0.01, stop), noise_period=noise_period)
    rng = np.random.default_rng(3)
    variable = np.unique(np.concatenate([grid_points(0.05, stop), rng.uniform(0.0, stop, 2000)]))
    for points in (grid_points(0.005, stop), grid_points(0.02, stop), grid_points(0.003, stop), variable):
        count, difference = largest_difference(reference, wind_at(points, noise_period=noise_period))
        assert count >= 200 and difference < 1e-11, (count, difference)
    other_seed = DrydenTurbulence(DrydenParameters(W20=W20, seed=10), ALTITUDE, AIRSPEED)
    other_seed.advance_to(stop, ALTITUDE, AIRSPEED)
    assert abs(other_seed.wind_x - reference[stop][0]) > 1e-6


def test_the_gust_history_is_the_held_noise_solution():
    """An independent reference: the u filter integrated by scipy's solve_ivp with the noise of each
    interval held (the core's own normals) matches the core to 1e-9 (the ODE solver's tolerance)."""
    from scipy.integrate import solve_ivp

    period, stop = 0.01, 2.0
    scales = turbulence_scales(ALTITUDE, W20)  # exact, not the rounded literals
    tau = scales.L_u / AIRSPEED
    core = DrydenTurbulence(DrydenParameters(W20=W20, seed=9, noise_period=period), ALTITUDE, AIRSPEED)
    z0, xi = core._zu, [core._noise.at(k)[0] for k in range(round(stop / period))]
    points = grid_points(0.007, 1.995)  # 285 points, 1 in 10 on the noise grid
    got = np.array([(core.advance_to(t, ALTITUDE, AIRSPEED), core.u)[1] for t in points.tolist()])

    edges = np.arange(0, round(stop / period) + 1) * period
    z, expected = np.array([z0]), []
    for k, (lo, hi) in enumerate(itertools.pairwise(edges.tolist())):
        q = math.sqrt(2.0 * tau / period) * xi[k]
        inside = points[(points > lo) & (points < hi - 1e-12)]
        sol = solve_ivp(
            lambda t, y, q=q: (q - y) / tau, (lo, hi), z, t_eval=[*inside, hi], rtol=1e-12, atol=1e-14
        )
        expected.extend(sol.y[0, : len(inside)].tolist())
        z = sol.y[:, -1]
        if np.any(np.abs(points - hi) <= 1e-12):
            expected.append(float(z[0]))
    np.testing.assert_allclose(got, scales.sigma_u * np.array(expected), rtol=0, atol=1e-9)


# -- long runs: variance, PSD, correlations -----------------------------------------------------------
@pytest.mark.parametrize("dt", STEPS)
@pytest.mark.parametrize("index, component", list(enumerate(COMPONENTS)))
@pytest.mark.slow
def test_variance_matches_eq19(long_runs, dt, index, component):
    """Mean square of each component = sigma^2 of Eq. 19, at both steps; the mean is 0.

    Standard error of the pooled variance: sigma^2 sqrt(2 sum_k (1-|k|/N) rho_k^2 / (N S)) for S seeds of
    N samples (Gaussian process, rho its analytic autocorrelation)."""
    x = long_runs[dt][:, :, index]
    n_seeds, n = x.shape
    rho = lag_coefficients(component, dt, n)
    se_var = math.sqrt(2.0 * sum_rho(rho**2, n) / (n * n_seeds))
    se_mean = math.sqrt(sum_rho(rho, n) / (n * n_seeds))
    assert se_var < 0.02, "run too short to detect a 10 % variance error"
    sigma = sigma_of(component)
    variance_error = np.mean(x**2) / sigma**2 - 1.0
    assert abs(variance_error) < N_SE * se_var, f"variance off by {variance_error:+.4f} (SE {se_var:.4f})"
    assert abs(np.mean(x) / sigma) < N_SE * se_mean


def folded_psd_hz(component: str, f: np.ndarray, fs: float, images: int = 1000) -> np.ndarray:
    """The analytic one-sided Dryden spectrum in time frequency, per Hz (2 pi Phi(2 pi f)), folded about
    the Nyquist frequency as sampling at fs does: sum_k Phi(|f + k fs|). Truncation error < 1 / (2 images)
    of the value at Nyquist (the spectra fall as f^-2)."""
    k = np.arange(-images, images + 1)[:, None]
    omega = 2.0 * math.pi * np.abs(f[None, :] + k * fs)
    if component == "u":
        phi = longitudinal_psd(omega, 1.0, TAU_UV)
    else:
        phi = transverse_psd(omega, 1.0, TAU_UV if component == "v" else TAU_W)
    return 2.0 * math.pi * phi.sum(axis=0)


def expected_welch(component: str, dt: float, window: np.ndarray) -> np.ndarray:
    """Exact expectation of the Welch estimate (density, one-sided) for the analytic autocorrelation:
    2 sum_n c_w(n) R(n dt) e^{-2 pi i k n / M} / (fs sum w^2), c_w the window's autocorrelation."""
    m = len(window)
    lags = np.arange(m)
    c_w = np.correlate(window, window, mode="full")[m - 1 :]
    r = autocorrelation(component, lags * dt) * c_w
    circular = np.concatenate([r, [0.0], r[:0:-1]])
    spectrum = np.fft.fft(circular).real[::2][: m // 2 + 1]
    return 2.0 * spectrum * dt / np.sum(window**2)


def welch_standard_error_factor(window: np.ndarray, n_segments: int) -> tuple[float, np.ndarray]:
    """(overlap variance factor 1 + 2 (1 - 1/K) c^2 for 50 % overlap, bin-to-bin correlation rho_w(j)) for
    Welch estimates of a locally flat spectrum of Gaussian data, from the window itself."""
    m = len(window)
    c = np.sum(window[: m // 2] * window[m // 2 :]) / np.sum(window**2)
    rho_bins = np.abs(np.fft.fft(window**2)) ** 2 / np.sum(window**2) ** 2
    return 1.0 + 2.0 * (1.0 - 1.0 / n_segments) * c**2, rho_bins


@pytest.mark.parametrize("dt", STEPS)
@pytest.mark.parametrize("index, component", list(enumerate(COMPONENTS)))
@pytest.mark.slow
def test_welch_psd_matches_dryden_spectrum(long_runs, dt, index, component):
    """Welch PSD over log-spaced bands from 4 bins to Nyquist against the folded analytic spectrum.

    Per band: tolerance = 4 SE + |bias|. SE from the number of segments (all seeds), the overlap and
    the bins' correlation, derived from the window; bias = the exact expectation of the Welch
    estimate (window smoothing of the analytic spectrum) against the analytic spectrum itself."""
    x = long_runs[dt][:, :, index] / sigma_of(component)
    nperseg = 8192 if dt == 0.01 else 2048  # ~82 s / ~102 s segments: bins of 1/8 of the u corner
    fs = 1.0 / dt
    f, p = scipy.signal.welch(
        x, fs=fs, window="hann", nperseg=nperseg, noverlap=nperseg // 2, detrend=False, axis=-1
    )
    p = p.mean(axis=0)
    window = scipy.signal.get_window("hann", nperseg)
    n_segments = (x.shape[1] - nperseg) // (nperseg // 2) + 1
    overlap, rho_bins = welch_standard_error_factor(window, n_segments)
    reference = folded_psd_hz(component, f, fs)
    expectation = expected_welch(component, dt, window)
    edges = np.geomspace(4 * f[1], f[-2], 13)
    worst = 0.0
    for lo, hi in itertools.pairwise(edges):
        band = np.nonzero((f >= lo) & (f < hi))[0]
        j = np.abs(band[:, None] - band[None, :])
        se = math.sqrt(overlap * rho_bins[j].sum() / (len(band) ** 2 * n_segments * len(SEEDS)))
        bias = np.mean(expectation[band] / reference[band]) - 1.0
        error = np.mean(p[band] / reference[band]) - 1.0
        assert se < 0.05, "too few segments to detect a 20 % spectral error"
        assert abs(error) < N_SE * se + abs(bias), (
            f"{component} band {lo:.3g}-{hi:.3g} Hz: PSD off by {error:+.3f} (SE {se:.3f}, bias {bias:+.3f})"
        )
        worst = max(worst, abs(error))
    print(f"{component} dt={dt}: largest band error of the Welch PSD {worst:.3f}")


@pytest.mark.parametrize("dt", STEPS)
@pytest.mark.parametrize("pair", [(0, 1), (0, 2), (1, 2)])
@pytest.mark.slow
def test_components_uncorrelated(long_runs, dt, pair):
    """u, v, w mutually uncorrelated: zero-lag correlation within 4 SE, Var(r) = sum_k rho_x rho_y / N."""
    i, j = pair
    x, y = long_runs[dt][:, :, i], long_runs[dt][:, :, j]
    n = x.shape[1]
    r = np.mean(np.sum(x * y, axis=1) / np.sqrt(np.sum(x**2, axis=1) * np.sum(y**2, axis=1)))
    rho_x, rho_y = lag_coefficients(COMPONENTS[i], dt, n), lag_coefficients(COMPONENTS[j], dt, n)
    se = math.sqrt(sum_rho(rho_x * rho_y, n) / (n * len(SEEDS)))
    assert abs(r) < N_SE * se


@pytest.mark.parametrize("index, component", list(enumerate(COMPONENTS)))
@pytest.mark.slow
def test_different_seeds_uncorrelated(long_runs, index, component):
    """Each pair of seeds gives uncorrelated streams: |r| < 4 SE per pair, Var(r) = sum_k rho_k^2 / N."""
    x = long_runs[0.05][:, :, index]
    n = x.shape[1]
    se = math.sqrt(sum_rho(lag_coefficients(component, 0.05, n) ** 2, n) / n)
    for a in range(len(SEEDS)):
        for b in range(a + 1, len(SEEDS)):
            r = np.sum(x[a] * x[b]) / math.sqrt(np.sum(x[a] ** 2) * np.sum(x[b] ** 2))
            assert abs(r) < N_SE * se, f"seeds {SEEDS[a]} and {SEEDS[b]}: r = {r:.4f}"


def test_same_seed_same_bytes():
    """Same seed and inputs: identical bytes, with inputs and steps that vary."""
    rng = np.random.default_rng(7)
    steps, altitudes, airspeeds = (
        rng.uniform(1e-3, 0.1, 3000),
        rng.uniform(0.0, 800.0, 3000),
        rng.uniform(0.0, 30.0, 3000),
    )
    first, _ = simulate(DrydenParameters(seed=42), steps, altitudes, airspeeds)
    second, _ = simulate(DrydenParameters(seed=42), steps, altitudes, airspeeds)
    other, _ = simulate(DrydenParameters(seed=43), steps, altitudes, airspeeds)
    assert first.tobytes() == second.tobytes()
    assert not np.any(first == other)


def test_initial_sample_is_stationary():
    """Outputs at t = 0 are a draw from the stationary distribution: over 4000 seeds the mean squares are
    sigma^2 within 4 SE, SE = sqrt(2 / 4000) = 2.2 % (independent Gaussian draws)."""
    n = 4000
    first = np.empty((n, 3))
    for seed in range(n):
        core = DrydenTurbulence(DrydenParameters(W20=W20, seed=seed), ALTITUDE, AIRSPEED)
        first[seed] = core.wind_x, core.wind_y, core.wind_z
    sigmas = np.array([SIGMA_UV, SIGMA_UV, SIGMA_W])
    np.testing.assert_allclose(np.mean(first**2, axis=0) / sigmas**2, 1.0, atol=N_SE * math.sqrt(2.0 / n))


# -- variable steps, varying altitude and airspeed ------------------------------------------------
def batch_se(values: np.ndarray, batches: int = 40) -> float:
    """Standard error of the mean of a correlated series by batch means (batches >> correlation time)."""
    means = np.array([b.mean() for b in np.array_split(values, batches)])
    return float(means.std(ddof=1) / math.sqrt(batches))


@pytest.mark.slow
def test_variable_steps_keep_the_statistics():
    """Steps drawn uniformly in [1, 100] ms while altitude (0..20 m) and airspeed (20..40 m/s) vary, so
    that L, sigma and V change between steps: the outputs divided by sigma(h) have unit mean square
    (4 SE, batch means). How the state moves over a step is the fixed-step history itself
    (test_one_gust_history_at_any_step), whose statistics the long runs check."""
    rng = np.random.default_rng(2024)
    squares: dict[str, list[np.ndarray]] = {c: [] for c in COMPONENTS}
    for seed in (11, 12, 13, 14):
        steps = rng.uniform(1e-3, 0.1, 80000)
        t = np.concatenate([[0.0], np.cumsum(steps)[:-1]])
        altitudes = 10.0 + 10.0 * np.sin(2.0 * math.pi * t / 70.0)
        airspeeds = 30.0 + 10.0 * np.sin(2.0 * math.pi * t / 23.0)
        wind, _ = simulate(DrydenParameters(W20=W20, seed=seed), steps, altitudes, airspeeds)
        scales = [turbulence_scales(a, W20) for a in altitudes]
        sigma = np.array([[s.sigma_u, s.sigma_v, s.sigma_w] for s in scales])
        z = wind[1:] / sigma  # the output after step n used sigma(h_n)
        for i, c in enumerate(COMPONENTS):
            squares[c].append(z[:, i] ** 2)
    for c in COMPONENTS:
        square = np.concatenate(squares[c])
        se = batch_se(square)
        assert se < 0.02
        assert abs(square.mean() - 1.0) < N_SE * se, f"{c}: mean square {square.mean():.4f}, SE {se:.4f}"


# -- frames and the mean wind ---------------------------------------------------------------------
@pytest.mark.slow
def test_axes_follow_wind_direction_and_mean_wind_profile():
    """wind_direction = 2 rad, mean wind on, at 20 ft: the mean of (wind_x, wind_y) is W20 (cos 2, sin 2);
    the along-wind fluctuation has the longitudinal correlation e^-1 at lag tau_u, the cross-wind one the
    transverse (1 - 1/2) e^-1, which tells the axes apart (4 SE; batch means)."""
    psi, dt, altitude, airspeed = 2.0, 0.05, 20 * FOOT, 15.0
    scales = turbulence_scales(altitude, W20)
    tau = scales.L_u / airspeed
    lag = round(tau / dt)
    along_mean, along, cross = [], [], []
    for seed in (21, 22, 23):
        n = int(3000.0 / dt)
        wind, _ = simulate(
            DrydenParameters(W20=W20, seed=seed, wind_direction=psi, mean_wind=True),
            np.full(n, dt),
            np.full(n, altitude),
            np.full(n, airspeed),
        )
        a = wind[:, 0] * math.cos(psi) + wind[:, 1] * math.sin(psi)
        c = -wind[:, 0] * math.sin(psi) + wind[:, 1] * math.cos(psi)
        along_mean.append(a)
        along.append((a[:-lag] - W20) * (a[lag:] - W20) / scales.sigma_u**2)
        cross.append(c[:-lag] * c[lag:] / scales.sigma_v**2)
    a = np.concatenate(along_mean)
    assert abs(a.mean() - W20) < N_SE * batch_se(a)
    b = lag * dt / tau
    for products, rho in ((along, math.exp(-b)), (cross, (1.0 - 0.5 * b) * math.exp(-b))):
        p = np.concatenate(products)
        assert batch_se(p) < 0.04  # the two correlations differ by 0.18
        assert abs(p.mean() - rho) < N_SE * batch_se(p)


# -- convection speed at hover, bad input --------------------------------------------------------------
@pytest.mark.parametrize(
    "w20, altitude, airspeed, expected",
    [
        (7.72, 20 * FOOT, 0.0, 7.72),  # hover: the mean wind at 20 ft carries the frozen field
        (7.72, 20 * FOOT, 30.0, 30.0),  # faster than the mean wind: the airspeed
        (0.0, 0.0, 0.0, 1.0),  # calm air at hover: the min_airspeed floor
    ],
)
def test_convection_speed_never_zero(w20, altitude, airspeed, expected):
    core = DrydenTurbulence(DrydenParameters(W20=w20), altitude, airspeed)
    core.step(0.01, altitude, airspeed)
    assert core.convection_speed == pytest.approx(expected, rel=1e-12)
    assert all(math.isfinite(v) for v in (core.wind_x, core.wind_y, core.wind_z))
    if w20 == 0.0:
        assert (core.wind_x, core.wind_y, core.wind_z) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("W20", -1.0, "W20"),
        ("W20", math.nan, "W20"),
        ("min_airspeed", 0.0, "min_airspeed"),
        ("roughness_length", 1.0, "roughness_length"),
        ("seed", -3, "seed"),
        ("wind_direction", math.inf, "wind_direction"),
        ("noise_period", 0.0, "noise_period"),
        ("noise_period", math.nan, "noise_period"),
        ("noise_period", 1.0, "noise_period"),
    ],
)
def test_bad_parameters_are_named(field, value, message):
    with pytest.raises(ValueError, match=message):
        DrydenParameters(**{field: value})


def test_bad_inputs_are_named():
    core = DrydenTurbulence(DrydenParameters(), 10.0, 0.0)
    with pytest.raises(ValueError, match="altitude"):
        core.step(0.01, math.nan, 0.0)
    with pytest.raises(ValueError, match="step size"):
        core.step(-0.01, 10.0, 0.0)
