"""When the aircraft is lost: the flight envelope a recorded flight must stay in (docs/orchestrator.md).

A flight is **lost** at the first communication point where, after take-off, it leaves its envelope:
- ground contact: `Plant.on_ground` (or Plant.z <= 0) once the aircraft has climbed above
  `takeoff_height` while the reference is still above it (a landing the trajectory asks for is none);
- attitude: |roll| or |pitch| above `attitude_limit` (default: the run's `Controller.tilt_max`, the
  largest tilt the flight computer ever commands, 30 degrees) for `attitude_time` seconds in a row
  (a gust may tip a controlled aircraft past it for a moment; a lost one stays there);
- altitude band: |Plant.z - Trajectory.z_ref| above `altitude_band`;
- rotor saturation: a rotor held at or beyond the run's `Controller.omega_max` or `omega_min`
  for `saturation_time` seconds in a row (omega_min must be below omega_max).
A rule that holds for a time is met, and the aircraft lost, at the end of that time.
The flight itself is flown to its stop time; what is measured after the loss means nothing, so the
summary leaves it out (summary.py). Every limit is a parameter (`Envelope`, `--envelope NAME=VALUE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from vtol_cosim.errors import ConfigurationError
from vtol_cosim.outputs.recorders import Result
from vtol_cosim.plan.checks import start_value
from vtol_cosim.plan.resolve import Plan

CONTROLLER = "Controller"
ROTOR_COLUMNS = tuple(f"{CONTROLLER}.omega{i}" for i in range(1, 5))
SATURATION_MARGIN = 1e-9  # relative: a rotor this close to a limit (or beyond it) is at it


@dataclass(frozen=True)
class Envelope:
    """The limits a flight must stay within [SI: m, rad, s, rad/s]; None: the run's Controller value."""

    attitude_limit: float | None = None
    attitude_time: float = 1.0
    altitude_band: float = 10.0
    saturation_time: float = 2.0
    takeoff_height: float = 1.0
    omega_max: float | None = None
    omega_min: float | None = None

    @classmethod
    def parse(cls, items: list[str] | tuple[str, ...]) -> Envelope:
        """`["attitude_limit=0.6", "altitude_band=15"]` -> Envelope; a ConfigurationError names a bad item."""
        names = [f.name for f in fields(cls)]
        envelope, given = cls(), set()
        for item in items:
            name, sep, text = item.partition("=")
            if not sep or name not in names:
                raise ConfigurationError(
                    f"{item!r}: give NAME=VALUE with NAME one of {', '.join(names)}", element="--envelope"
                )
            try:
                value = float(text) if text.isascii() and "_" not in text else math.nan
            except ValueError:
                value = math.nan
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigurationError(
                    f"{item!r}: the value must be a finite number >= 0", element="--envelope"
                )
            if name in given:
                raise ConfigurationError(f"{name} is given twice: give it once", element=f"--envelope {name}")
            given.add(name)
            envelope = replace(envelope, **{name: value})
        return envelope


@dataclass(frozen=True)
class Limits:
    """The envelope with every limit known (the Controller's values filled in)."""

    attitude_limit: float
    attitude_time: float
    altitude_band: float
    saturation_time: float
    takeoff_height: float
    omega_max: float
    omega_min: float


DEFAULT_LIMITS = Limits(math.radians(30.0), 1.0, 10.0, 2.0, 1.0, 13.0, 0.0)


@dataclass(frozen=True)
class Loss:
    """When and why the aircraft was lost, and when it hit the ground (None: not within the flight)."""

    time: float
    cause: str
    ground_time: float | None = None


def _controller_value(plan: Plan, name: str, default: float) -> float:
    """The value the run gives the Controller's parameter `name` (set, else the FMU's start)."""
    component = next((c for c in plan.components if c.name == CONTROLLER), None)
    if component is None or name not in component.info.variables:
        return default
    value = dict(component.parameters).get(name, start_value(component.info, name))
    return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else default


def flight_limits(plan: Plan, envelope: Envelope) -> Limits:
    """The limits of this run: the envelope's, the Controller's own where the envelope leaves them."""

    def own(value: float | None, parameter: str, default: float) -> float:
        return value if value is not None else _controller_value(plan, parameter, default)

    limits = Limits(
        attitude_limit=own(envelope.attitude_limit, "tilt_max", DEFAULT_LIMITS.attitude_limit),
        attitude_time=envelope.attitude_time,
        altitude_band=envelope.altitude_band,
        saturation_time=envelope.saturation_time,
        takeoff_height=envelope.takeoff_height,
        omega_max=own(envelope.omega_max, "omega_max", DEFAULT_LIMITS.omega_max),
        omega_min=own(envelope.omega_min, "omega_min", DEFAULT_LIMITS.omega_min),
    )
    if not limits.omega_min < limits.omega_max:
        given = [
            f"{n}={getattr(envelope, n):g}"
            for n in ("omega_min", "omega_max")
            if getattr(envelope, n) is not None
        ]
        raise ConfigurationError(
            f"omega_min {limits.omega_min:g} rad/s is not below omega_max {limits.omega_max:g} rad/s "
            f"(the rotor limits; {', '.join(given) or 'both the Controller'}'s)",
            element="--envelope",
        )
    return limits


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if len(hits) else None


def _held(t: np.ndarray, mask: np.ndarray, duration: float) -> int | None:
    """The first index at which `mask` has been true for `duration` seconds in a row."""
    if not mask.any():
        return None
    edges = np.diff(np.concatenate(([0], mask.astype(np.int8), [0])))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)  # [start, end) runs
    for start, end in zip(starts, ends):
        reached = start + int(np.searchsorted(t[start:end], t[start] + duration))
        if reached < end:
            return int(reached)
    return None


def find_loss(result: Result, limits: Limits) -> Loss | None:
    """The first point where the flight leaves its envelope, or None (the rules: module docstring)."""
    t = result.time
    if not len(t):
        return None
    z, z_ref = result["Plant.z"], result["Trajectory.z_ref"]
    candidates: list[tuple[int, str]] = []
    ground: int | None = None
    airborne = _first(z > limits.takeoff_height)
    if airborne is not None:
        grounded = result["Plant.on_ground"] > 0.5 if "Plant.on_ground" in result else z <= 0.0
        after = np.arange(len(t)) > airborne
        ground = _first(grounded & after & (z_ref > limits.takeoff_height))
        if ground is not None:
            candidates.append((ground, "ground contact"))
    for column, name in (("Plant.phi", "roll"), ("Plant.theta", "pitch")):
        hit = _held(t, np.abs(result[column]) > limits.attitude_limit, limits.attitude_time)
        if hit is not None:
            limit, held = limits.attitude_limit, limits.attitude_time
            value = abs(float(result[column][hit]))
            candidates.append((hit, f"|{name}| past {limit:.4f} rad for {held:g} s (now {value:.4f} rad)"))
    deviation = np.abs(z - z_ref)
    hit = _first(deviation > limits.altitude_band)
    if hit is not None:
        candidates.append(
            (
                hit,
                f"altitude {float(deviation[hit]):.2f} m off the reference (band {limits.altitude_band:g} m)",
            )
        )
    for k, column in enumerate(ROTOR_COLUMNS, start=1):
        if column not in result:
            continue
        omega = result[column]
        for bound, word in ((limits.omega_max, "maximum"), (limits.omega_min, "minimum")):
            margin = SATURATION_MARGIN * max(abs(bound), 1.0)
            at = omega >= bound - margin if word == "maximum" else omega <= bound + margin
            hit = _held(t, at, limits.saturation_time)
            if hit is not None:
                candidates.append(
                    (hit, f"rotor {k} at its {word} {bound:g} rad/s for {limits.saturation_time:g} s")
                )
    if not candidates:
        return None
    index, cause = min(candidates, key=lambda c: c[0])
    return Loss(float(t[index]), cause, None if ground is None else float(t[ground]))
