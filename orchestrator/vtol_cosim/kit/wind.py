"""The Wind's kit: intensities and spectra against MIL-F-8785C, and the same history at any step.

At a fixed altitude h = 30 m (98.4 ft, low altitude) and airspeed V = 30 m/s (above the W20
profile's mean wind there, so V is the convection speed), W20 = 15.4 m/s, no mean wind, wind
direction 0 (u along inertial x): MIL-F-8785C gives sigma_w = 0.1 W20, sigma_u = sigma_v =
sigma_w / (0.177 + 0.000823 h)^0.4, L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (h in ft)
and the Dryden spectra Phi_u = sigma_u^2 2 L_u / (pi V) / (1 + (L_u w / V)^2), Phi_v,w = sigma^2
L / (pi V) (1 + 3 (L w / V)^2) / (1 + (L w / V)^2)^2 (one-sided, per rad/s). 900 s at 10 ms
sample them; the bounds cover the estimates' scatter for that length (about 8 % on sigma_u).
The same seed flown at 10 ms and 20 ms must give the same history at the shared points.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.signal import welch

from vtol_cosim.kit.harness import Candidate, Member, fly
from vtol_cosim.kit.report import Check

FOOT = 0.3048
ALTITUDE, AIRSPEED, W20 = 30.0, 30.0, 15.4
DURATION, STEP = 900.0, 0.01
BAND = (0.02, 1.0)  # Hz: well inside the spectrum, well below the 50 Hz Nyquist frequency
STEP_NOTE = (
    "the gusts must depend on the seed and parameters only, not on the communication step (ours: "
    "white noise on its own grid, noise_period, the filters integrated exactly over any step)"
)


def dryden_levels() -> dict[str, tuple[float, float]]:
    """(sigma [m/s], L [m]) of u, v, w at the bench's altitude."""
    h = ALTITUDE / FOOT
    sigma_w = 0.1 * W20
    sigma_uv = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    length_uv = h / (0.177 + 0.000823 * h) ** 1.2 * FOOT
    return {"u": (sigma_uv, length_uv), "v": (sigma_uv, length_uv), "w": (sigma_w, ALTITUDE)}


def dryden_psd(axis: str, f: np.ndarray) -> np.ndarray:
    """One-sided PSD per Hz, [m^2/s^2/Hz], at frequencies f [Hz]."""
    sigma, length = dryden_levels()[axis]
    x = (length * 2 * math.pi * f / AIRSPEED) ** 2
    per_rad = sigma**2 * length / (math.pi * AIRSPEED)
    shape = 2.0 / (1.0 + x) if axis == "u" else (1.0 + 3.0 * x) / (1.0 + x) ** 2
    return 2 * math.pi * per_rad * shape


def _wind(candidate: Candidate, stop: float, step: float) -> dict[str, np.ndarray]:
    values = {"altitude": ALTITUDE, "airspeed": AIRSPEED, "W20": W20, "seed": 1}
    flown = fly([Member("Wind", candidate.replacement.fmu, values)], [], stop, step, candidate)
    return {"t": flown.time, **{a: flown[f"Wind.wind_{c}"] for a, c in zip("uvw", "xyz")}}


def statistics(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """Intensities and spectra of 900 s at a fixed altitude and airspeed."""
    long = _wind(candidate, DURATION, STEP)
    found = []
    for axis in "uvw":
        sigma, _ = dryden_levels()[axis]
        measured = float(np.std(long[axis]))
        found.append(
            Check(
                f"sigma_{axis} (measured {measured:.3f} m/s)",
                abs(measured / sigma - 1.0),
                0.15,
                "(relative error)",
                f"MIL-F-8785C sigma_{axis} = {sigma:.3f} m/s",
            )
        )
    for axis in "uvw":
        f, psd = welch(long[axis], fs=1.0 / STEP, nperseg=2**14)
        inside = (f >= BAND[0]) & (f <= BAND[1])
        log_ratio = float(np.mean(np.log(psd[inside] / dryden_psd(axis, f[inside]))))
        found.append(
            Check(
                f"PSD of {axis}, {BAND[0]}-{BAND[1]} Hz: |mean log(measured / Dryden)|",
                abs(log_ratio),
                0.25,
                "",
                "Dryden spectrum of MIL-F-8785C",
            )
        )
    return found


def step_independence(candidate: Candidate, ours: dict[str, Path]) -> list[Check]:
    """60 s of the same seed at 10 ms and at 20 ms steps."""
    fine, coarse = _wind(candidate, 60.0, 0.01), _wind(candidate, 60.0, 0.02)
    shared = np.searchsorted(fine["t"], coarse["t"])
    differences = [np.max(np.abs(fine[a][shared] - coarse[a])) for a in "uvw"]
    return [
        Check(
            "the same history at 10 ms and 20 ms steps (same seed)",
            float(max(differences)),
            1e-9,
            "m/s",
            "a frozen field sampled at the points",
            note=STEP_NOTE,
        )
    ]


BENCHES = (statistics, step_independence)
