"""The built Wind.fmu through fmpy, as users will run it.

The FMU must reproduce the core (`vtol_physics.dryden`, whose statistics tests/physics/test_dryden.py
checks on long runs) bit for bit, and a short run through fmpy must already show the Eq. 19 variance
within its standard error (derived as in tests/physics/test_dryden.py).
"""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import xmlschema
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu
from vtol_cosim.paths import SCHEMA_DIR
from vtol_physics.dryden import (
    DrydenParameters,
    DrydenTurbulence,
    longitudinal_autocorrelation,
    transverse_autocorrelation,
    turbulence_scales,
)

FMU_NAME = "Wind"  # the FMU of the fixtures `fmu` and `unzipped` (conftest.py)

OUTPUTS = ("wind_x", "wind_y", "wind_z")
CONTRACT = {
    "altitude": ("input", "m"),
    "airspeed": ("input", "m/s"),
    "wind_x": ("output", "m/s"),
    "wind_y": ("output", "m/s"),
    "wind_z": ("output", "m/s"),
    "W20": ("parameter", "m/s"),
    "seed": ("parameter", None),
    "wind_direction": ("parameter", "rad"),
}
DEFAULT_STARTS = {
    "W20": "7.72",
    "seed": "1",
    "wind_direction": "0",
    "mean_wind": "false",
    "min_airspeed": "1",
    "roughness_length": "0.04572",
    "noise_period": "0.002",
}


class WindRun:
    """One instance of the FMU over FMU2Slave; parameters set by name with their FMI type."""

    def __init__(
        self,
        fmu: Path,
        unzipped: Path,
        parameters: dict[str, float | int | bool],
        altitude: float,
        airspeed: float,
        logging: bool = False,
    ) -> None:
        md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        types = {v.name: v.type for v in md.modelVariables}
        self.slave = FMU2Slave(
            guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Wind", instanceName="wind"
        )
        self.slave.instantiate(loggingOn=logging)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()
        for name, value in parameters.items():
            setter = {
                "Real": self.slave.setReal,
                "Integer": self.slave.setInteger,
                "Boolean": self.slave.setBoolean,
            }[types[name]]
            setter([self.vr[name]], [value])
        self.inputs = [self.vr["altitude"], self.vr["airspeed"]]
        self.outputs = [self.vr[n] for n in OUTPUTS]
        self.slave.setReal(self.inputs, [altitude, airspeed])
        self.slave.exitInitializationMode()

    def run(self, steps: np.ndarray, altitudes: np.ndarray, airspeeds: np.ndarray) -> np.ndarray:
        """Outputs at t = 0 and after each step; step n holds altitudes[n], airspeeds[n]."""
        rows = [self.slave.getReal(self.outputs)]
        times = np.concatenate([[0.0], np.cumsum(steps)])
        for t, h, altitude, airspeed in zip(
            times.tolist(), steps.tolist(), altitudes.tolist(), airspeeds.tolist()
        ):
            self.slave.setReal(self.inputs, [altitude, airspeed])
            self.slave.doStep(t, h)
            rows.append(self.slave.getReal(self.outputs))
        self.slave.terminate()
        self.slave.freeInstance()
        return np.array(rows)


def run_core(
    params: DrydenParameters, steps: np.ndarray, altitudes: np.ndarray, airspeeds: np.ndarray
) -> np.ndarray:
    core = DrydenTurbulence(params, float(altitudes[0]), float(airspeeds[0]))
    rows = [(core.wind_x, core.wind_y, core.wind_z)]
    for h, altitude, airspeed in zip(steps.tolist(), altitudes.tolist(), airspeeds.tolist()):
        core.step(h, altitude, airspeed)
        rows.append((core.wind_x, core.wind_y, core.wind_z))
    return np.array(rows)


def varying_inputs(n: int, seed: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Variable steps (1..100 ms) with altitude 0..900 m (all three altitude bands) and airspeed 0..30 m/s."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / n
    return rng.uniform(1e-3, 0.1, n), 450.0 - 450.0 * np.cos(2.0 * math.pi * t), rng.uniform(0.0, 30.0, n)


def test_validate_fmu_reports_nothing(fmu: Path):
    assert validate_fmu(str(fmu)) == []


def test_model_description_passes_fmi2_xsd(fmu: Path):
    schema = xmlschema.XMLSchema(str(SCHEMA_DIR / "fmi-2.0" / "fmi2ModelDescription.xsd"))
    with zipfile.ZipFile(fmu) as archive:
        schema.validate(archive.read("modelDescription.xml").decode("utf-8"))


def test_interface_follows_the_contract(fmu: Path):
    """Contract names, causalities and units; every variable described (with its frame); the defaults
    are the study's (W20 = 15 kt, no mean wind)."""
    variables = {v.name: v for v in read_model_description(str(fmu)).modelVariables}
    for name, (causality, unit) in CONTRACT.items():
        assert variables[name].causality == causality, name
        if unit is not None:
            assert variables[name].unit == unit, name
    assert variables["seed"].type == "Integer" and variables["mean_wind"].type == "Boolean"
    for v in variables.values():
        assert v.description and len(v.description) > 20, v.name
        assert v.type != "Real" or v.unit, v.name
    for name in OUTPUTS:
        assert "inertial" in variables[name].description
    for name, start in DEFAULT_STARTS.items():
        assert variables[name].start == start, name


def test_fmu_reproduces_the_core_bit_for_bit(fmu: Path, unzipped: Path):
    """Non-default parameters of every type, variable steps, inputs across all altitude bands: the FMU's
    outputs (t = 0 included) are the core's, byte for byte."""
    parameters = {
        "W20": 15.4,
        "seed": 7,
        "wind_direction": 0.5,
        "mean_wind": True,
        "min_airspeed": 2.0,
        "roughness_length": 0.6096,
        "noise_period": 0.003,
    }
    steps, altitudes, airspeeds = varying_inputs(3000)
    outputs = WindRun(fmu, unzipped, parameters, altitudes[0], airspeeds[0]).run(steps, altitudes, airspeeds)
    core = run_core(DrydenParameters(**parameters), steps, altitudes, airspeeds)
    assert outputs.tobytes() == core.tobytes()


def test_fmu_same_seed_same_bytes(fmu: Path, unzipped: Path):
    steps, altitudes, airspeeds = varying_inputs(2000)
    runs = [
        WindRun(fmu, unzipped, {"seed": seed}, altitudes[0], airspeeds[0]).run(steps, altitudes, airspeeds)
        for seed in (3, 3, 4)
    ]
    assert runs[0].tobytes() == runs[1].tobytes()
    assert not np.any(runs[0] == runs[2])


def test_the_fmu_flies_one_gust_history_at_any_step(fmu: Path, unzipped: Path):
    """Through fmpy, from a start time of 100 s (the noise grid starts at the first step): steps of
    5, 10 and 20 ms, and 10 ms steps whose state is serialised and restored at 3 s and continued at
    20 ms, give the same wind at their common times, to rounding (1e-12 m/s)."""
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}

    def fly(*legs: tuple[float, int]) -> dict[float, np.ndarray]:
        """Legs of (step, count) on the master's grid start + n step; the state of the FMU is
        serialised and restored where one leg hands over to the next."""
        slave = FMU2Slave(
            guid=md.guid, unzipDirectory=str(unzipped), modelIdentifier="Wind", instanceName="wind"
        )
        slave.instantiate()
        slave.setupExperiment(startTime=100.0)
        slave.enterInitializationMode()
        slave.setReal([vr["altitude"], vr["airspeed"]], [3.0, 4.0])
        slave.exitInitializationMode()
        out, start = {}, 100.0
        for step, count in legs:
            slave.setFMUstate(slave.deSerializeFMUstate(slave.serializeFMUstate(slave.getFMUstate())))
            for n in range(count):
                slave.doStep(start + n * step, start + (n + 1) * step - (start + n * step))
                out[round(start + (n + 1) * step - 100.0, 9)] = np.array(
                    slave.getReal([vr[v] for v in OUTPUTS])
                )
            start += count * step
        slave.terminate()
        slave.freeInstance()
        return out

    reference = fly((0.01, 1000))
    for other in (fly((0.005, 2000)), fly((0.02, 500)), fly((0.01, 300), (0.02, 350))):
        common = set(reference) & set(other)
        assert len(common) >= 500
        assert max(float(np.max(np.abs(reference[t] - other[t]))) for t in common) < 1e-12
    assert np.ptp([v[0] for v in reference.values()]) > 0.5  # gusts, not calm


def test_short_fmu_run_has_the_eq19_variance(fmu: Path, unzipped: Path):
    """Default parameters, h = 1 m (clipped to 10 ft), airspeed 50 m/s (tau_u = 0.46 s), 10 ms steps for
    1200 s: mean squares = sigma^2 within 4 SE, SE^2 = 2 sum_k (1 - |k|/N) rho_k^2 / N (N samples)."""
    dt, n, altitude, airspeed = 0.01, 120_000, 1.0, 50.0
    wind = WindRun(fmu, unzipped, {}, altitude, airspeed).run(
        np.full(n, dt), np.full(n, altitude), np.full(n, airspeed)
    )
    s = turbulence_scales(altitude, 7.72)
    lags = np.arange(2000) * dt
    cases = (
        (longitudinal_autocorrelation, s.L_u, s.sigma_u),
        (transverse_autocorrelation, s.L_v, s.sigma_v),
        (transverse_autocorrelation, s.L_w, s.sigma_w),
    )
    for i, (acf, length, sigma) in enumerate(cases):
        rho2 = acf(lags, 1.0, length / airspeed) ** 2
        k = np.arange(len(rho2))
        se = math.sqrt(2.0 * (rho2[0] + 2.0 * np.sum((1.0 - k[1:] / (n + 1)) * rho2[1:])) / (n + 1))
        assert se < 0.04
        error = np.mean(wind[:, i] ** 2) / sigma**2 - 1.0
        assert abs(error) < 4.0 * se, f"{OUTPUTS[i]}: variance off by {error:+.4f} (SE {se:.4f})"


def test_default_run_has_the_character_of_fig3(fmu: Path, unzipped: Path):
    """Defaults, a hover climb 0 -> 30 m at 0.1 m/s (V = the mean wind): gusts of order 1 m/s as in Fig. 3.
    300 s hold only some 20-80 correlation times of u, so only the order is checked: each RMS within a
    factor 2 of sigma from Eq. 19 at mid-height (sigma_u = 1.42, sigma_w = 0.77 m/s)."""
    n, dt = 30_000, 0.01
    altitudes = np.linspace(0.0, 30.0, n)
    wind = WindRun(fmu, unzipped, {}, 0.0, 0.1).run(np.full(n, dt), altitudes, np.full(n, 0.1))
    s = turbulence_scales(15.0, 7.72)
    rms = np.sqrt(np.mean(wind**2, axis=0))
    for value, sigma in zip(rms, (s.sigma_u, s.sigma_v, s.sigma_w)):
        assert 0.5 * sigma < value < 2.0 * sigma


def test_bad_parameter_is_reported_by_name(fmu: Path, unzipped: Path, capfd):
    """W20 < 0: exitInitializationMode logs an error naming the parameter (VtolSlave keeps Python
    exceptions from reaching pythonfmu, which would answer fmi2Fatal and corrupt the process), the
    first step is discarded, and the instance can still be terminated and freed."""
    run = WindRun(fmu, unzipped, {"W20": -1.0}, 10.0, 0.0, logging=True)
    captured = capfd.readouterr()
    assert "W20 must be" in captured.out + captured.err
    with pytest.raises(FMICallException, match="discard"):
        run.slave.doStep(0.0, 0.01)
    run.slave.terminate()
    run.slave.freeInstance()
