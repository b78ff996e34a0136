"""The monolithic reference flight: the five physics cores as one ODE, solved to a tight tolerance.

A co-simulation couples the cores only at communication points: the controller samples the plant
and its rotor speeds are held over a step, the plant's mass and inertia are held, and so on. Here
nothing is held. One state vector — the CoM position and velocity, the attitude quaternion, the
body rates, the controller's six error integrals and its two filtered set-points — and one
right-hand side from the same cores: the Airframe's equations of motion, the Controller's law
(gains, saturation, allocation, anti-windup exactly as in the FMU), the Trajectory and the Stores
as functions of time. scipy's Radau solves it between the release times (the mass and inertia
change there), so the only error left is the solver's, set by `rtol`/`atol`.

Where the reference differs from the co-simulation's limit h -> 0, and why:
- The set-point rate, a backward difference between communication points in the Controller FMU,
  is the derivative of a first-order filter with time constant `setpoint_filter`: the limit of the
  backward difference as h -> 0, to O(setpoint_filter). The filter makes the ODE stiff, hence Radau.
- Wind is a function of time given by the caller (calm air by default). The Dryden FMU flies one
  gust history whatever the step (docs/wind.md), so the wind a co-simulation recorded at a fine
  step is the reference's wind too (`recorded_wind`): its dependence on the altitude and speed
  the flights share to the coupling error is far below that error.
- The CoM stays at the rotor-cross centre (the paper's mode): a CoM shift is refused.
- Ground contact as in the Plant: held at rest while the net vertical force presses it down.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from vtol_physics.airframe import Airframe, AirframeParameters
from vtol_physics.controller import Controller, ControllerParameters
from vtol_physics.frames import euler_from_quaternion, quaternion_from_euler, unwrap_angle
from vtol_physics.stores import PayloadReleaseParameters, Stores
from vtol_physics.trajectory import Trajectory, TrajectoryParameters

Wind = Callable[[float], tuple[float, float, float]]
OUTPUTS = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")


def calm(t: float) -> tuple[float, float, float]:
    return (0.0, 0.0, 0.0)


def recorded_wind(times: np.ndarray, wind: np.ndarray) -> Wind:
    """The wind (rows of wind_x, wind_y, wind_z [m/s] at `times` [s]) as a function of time: a cubic
    spline through the samples. It is C2, so the solver is not stopped at every sample (the Dryden
    FMU's own wind has kinks where its held noise changes, every noise_period); through samples
    1 ms apart it is within 0.011 m/s of that wind, 0.002 m/s RMS: 0.2 % of the gusts' RMS
    (measured at 20 m and 5 m/s over 20 s)."""
    spline = CubicSpline(np.asarray(times, dtype=float), np.asarray(wind, dtype=float), axis=0)

    def at(t: float) -> tuple[float, float, float]:
        x, y, z = spline(t).tolist()
        return (x, y, z)

    return at


@dataclass(frozen=True)
class MonolithicSettings:
    """Solver tolerances and the set-point filter's time constant [s]."""

    rtol: float = 1e-10
    atol: float = 1e-10
    setpoint_filter: float = 1e-4


@dataclass(frozen=True)
class ReferenceFlight:
    """The reference at `times`: the Plant's outputs by name (arrays), and the solver's work."""

    times: np.ndarray
    outputs: dict[str, np.ndarray]
    evaluations: int


@dataclass(frozen=True)
class FlightCores:
    """The parameters of the four deterministic cores (the Wind is the `wind` function)."""

    airframe: AirframeParameters = AirframeParameters()
    controller: ControllerParameters = ControllerParameters()
    trajectory: TrajectoryParameters = TrajectoryParameters()
    stores: PayloadReleaseParameters = PayloadReleaseParameters()


class _ClosedLoop:
    """The right-hand side of the whole system with one store phase held."""

    def __init__(self, cores: FlightCores, settings: MonolithicSettings, wind: Wind) -> None:
        self.airframe = Airframe(cores.airframe)
        self.controller = Controller(cores.controller)
        self.trajectory = Trajectory(cores.trajectory)
        self.wind = wind
        self.tau = settings.setpoint_filter
        self.phase = Stores(cores.stores).at(0.0)
        self.evaluations = 0

    def __call__(self, t: float, s: np.ndarray) -> list[float]:
        self.evaluations += 1
        x, y, z, vx, vy, vz, a, b, c, d, p, q, r = s[:13]
        phi_f, theta_f = s[19], s[20]
        phi, theta, psi = euler_from_quaternion(*_unit(a, b, c, d))
        vehicle = SimpleNamespace(
            x=x, y=y, z=z, vx=vx, vy=vy, vz=vz, phi=phi, theta=theta, psi=psi, p=p, q=q, r=r
        )
        integrals = [float(v) for v in s[13:19]]
        since = t - self.tau
        self.controller.set_history(integrals, (phi_f, theta_f), since)
        # a unit step: the integrals grow by exactly the (anti-windup gated) errors, their derivatives
        out = self.controller.update(t, 1.0, vehicle, self.trajectory.at(t))
        integrands = [after - before for after, before in zip(self.controller.integrals, integrals)]
        interval = t - since
        filtered = [(out.phi_setpoint - phi_f) / interval, (out.theta_setpoint - theta_f) / interval]
        phase = self.phase
        motion = self.airframe.equations_of_motion(
            omega=(out.omega1, out.omega2, out.omega3, out.omega4),
            mass=phase.mass,
            inertia=phase.inertia,
            wind=self.wind(t),
        )
        ax, ay, az, da, db, dc, dd, dp, dq, dr = motion(vx, vy, vz, a, b, c, d, p, q, r)
        if z <= 0.0 and vz <= 0.0 and motion(0.0, 0.0, 0.0, a, b, c, d, 0.0, 0.0, 0.0)[2] <= 0.0:
            body = [0.0] * 13  # resting on the ground, pressed down: held still
        else:
            body = [vx, vy, vz, ax, ay, az, da, db, dc, dd, dp, dq, dr]
        return body + integrands + filtered


def _unit(a: float, b: float, c: float, d: float) -> tuple[float, float, float, float]:
    norm = 1.0 / math.sqrt(a * a + b * b + c * c + d * d)
    return a * norm, b * norm, c * norm, d * norm


def _initial_state(cores: FlightCores, loop: _ClosedLoop) -> np.ndarray:
    af = cores.airframe
    quaternion = quaternion_from_euler(af.phi0, af.theta0, af.psi0)
    vehicle = SimpleNamespace(
        x=af.x0,
        y=af.y0,
        z=af.z0,
        vx=af.vx0,
        vy=af.vy0,
        vz=af.vz0,
        phi=af.phi0,
        theta=af.theta0,
        psi=af.psi0,
        p=af.p0,
        q=af.q0,
        r=af.r0,
    )
    start = loop.controller.reset(0.0, vehicle, loop.trajectory.at(0.0))
    return np.array(
        [
            af.x0,
            af.y0,
            af.z0,
            af.vx0,
            af.vy0,
            af.vz0,
            *quaternion,
            af.p0,
            af.q0,
            af.r0,
            *([0.0] * 6),
            start.phi_setpoint,
            start.theta_setpoint,
        ]
    )


def release_times(stores: PayloadReleaseParameters, stop_time: float) -> list[float]:
    """The times inside (0, stop_time) at which the store phase changes."""
    return sorted({t for t in (stores.t_release_left, stores.t_release_right) if 0.0 < t < stop_time})


def fly_reference(
    times: np.ndarray,
    cores: FlightCores = FlightCores(),
    wind: Wind = calm,
    settings: MonolithicSettings = MonolithicSettings(),
) -> ReferenceFlight:
    """The reference flight from t = 0, sampled at `times` (sorted, within [0, stop])."""
    if cores.stores.from_geometry:
        raise ValueError("the monolithic reference keeps the CoM at the rotor-cross centre (paper mode)")
    times = np.asarray(times, dtype=float)
    stop = float(times[-1])
    loop = _ClosedLoop(cores, settings, wind)
    state = _initial_state(cores, loop)
    bounds = [0.0, *release_times(cores.stores, stop), stop]
    stores = Stores(cores.stores)
    samples = np.empty((len(times), len(state)))
    for start, end in zip(bounds[:-1], bounds[1:]):
        loop.phase = stores.at(0.5 * (start + end))
        inside = (times >= start) & ((times < end) | (end == stop))
        wanted = times[inside]
        t_eval = wanted if wanted.size and wanted[-1] == end else np.append(wanted, end)
        solution = solve_ivp(
            loop, (start, end), state, method="Radau", t_eval=t_eval, rtol=settings.rtol, atol=settings.atol
        )
        if not solution.success:
            raise RuntimeError(
                f"the monolithic reference failed between {start} and {end} s: {solution.message}"
            )
        samples[inside] = solution.y[:, : wanted.size].T
        state = solution.y[:, -1]
    return ReferenceFlight(times, _plant_outputs(samples), loop.evaluations)


def _plant_outputs(samples: np.ndarray) -> dict[str, np.ndarray]:
    """The Plant's outputs (rotor-cross centre = CoM here; psi unwrapped as the Plant does)."""
    angles = np.array([euler_from_quaternion(*_unit(*row[6:10])) for row in samples])
    psi = angles[:, 2].copy()
    for i in range(1, len(psi)):
        psi[i] = unwrap_angle(psi[i], psi[i - 1])
    columns = {name: samples[:, i] for i, name in enumerate(("x", "y", "z", "vx", "vy", "vz"))}
    columns.update(
        phi=angles[:, 0], theta=angles[:, 1], psi=psi, p=samples[:, 10], q=samples[:, 11], r=samples[:, 12]
    )
    columns["z"] = np.maximum(columns["z"], 0.0)
    return columns
