"""The Trajectory core: the mission of Section II as a smooth reference (docs/trajectory.md).

Three phases, each joined to the next with matching position, velocity and acceleration (C2):
- vertical take-off in quadrotor mode from the origin to `takeoff_altitude`, in `takeoff_duration`;
- a climb on an outward spiral: altitude, radius and angular rate rise together until, at
  `circle_start_time`, the reference is on the circle at `altitude` with its full speed;
- the circle of `radius` about the take-off point, counter-clockwise seen from above, one lap per
  `circle_period`, for as long as the flight lasts.
Each rise follows the quintic smoothstep s(u) = 10u^3 - 15u^4 + 6u^5 (zero slope and curvature at
both ends). With `heading_along_path` the heading turns from +x (the direction the spiral leaves
in) to the circle's tangent during the climb; otherwise it stays 0.

Inertial frame, z up. Plain floats: evaluated once per communication step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

HALF_PI = 0.5 * math.pi


@dataclass(frozen=True)
class TrajectoryParameters:
    """Shape and timing of the mission; the defaults are the FMU's (docs/trajectory.md)."""

    takeoff_altitude: float = 10.0  # m, end of the vertical take-off
    takeoff_duration: float = 20.0  # s, from lift-off at t = 0
    altitude: float = 30.0  # m, of the circle
    radius: float = 30.0  # m, of the circle about the take-off point
    circle_start_time: float = 180.0  # s, on the circle from then on
    circle_period: float = 120.0  # s, one lap of the circle
    heading_along_path: bool = True  # False: psi_ref = 0 throughout

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "heading_along_path" and not math.isfinite(value):
                raise ValueError(f"Trajectory parameter {f.name} must be finite, got {value!r}")
        for name in ("takeoff_duration", "circle_period"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"Trajectory parameter {name} must be > 0 s, got {getattr(self, name)!r}")
        for name in ("takeoff_altitude", "altitude", "radius"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"Trajectory parameter {name} must be >= 0 m, got {getattr(self, name)!r}")
        if self.circle_start_time <= self.takeoff_duration:
            raise ValueError(
                f"Trajectory parameter circle_start_time ({self.circle_start_time!r} s) must come "
                f"after the take-off ends (takeoff_duration = {self.takeoff_duration!r} s)"
            )


@dataclass(frozen=True, slots=True)
class Reference:
    """Reference position [m], heading [rad] and their rates [m/s, rad/s] at one time; inertial, z up."""

    x_ref: float
    y_ref: float
    z_ref: float
    psi_ref: float
    vx_ref: float
    vy_ref: float
    vz_ref: float
    r_ref: float  # d(psi_ref)/dt: the yaw rate the reference asks for in level flight


def smoothstep(u: float) -> tuple[float, float]:
    """Quintic smoothstep and its derivative at u in [0, 1]: s = 10u^3 - 15u^4 + 6u^5."""
    uu = u * u
    return uu * u * (10.0 + u * (6.0 * u - 15.0)), 30.0 * uu * (1.0 - u) * (1.0 - u)


def smoothstep_integral(u: float) -> float:
    """Integral of the smoothstep from 0 to u (1/2 at u = 1)."""
    return u * u * u * u * (2.5 + u * (u - 3.0))


class Trajectory:
    """The reference as a function of time (any time; constant before t = 0)."""

    def __init__(self, params: TrajectoryParameters = TrajectoryParameters()) -> None:
        self.params = params
        self._climb_duration = params.circle_start_time - params.takeoff_duration
        self._omega = 2.0 * math.pi / params.circle_period
        self._circle_angle = 0.5 * self._omega * self._climb_duration  # angle swept during the climb

    def at(self, t: float) -> Reference:
        """The reference at time t [s]."""
        p = self.params
        if t <= 0.0:
            return Reference(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
        if t < p.takeoff_duration:
            s, ds = smoothstep(t / p.takeoff_duration)
            return Reference(
                0.0,
                0.0,
                p.takeoff_altitude * s,
                0.0,
                0.0,
                0.0,
                p.takeoff_altitude * ds / p.takeoff_duration,
                0.0,
            )
        if t < p.circle_start_time:
            u = (t - p.takeoff_duration) / self._climb_duration
            s, ds = smoothstep(u)
            ds /= self._climb_duration
            radius, radius_rate = p.radius * s, p.radius * ds
            z, vz = (
                p.takeoff_altitude + (p.altitude - p.takeoff_altitude) * s,
                (p.altitude - p.takeoff_altitude) * ds,
            )
            angle = self._omega * self._climb_duration * smoothstep_integral(u)
            angle_rate = self._omega * s
            turn, turn_rate = HALF_PI * s, HALF_PI * ds
        else:
            radius, radius_rate, z, vz = p.radius, 0.0, p.altitude, 0.0
            angle = self._circle_angle + self._omega * (t - p.circle_start_time)
            angle_rate = self._omega
            turn, turn_rate = HALF_PI, 0.0
        cos_a, sin_a = math.cos(angle), math.sin(angle)
        if p.heading_along_path:
            psi, psi_rate = angle + turn, angle_rate + turn_rate
        else:
            psi = psi_rate = 0.0
        tangential = radius * angle_rate
        return Reference(
            radius * cos_a,
            radius * sin_a,
            z,
            psi,
            radius_rate * cos_a - tangential * sin_a,
            radius_rate * sin_a + tangential * cos_a,
            vz,
            psi_rate,
        )
