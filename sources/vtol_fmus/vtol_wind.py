"""Wind FMU: the thin pythonfmu wrapper around `vtol_physics.dryden.DrydenTurbulence`."""

from __future__ import annotations

from typing import Any

from vtol_fmi import FmuModel, Var, VtolSlave, real
from vtol_physics.dryden import (
    CATEGORY_C_ROUGHNESS,
    LOWEST_MIN_AIRSPEED,
    MAX_SEED,
    NOISE_PERIOD_RANGE,
    ROUGHNESS_RANGE,
    DrydenParameters,
    DrydenTurbulence,
)

_DEFAULTS = DrydenParameters()

DESCRIPTION = (
    "Dryden turbulence of MIL-F-8785C (Eqs. 18-19, Fig. 3): scale lengths and intensities from the "
    "altitude input (h clipped at 10 ft, the standard's interpolation between 1000 and 2000 ft to its "
    "medium/high-altitude values above), u along the mean wind, v across it, w vertical, each from its "
    "own seeded white noise, held over the intervals of a fixed internal grid (noise_period) and "
    "integrated exactly over any (variable) communication step, so the gusts at a time do not depend on "
    "the steps taken to reach it. Frozen turbulence convected at V = max(airspeed, mean wind "
    "speed of the W20 logarithmic profile at the altitude, min_airspeed), so V > 0 at hover. Optional "
    "steady mean wind (off by default, as in the study). Outputs in the inertial frame, z up."
)


class WindModel(FmuModel):
    """Wind field at the vehicle, inertial frame (see docs/wind.md)."""

    DESCRIPTION = DESCRIPTION
    VARIABLES: tuple[Var, ...] = (
        real(
            "altitude",
            "input",
            "m",
            "Height of the vehicle above ground, inertial z up (from Plant.z); clipped to 10 ft for the "
            "turbulence scales and to 3..1000 ft for the mean-wind profile",
            0.0,
        ),
        real(
            "airspeed",
            "input",
            "m/s",
            "Speed of the vehicle (from Plant.speed); the turbulence is convected past it at "
            "V = max(airspeed, mean wind speed at the altitude, min_airspeed)",
            0.0,
        ),
        real("wind_x", "output", "m/s", "Wind velocity x (turbulence plus optional mean wind), inertial"),
        real("wind_y", "output", "m/s", "Wind velocity y (turbulence plus optional mean wind), inertial"),
        real("wind_z", "output", "m/s", "Wind velocity z (vertical turbulence), inertial z up"),
        real(
            "u_gust",
            "output",
            "m/s",
            "Turbulence u along the mean-wind direction (wind axes, horizontal), without the mean wind",
        ),
        real(
            "v_gust",
            "output",
            "m/s",
            "Turbulence v across the mean wind (wind axes, horizontal, 90 deg counter-clockwise from u "
            "seen from above)",
        ),
        real("w_gust", "output", "m/s", "Turbulence w, vertical, positive up (wind axes = inertial z)"),
        real(
            "convection_speed",
            "output",
            "m/s",
            "Speed V at which the frozen turbulence passes the vehicle: max(airspeed, mean wind speed "
            "at the altitude, min_airspeed); time scales are L / V",
        ),
        real(
            "W20",
            "parameter",
            "m/s",
            "Mean wind speed at 20 ft; sets the turbulence intensity (sigma_w = 0.1 W20 at low altitude): "
            "15/30/45 kt = 7.72/15.4/23.2 m/s for light/moderate/severe",
            _DEFAULTS.W20,
            min=0.0,
        ),
        Var(
            "seed",
            "parameter",
            "1",
            "Seed of the white noise: the normals of noise interval k for u, v and w are drawn by PCG64 "
            "from numpy SeedSequence(seed, spawn_key=(0, k // 1024)), so any interval is reached directly",
            _DEFAULTS.seed,
            min=0,
            max=MAX_SEED,
        ),
        real(
            "wind_direction",
            "parameter",
            "rad",
            "Direction the mean wind blows towards (the along-wind axis u), from inertial +x towards +y",
            _DEFAULTS.wind_direction,
        ),
        Var(
            "mean_wind",
            "parameter",
            "1",
            "true: add the steady mean wind W20 ln(h/z0)/ln(20 ft/z0) along wind_direction to the "
            "turbulence; false (as in the study): turbulence only",
            _DEFAULTS.mean_wind,
        ),
        real(
            "roughness_length",
            "parameter",
            "m",
            f"Roughness length z0 of the mean-wind profile ({CATEGORY_C_ROUGHNESS:.5f} m = 0.15 ft for "
            "take-off and landing, MIL-F-8785C category C; 2 ft otherwise); at most 3 ft",
            _DEFAULTS.roughness_length,
            min=ROUGHNESS_RANGE[0],
            max=ROUGHNESS_RANGE[1],
        ),
        real(
            "min_airspeed",
            "parameter",
            "m/s",
            "Lowest convection speed V, used when both the airspeed and the mean wind are smaller "
            "(keeps L / V finite at hover in calm air)",
            _DEFAULTS.min_airspeed,
            min=LOWEST_MIN_AIRSPEED,
        ),
        real(
            "noise_period",
            "parameter",
            "s",
            "Period of the internal white-noise grid: the noise is held over [k T, (k + 1) T) from the "
            "start, whatever the communication steps; keep it well below the shortest L / V",
            _DEFAULTS.noise_period,
            min=NOISE_PERIOD_RANGE[0],
            max=NOISE_PERIOD_RANGE[1],
        ),
    )

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._core: DrydenTurbulence | None = None
        self._origin: float | None = None  # time of the first step: the noise grid starts there

    def exit_initialization_mode(self) -> None:
        params = DrydenParameters(**self.parameter_values())
        self._core = DrydenTurbulence(params, self.altitude, self.airspeed)
        self._copy_outputs()

    def do_step(self, current_time: float, step_size: float) -> bool:
        if self._origin is None:
            self._origin = current_time
        self._core.advance_to(current_time + step_size - self._origin, self.altitude, self.airspeed)
        self._copy_outputs()
        return True

    def _copy_outputs(self) -> None:
        core = self._core
        self.wind_x, self.wind_y, self.wind_z = core.wind_x, core.wind_y, core.wind_z
        self.u_gust, self.v_gust, self.w_gust = core.u, core.v, core.w
        self.convection_speed = core.convection_speed


class Wind(WindModel, VtolSlave):
    """FMI 2.0, through pythonfmu (the FMI 3.0 Wind is built from WindModel too)."""
